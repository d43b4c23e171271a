//! Merging touching segments by reflectance behaviour, with no material
//! library. Region growing splits a shiny curved object where its k_d
//! drifts as the specular lobe sweeps across it (the map's default lobe is
//! not the object's); two materials side by side differ at the same angle.
//! So two touching segments are merged while one fitted model — k_d, k_s
//! and the lobe's shape, eq. 1 with Blinn–Phong — explains their union's
//! (θ, I/Z) about as well as a model each: the Bayesian information
//! criterion of the union (one error variance for the pair, three
//! parameters fewer) is no worse than that of the two apart.
//!
//! Each fit is weighted least squares in relative terms (weights 1/y²),
//! over a grid of shapes; the sums it needs add up, so a union's fit costs
//! nothing beyond its parts'. Samples come from the k_d map, which averages
//! about `effective` neighbours per point, so the criterion counts
//! m / `effective` independent samples.
//!
//! With thousands of samples the criterion alone splits one material
//! wherever its parts differ by a per cent or two (the calibration's own
//! error, a normal bias on one side of a curved object, Oren–Nayar read
//! through Blinn–Phong): so parts are also merged where the union's model,
//! fitted with each part weighted by its own precision, predicts each part
//! within [`EQUIVALENT_MISFIT`] of its signal beyond that part's own model.

use super::{find, touching_roots, NO_SEGMENT};
use crate::reflectance::angle_table::{AngleStep, AngleTable};
use rayon::prelude::*;

/// The lobe shapes tried: Blinn–Phong exponents from [`SHAPE_MIN`] to
/// [`SHAPE_MAX`] in steps of 6 %. The grid must be fine: a lobe is
/// sensitive to its exponent (cos³⁰ and cos³⁵ differ by 16 % at 15°), and
/// a coarse grid leaves a misfit in the union of two parts of one shiny
/// surface that the criterion reads as two materials.
pub fn shapes() -> Vec<f64> {
    let steps = ((SHAPE_MAX / SHAPE_MIN).ln() / SHAPE_STEP.ln()).ceil() as usize;
    (0..=steps)
        .map(|k| SHAPE_MIN * SHAPE_STEP.powi(k as i32))
        .collect()
}

/// The shape grid, with [`ROUGH`] after the lobes where asked.
pub fn shapes_for(rough: bool) -> Vec<f64> {
    let mut v = shapes();
    if rough {
        v.push(ROUGH);
    }
    v
}

/// A "shape" that is no lobe: f_s = sin² θ, Oren–Nayar's second term
/// (eq. 5 with light and view together is k_d (A cos θ + B sin² θ)), so
/// that a surface rougher than Lambert's (falling more slowly with the
/// angle, as foliage does) is one linear fit like a shiny one: k_s / k_d
/// is B / A.
pub const ROUGH: f64 = -1.0;

pub const SHAPE_MIN: f64 = 2.0;
pub const SHAPE_MAX: f64 = 300.0;
const SHAPE_STEP: f64 = 1.06;

/// The relative RMS by which a union's model may miss a part beyond the
/// part's own model and the two still count as one material: 3 %, about
/// what a calibrated scan's k_d is good to (a 1–2 % range or gain error,
/// a degree of normal error at 60°). Two materials that differ by less are
/// not told apart by k_d anyway.
pub const EQUIVALENT_MISFIT: f64 = 0.03;

/// Parts whose spans of incidence (mean ± 1.645 sd, about the 5th to 95th
/// percentile) lie farther apart than this (degrees) are not merged: with
/// no angle in common, k_d and a broad lobe fit any two levels — a
/// plinth's face seen at 10° and the ground at 75° read as one curve —,
/// so the comparison says nothing of the material. Parts of one curved
/// surface meet where their angles meet (its highlight at 0–40°, its
/// flanks at 40–70°), and a crease that joins two surfaces is where θ
/// jumps.
pub const MAX_ANGLE_GAP_DEG: f64 = 10.0;

#[derive(Clone, Debug)]
pub struct ModelMergeOptions {
    /// Samples per independent one (the k_d map's neighbourhood).
    pub effective: f64,
    /// Segments must share at least this many graph edges.
    pub min_edges: u32,
    /// See [`EQUIVALENT_MISFIT`]; 0 merges by the information criterion alone.
    pub equivalent_misfit: f64,
    /// See [`MAX_ANGLE_GAP_DEG`]; infinite: no limit.
    pub max_angle_gap_deg: f64,
    /// Fit the rough term ([`ROUGH`]) beside the lobes.
    pub rough: bool,
}

impl Default for ModelMergeOptions {
    fn default() -> Self {
        ModelMergeOptions {
            effective: 20.0,
            min_edges: 3,
            equivalent_misfit: EQUIVALENT_MISFIT,
            max_angle_gap_deg: MAX_ANGLE_GAP_DEG,
            rough: false,
        }
    }
}

/// A segment's fitted model: k_d, k_s, the lobe's shape, their standard
/// errors (of k_d and k_s, at the chosen shape) and the relative RMS misfit.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SegmentModel {
    pub kd: f64,
    pub ks: f64,
    pub shape: f64,
    pub kd_stderr: f64,
    pub ks_stderr: f64,
    pub rms: f64,
    pub samples: usize,
}

/// The weighted sums of one segment, per shape: Σw fd², Σw fd fs, Σw fs²,
/// Σw y fd, Σw y fs; and Σw y², the count, and Σθ, Σθ² (degrees).
#[derive(Clone, Debug)]
struct Sums {
    per_shape: Vec<[f64; 5]>,
    yy: f64,
    m: usize,
    theta: f64,
    theta2: f64,
}

impl Sums {
    fn empty(shapes: usize) -> Sums {
        Sums {
            per_shape: vec![[0.0; 5]; shapes],
            yy: 0.0,
            m: 0,
            theta: 0.0,
            theta2: 0.0,
        }
    }

    fn add(&mut self, other: &Sums) {
        for (a, b) in self.per_shape.iter_mut().zip(&other.per_shape) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        self.yy += other.yy;
        self.m += other.m;
        self.theta += other.theta;
        self.theta2 += other.theta2;
    }

    /// The best model over the shapes: (residual sum, model).
    fn fit(&self, shapes: &[f64]) -> (f64, SegmentModel) {
        let mut best = (f64::INFINITY, SegmentModel::default());
        for (k, s) in self.per_shape.iter().enumerate() {
            let Some((kd, ks, lobe)) = bounded_solution(s) else {
                continue;
            };
            let [dd, ds, ss, yd, ys] = *s;
            // Least squares leave yy − kd·yd − ks·ys; the variances of
            // (k_d, k_s) are the inverse normal matrix's diagonal.
            let (rss, cov) = if lobe {
                let det = dd * ss - ds * ds;
                (self.yy - kd * yd - ks * ys, (ss / det, dd / det))
            } else {
                (self.yy - kd * yd, (1.0 / dd, f64::NAN))
            };
            let rss = rss.max(0.0);
            if rss < best.0 {
                let sigma2 = rss / (self.m.max(3) - 2) as f64;
                let (vd, vs) = cov;
                best = (
                    rss,
                    SegmentModel {
                        kd,
                        ks,
                        // Without a lobe the shape says nothing.
                        shape: if ks > 0.0 {
                            shapes.get(k).copied().unwrap_or(f64::NAN)
                        } else {
                            f64::NAN
                        },
                        kd_stderr: (vd * sigma2).sqrt(),
                        ks_stderr: (vs * sigma2).sqrt(),
                        rms: (rss / self.m.max(1) as f64).sqrt(),
                        samples: self.m,
                    },
                );
            }
        }
        best
    }

    /// The cost of merging `a` and `b`, ≤ 0 where they may merge (the
    /// cheapest first). Where the union's model misses neither part by
    /// more than `options.equivalent_misfit`, that excess's share of it,
    /// less one (in [−1, 0]: the most alike first); else the information
    /// criterion's change. So the pairs the criterion merges by a wide
    /// margin — small fragments, whose few samples cannot pay for their
    /// own model — go first, then alike parts by likeness.
    /// `own`: each part's residual sum under its own model.
    fn merge_cost(
        (a, b): (&Sums, &Sums),
        own: (f64, f64),
        shapes: &[f64],
        options: &ModelMergeOptions,
    ) -> f64 {
        if Self::angle_gap(a, b) > options.max_angle_gap_deg {
            return f64::INFINITY;
        }
        if options.equivalent_misfit > 0.0 {
            let excess = Self::union_excess((a, b), own);
            if excess <= options.equivalent_misfit {
                return excess / options.equivalent_misfit - 1.0;
            }
        }
        Self::bic_change((a, b), own, shapes, options.effective)
    }

    /// How much worse than its own model the union's model fits the worse
    /// fitted of the two parts (relative RMS, the root of the extra mean
    /// square). The union is fitted with each part weighted by its own
    /// precision (1 / its mean square misfit), so that a large noisy part
    /// does not decide the model of a small clean one.
    fn union_excess((a, b): (&Sums, &Sums), (ra, rb): (f64, f64)) -> f64 {
        // A part with too few samples for its own model says nothing of
        // likeness (its misfit would read as zero): the BIC decides.
        if a.m < 3 || b.m < 3 || !(ra.is_finite() && rb.is_finite()) {
            return f64::INFINITY;
        }
        let (ma, mb) = (a.m.max(1) as f64, b.m.max(1) as f64);
        let (wa, wb) = (ma / ra.max(1e-300), mb / rb.max(1e-300));
        let mut best = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        for (k, (sa, sb)) in a.per_shape.iter().zip(&b.per_shape).enumerate() {
            let union: [f64; 5] = std::array::from_fn(|i| wa * sa[i] + wb * sb[i]);
            let Some((kd, ks, _)) = bounded_solution(&union) else {
                continue;
            };
            let (ua, ub) = (a.rss_under(k, kd, ks), b.rss_under(k, kd, ks));
            let total = wa * ua + wb * ub;
            if total < best.0 {
                best = (total, ua, ub);
            }
        }
        let extra = |under: f64, own: f64, m: f64| ((under - own) / m).max(0.0).sqrt();
        extra(best.1, ra, ma).max(extra(best.2, rb, mb))
    }

    /// The samples' span of incidence: mean ± 1.645 sd (degrees).
    fn angle_span(&self) -> (f64, f64) {
        let m = self.m.max(1) as f64;
        let mean = self.theta / m;
        let sd = (self.theta2 / m - mean * mean).max(0.0).sqrt();
        (mean - 1.645 * sd, mean + 1.645 * sd)
    }

    /// How far apart (degrees) the two parts' spans of incidence lie; ≤ 0
    /// where they overlap.
    fn angle_gap(a: &Sums, b: &Sums) -> f64 {
        let ((la, ha), (lb, hb)) = (a.angle_span(), b.angle_span());
        (lb - ha).max(la - hb)
    }

    /// The residual sum of these samples under (k_d, k_s) at shape `k`.
    fn rss_under(&self, k: usize, kd: f64, ks: f64) -> f64 {
        let Some(&[dd, ds, ss, yd, ys]) = self.per_shape.get(k) else {
            return f64::INFINITY;
        };
        let cross = kd * kd * dd + 2.0 * kd * ks * ds + ks * ks * ss;
        (self.yy - 2.0 * (kd * yd + ks * ys) + cross).max(0.0)
    }

    /// The change of the Bayesian information criterion when one model
    /// replaces a model for each of `a` and `b` (nested models with one
    /// error variance, m / `effective` samples): negative where the union
    /// is explained about as well with three parameters fewer.
    fn bic_change((a, b): (&Sums, &Sums), own: (f64, f64), shapes: &[f64], effective: f64) -> f64 {
        let mut u = a.clone();
        u.add(b);
        let apart = own.0 + own.1;
        let together = u.fit(shapes).0;
        let m = (u.m as f64 / effective).max(2.0);
        m * (together.max(1e-300) / apart.max(1e-300)).ln() - 3.0 * m.ln()
    }
}

/// The weighted least-squares (k_d, k_s) of one shape's sums [Σw fd²,
/// Σw fd fs, Σw fs², Σw y fd, Σw y fs] within eq. 2's bounds (k_d, k_s ≥ 0,
/// k_s ≤ 10: beyond it, a lobe too narrow for any sample but one), else
/// k_d alone; and whether the lobe was fitted. None without samples.
fn bounded_solution(s: &[f64; 5]) -> Option<(f64, f64, bool)> {
    let [dd, ds, ss, yd, ys] = *s;
    if dd.is_nan() || dd <= 0.0 {
        return None;
    }
    let det = dd * ss - ds * ds;
    if det > 1e-12 * dd * ss {
        let (kd, ks) = ((ss * yd - ds * ys) / det, (dd * ys - ds * yd) / det);
        if kd >= 0.0 && (0.0..=10.0).contains(&ks) {
            return Some((kd, ks, true));
        }
    }
    Some((yd / dd, 0.0, false))
}

/// A lobe term f_s(θ) over 0…90° ([`AngleTable`]: cosⁿ θ, or sin² θ for
/// [`ROUGH`]): every shape is evaluated for every sample of every segment,
/// five times in `--model auto`, and `exp` had been a fifth of its time.
fn lobe_table(n: f64) -> AngleTable {
    AngleTable::from_fn(|theta| {
        let c = theta.cos().max(0.0);
        if n == ROUGH {
            1.0 - c * c
        } else {
            c.powf(n)
        }
    })
}

/// One usable sample of [`sums_of`]: its segment, weight w, w f_d, w y,
/// and place on the lobe tables.
#[derive(Clone, Copy)]
struct Sample {
    segment: usize,
    w: f64,
    w_fd: f64,
    w_y: f64,
    step: AngleStep,
}

/// Shapes summed in one pass over the samples: independent sums, so the
/// adds overlap instead of waiting on each other.
const LANES: usize = 4;

/// Each segment's sums from its points' (θ in radians, y = I/Z), under
/// eq. 2 with each of the `shapes` (f_d = cos θ, f_s = cosⁿ θ, or sin² θ
/// for [`ROUGH`]).
fn sums_of(segment: &[i32], count: usize, theta: &[f64], y: &[f64], shapes: &[f64]) -> Vec<Sums> {
    // Relative weights 1/y², but no smaller y than half its segment's
    // median: a few samples far below their surface (a wrong normal at an
    // edge, y → 0) would otherwise outweigh the rest and bend the fit.
    let level = medians(segment, count, y);
    let mut sums = vec![Sums::empty(shapes.len()); count];
    // Σ w f_d² and Σ w y f_d: the same under every shape.
    let mut diffuse = vec![(0.0f64, 0.0f64); count];
    let mut samples = Vec::new();
    for (&s, (&t, &v)) in segment.iter().zip(theta.iter().zip(y)) {
        let Ok(s) = usize::try_from(s) else { continue };
        let (Some(acc), Some(d)) = (sums.get_mut(s), diffuse.get_mut(s)) else {
            continue;
        };
        if !(t.is_finite() && v.is_finite() && v > 0.0) {
            continue;
        }
        let fd = t.cos().max(0.0);
        let scale = v.max(0.5 * level.get(s).copied().unwrap_or(0.0));
        let w = 1.0 / (scale * scale);
        // What does not depend on the shape, once.
        d.0 += w * fd * fd;
        d.1 += w * v * fd;
        acc.yy += w * v * v;
        acc.m += 1;
        let deg = fd.acos().to_degrees();
        acc.theta += deg;
        acc.theta2 += deg * deg;
        samples.push(Sample {
            segment: s,
            w,
            w_fd: w * fd,
            w_y: w * v,
            step: AngleStep::at(t),
        });
    }
    let lobes = lobe_sums(&samples, count, shapes);
    for (s, acc) in sums.iter_mut().enumerate() {
        let (dd, yd) = diffuse.get(s).copied().unwrap_or((0.0, 0.0));
        for (slot, lobe) in acc.per_shape.iter_mut().zip(&lobes) {
            if let Some(&[ds, ss, ys]) = lobe.get(s) {
                *slot = [dd, ds, ss, yd, ys];
            }
        }
    }
    sums
}

/// Per shape, per segment: Σ w f_d f_s, Σ w f_s², Σ w y f_s. The shapes
/// [`LANES`] at a time, in parallel; each segment's samples summed in a
/// run before they are added to its total (consecutive samples mostly
/// share a segment, and an add through memory waited on the last).
fn lobe_sums(samples: &[Sample], count: usize, shapes: &[f64]) -> Vec<Vec<[f64; 3]>> {
    shapes
        .par_chunks(LANES)
        .flat_map_iter(|group| {
            // The last shape again where the group is short; not kept.
            let padded: [f64; LANES] =
                std::array::from_fn(|j| group.get(j).or(group.last()).copied().unwrap_or(ROUGH));
            let tables: [AngleTable; LANES] = std::array::from_fn(|j| lobe_table(padded[j]));
            let mut total = vec![[[0.0f64; 3]; LANES]; count];
            let mut run = [[0.0f64; 3]; LANES];
            let mut current = None;
            for p in samples {
                if current != Some(p.segment) {
                    add_run(&mut total, current, &mut run);
                    current = Some(p.segment);
                }
                for (r, table) in run.iter_mut().zip(&tables) {
                    let fs = table.at(p.step);
                    r[0] += p.w_fd * fs;
                    r[1] += p.w * fs * fs;
                    r[2] += p.w_y * fs;
                }
            }
            add_run(&mut total, current, &mut run);
            (0..group.len())
                .map(|j| total.iter().map(|t| t[j]).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Adds a segment's run of sums to its total and clears the run.
fn add_run(total: &mut [[[f64; 3]; LANES]], segment: Option<usize>, run: &mut [[f64; 3]; LANES]) {
    if let Some(t) = segment.and_then(|s| total.get_mut(s)) {
        for (t, r) in t.iter_mut().zip(run.iter()) {
            for (t, r) in t.iter_mut().zip(r) {
                *t += r;
            }
        }
    }
    *run = [[0.0; 3]; LANES];
}

/// Per segment, the median of its finite positive values (0 where none).
pub fn medians(segment: &[i32], count: usize, v: &[f64]) -> Vec<f64> {
    let mut per: Vec<Vec<f32>> = vec![Vec::new(); count];
    for (&s, &x) in segment.iter().zip(v) {
        if let Some(p) = usize::try_from(s).ok().and_then(|s| per.get_mut(s)) {
            if x.is_finite() && x > 0.0 {
                p.push(x as f32);
            }
        }
    }
    per.into_iter()
        .map(|mut p| {
            if p.is_empty() {
                return 0.0;
            }
            let mid = p.len() / 2;
            let (_, m, _) = p.select_nth_unstable_by(mid, f32::total_cmp);
            *m as f64
        })
        .collect()
}

/// What merging did: each old segment's new id (renumbered by size,
/// largest first; [`NO_SEGMENT`] stays), the new segments' models, and
/// how many merges were made.
#[derive(Clone, Debug, Default)]
pub struct ModelMerge {
    pub remap: Vec<i32>,
    pub models: Vec<SegmentModel>,
    pub merges: usize,
}

/// Merges touching segments (`adjacency`: (a, b, edges)) while one model
/// explains the union as well as one each explains the parts (ΔBIC ≤ 0),
/// cheapest first, and fits each resulting segment's model.
pub fn merge_by_model(
    segment: &[i32],
    count: usize,
    (theta, y): (&[f64], &[f64]),
    adjacency: &[(i32, i32, u32)],
    options: &ModelMergeOptions,
) -> ModelMerge {
    let shapes = shapes_for(options.rough);
    let mut sums = sums_of(segment, count, theta, y, &shapes);
    let mut parent: Vec<usize> = (0..count).collect();
    let mut merges = join_unsampled(adjacency, &sums, &mut parent, options.min_edges);
    // Each segment's own residual sum, and last round's costs: a pair whose
    // parts did not change keeps its cost (and its edges).
    let mut own: Vec<f64> = sums.par_iter().map(|s| s.fit(&shapes).0).collect();
    let mut known: std::collections::HashMap<(usize, usize), f64> = Default::default();
    let mut touched = vec![false; count];
    loop {
        let edges = touching_roots(adjacency, count, &mut parent);
        let costs: Vec<((usize, usize), f64)> = edges
            .into_par_iter()
            .filter(|&(_, e)| e >= options.min_edges)
            .map(|((a, b), _)| {
                let cost = match known.get(&(a, b)) {
                    Some(&c) if !touched[a] && !touched[b] => c,
                    _ => Sums::merge_cost((&sums[a], &sums[b]), (own[a], own[b]), &shapes, options),
                };
                ((a, b), cost)
            })
            .collect();
        let mut gains: Vec<(f64, usize, usize)> = costs
            .iter()
            .filter(|&&(_, cost)| cost <= 0.0)
            .map(|&((a, b), cost)| (cost, a, b))
            .collect();
        known = costs.into_iter().collect();
        if gains.is_empty() {
            break;
        }
        gains.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        // Each segment merges at most once a round: its sums change.
        touched.iter_mut().for_each(|t| *t = false);
        for (_, a, b) in gains {
            if touched[a] || touched[b] {
                continue;
            }
            let (big, small) = if sums[a].m >= sums[b].m {
                (a, b)
            } else {
                (b, a)
            };
            let add = sums[small].clone();
            sums[big].add(&add);
            parent[small] = big;
            touched[a] = true;
            touched[b] = true;
            merges += 1;
        }
        for (r, t) in own.iter_mut().zip(&touched) {
            if *t {
                *r = f64::NAN;
            }
        }
        own.par_iter_mut().enumerate().for_each(|(r, v)| {
            if v.is_nan() {
                *v = sums[r].fit(&shapes).0;
            }
        });
    }
    renumbered(segment, count, &mut parent, (&sums, &shapes), merges)
}

/// A region with no sample (every point seen past the samples' angle
/// limit, or without intensity) says nothing of its material, and under
/// the BIC it merged with whichever neighbour came first, at no cost: on
/// the street corner at 8 bits a band of asphalt seen at 76–79° joined
/// the glossy column it touches at its foot and took the column's curve
/// (its stations then differed by 0.199). It joins instead the neighbour
/// with samples it touches most, before any merge by model (the band's
/// border is the asphalt's). Returns how many joined.
fn join_unsampled(
    adjacency: &[(i32, i32, u32)],
    sums: &[Sums],
    parent: &mut [usize],
    min_edges: u32,
) -> usize {
    let count = sums.len();
    let sampled = |s: usize| sums.get(s).is_some_and(|v| v.m > 0);
    // Per unsampled segment: (edges, neighbour) of its strongest contact.
    let mut best: std::collections::BTreeMap<usize, (u32, usize)> = Default::default();
    for ((a, b), e) in super::touching_roots(adjacency, count, parent) {
        for (x, y) in [(a, b), (b, a)] {
            if sampled(x) || !sampled(y) || e < min_edges {
                continue;
            }
            let slot = best.entry(x).or_insert((e, y));
            if (e, std::cmp::Reverse(y)) > (slot.0, std::cmp::Reverse(slot.1)) {
                *slot = (e, y);
            }
        }
    }
    for (&x, &(_, y)) in &best {
        if let Some(p) = parent.get_mut(x) {
            *p = y;
        }
    }
    best.len()
}

/// Each segment's model from its points' (θ in radians, y = I/Z) where
/// `keep` says so (e.g. without the outliers of a first fit), the rough
/// term among the shapes where `rough`.
pub fn fit_segments(
    segment: &[i32],
    count: usize,
    (theta, y): (&[f64], &[f64]),
    (keep, rough): (&[bool], bool),
) -> Vec<SegmentModel> {
    let shapes = shapes_for(rough);
    let y: Vec<f64> = y
        .iter()
        .zip(keep)
        .map(|(&v, &k)| if k { v } else { f64::NAN })
        .collect();
    sums_of(segment, count, theta, &y, &shapes)
        .iter()
        .map(|s| s.fit(&shapes).1)
        .collect()
}

/// New ids by size (largest first) and each new segment's model.
fn renumbered(
    segment: &[i32],
    count: usize,
    parent: &mut [usize],
    (sums, shapes): (&[Sums], &[f64]),
    merges: usize,
) -> ModelMerge {
    let mut size = vec![0usize; count];
    for &s in segment {
        if let Some(s) = usize::try_from(s).ok().filter(|&s| s < count) {
            size[find(parent, s)] += 1;
        }
    }
    let mut roots: Vec<usize> = (0..count)
        .filter(|&r| find(parent, r) == r && size[r] > 0)
        .collect();
    roots.sort_by_key(|&r| (std::cmp::Reverse(size[r]), r));
    let mut new_id = vec![NO_SEGMENT; count];
    for (id, &r) in roots.iter().enumerate() {
        new_id[r] = id as i32;
    }
    ModelMerge {
        remap: (0..count).map(|s| new_id[find(parent, s)]).collect(),
        models: roots.iter().map(|&r| sums[r].fit(shapes).1).collect(),
        merges,
    }
}

#[cfg(test)]
mod tests;
