//! Self-calibration: the range and angle response of a scan that came with
//! no calibration targets, estimated from the scene itself (after Steder et
//! al.'s maximum-likelihood remission calibration and Levinson & Thrun's
//! per-beam response): the same kind of surface is seen at many ranges and
//! angles.
//!
//! Model: `log I = log ρ(patch) + log Z(r) + log g(θ) [+ log gain(ring)]`,
//! with Z and g piecewise linear (in log I) on knots — Z every 10 % of
//! range (a P-spline: many knots, a roughness penalty chosen by
//! cross-validation over patches), g every 5° — fixed so that
//! Z(r_ref) = 1 (r_ref the median range) and g(0°) = 1, and ρ constant over
//! each patch of an over-segmentation by geometry and intensity. Solved by
//! iteratively reweighted least squares (Huber) with the patch effects
//! eliminated; g is kept non-increasing (a more oblique return is never
//! brighter) by pool-adjacent-violators after each step. Z is left free:
//! a real receiver's response is not monotone at short range. No physics
//! law is assumed: a sensor that compensates range itself gets a flat Z.

use super::Attenuation;
use crate::geometry::neighbours::KnnIndex;
use crate::PointCloud;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

#[derive(Clone, Debug)]
pub struct SelfCalOptions {
    /// Knots of Z, evenly spaced in log r between the 1st percentile and
    /// the largest range; `None`: one every `range_knot_step` in ln r.
    pub range_knots: Option<usize>,
    /// Knot spacing in ln r when `range_knots` is `None` (0.1: every 10 %).
    pub range_knot_step: f64,
    /// Spacing of g's knots (degrees), from 0 to `max_incidence_deg`.
    pub angle_step_deg: f64,
    pub max_incidence_deg: f64,
    /// Z's roughness penalty: weight of ∫ (d² ln Z / d(ln r)²)² d ln r,
    /// relative to the number of points (a P-spline penalty, so the same
    /// value means the same smoothness whatever the knot count). `None`:
    /// chosen by two-fold cross-validation over patches.
    pub range_smoothness: Option<f64>,
    /// g's penalty: weight of the squared second differences of its knots,
    /// relative to the number of points.
    pub smoothness: f64,
    pub iterations: usize,
    /// Huber threshold in robust σ of the log residuals.
    pub huber: f64,
    /// Fit a gain per ring (when the cloud has one).
    pub per_ring: bool,
    /// Patches: neighbours join when their normals agree within this angle…
    pub patch_normal_deg: f64,
    /// …and their log intensities differ by less than this.
    pub patch_log_tolerance: f64,
    /// …and they lie in the same cube of this size (m), which bounds how far
    /// a patch can leak along a chain of similar neighbours.
    pub patch_voxel_m: f64,
    /// Patches with fewer points are not used.
    pub min_patch: usize,
    /// Keep g non-increasing (a more oblique return is never brighter).
    pub monotone: bool,
    /// Keep g at or above cos θ, the Lambertian fall: a scene's average
    /// response falling faster says the normals are noise (a sparse
    /// airborne cloud), not that its surfaces are mirrors.
    pub lambertian_floor: bool,
    /// Z is held at 1 when the ranges span less than this (in ln r; 0.1:
    /// 10 %), as from an aircraft: range and what lies there (ground lower
    /// than roofs) cannot be told apart over so little range.
    pub min_range_span: f64,
    /// Keep Z non-increasing too. Off by default: real receivers are not
    /// monotone — the Ouster OS2's response (read off its own calibrated
    /// reflectivity) rises by half between 12 and 22 m before it falls,
    /// the bistatic overlap of emitter and receiver at short range.
    pub monotone_range: bool,
}

/// Z's roughness penalties tried by cross-validation.
const RANGE_SMOOTHNESS_GRID: [f64; 6] = [1e-7, 3e-7, 1e-6, 3e-6, 1e-5, 1e-4];

impl Default for SelfCalOptions {
    fn default() -> Self {
        SelfCalOptions {
            range_knots: None,
            range_knot_step: 0.1,
            angle_step_deg: 5.0,
            max_incidence_deg: 85.0,
            range_smoothness: None,
            smoothness: 1e-3,
            iterations: 8,
            huber: 1.5,
            // Off by default: on a single frame each ring meets the ground at
            // one range, so ring gains and Z trade off (KITTI 000000: gains
            // of 0.45–1.3 that made the road's CV worse).
            per_ring: false,
            patch_normal_deg: 15.0,
            patch_log_tolerance: 0.15,
            patch_voxel_m: 2.0,
            min_patch: 10,
            monotone: true,
            lambertian_floor: true,
            min_range_span: 0.1,
            monotone_range: false,
        }
    }
}

/// The fitted response and what the data could and could not pin down.
#[derive(Clone, Debug, Default)]
pub struct SelfCalibration {
    /// Z at each range knot (m), 1 at `reference_range`.
    pub range: Vec<f64>,
    pub range_factor: Vec<f64>,
    pub reference_range: f64,
    /// g at each angle knot (degrees), 1 at 0°.
    pub angle_deg: Vec<f64>,
    pub angle_factor: Vec<f64>,
    /// Gain per ring id (index = ring), mean 1 in log; empty without rings.
    pub ring_gain: Vec<f64>,
    pub patches: usize,
    pub points_used: usize,
    /// Robust σ of the final log residuals.
    pub residual_sigma: f64,
    /// Z's roughness penalty used, and the held-out robust σ of each one
    /// tried by cross-validation (empty when it was given).
    pub range_smoothness: f64,
    pub range_smoothness_cv: Vec<(f64, f64)>,
    /// Range knots with too few points near them to be pinned down.
    pub unpinned_ranges: Vec<f64>,
    /// Angle knots with too few points, or whose points all come at about
    /// one range (so Z and g cannot be told apart there), or where g was
    /// held at the Lambertian fall.
    pub unpinned_angles: Vec<(f64, &'static str)>,
    /// Z was held at 1: the ranges span too little to fit it.
    pub range_held_flat: bool,
}

impl SelfCalibration {
    /// Z as a calibration.toml table.
    pub fn attenuation(&self) -> Attenuation {
        Attenuation::Table {
            range: self.range.clone(),
            factor: self.range_factor.clone(),
        }
    }

    /// g(θ) at `deg`, linear between knots and clamped.
    pub fn angle_response(&self, deg: f64) -> f64 {
        super::attenuation::interpolate(&self.angle_deg, &self.angle_factor, deg)
    }
}

/// Hat-function weights of x on knots `xs`: (index of the left knot, weight of the right).
#[inline]
fn hat(xs: &[f64], x: f64) -> (usize, f64) {
    let n = xs.len();
    if x <= xs[0] {
        return (0, 0.0);
    }
    if x >= xs[n - 1] {
        return (n - 2, 1.0);
    }
    let i = xs.partition_point(|&v| v <= x) - 1;
    (i, (x - xs[i]) / (xs[i + 1] - xs[i]))
}

/// Pool-adjacent-violators: the non-increasing sequence closest to `v`
/// in weighted least squares.
fn non_increasing(v: &mut [f64], w: &[f64]) {
    let mut blocks: Vec<(f64, f64, usize)> = Vec::new(); // (mean, weight, count)
    for (&x, &wt) in v.iter().zip(w) {
        let wt = wt.max(1e-9);
        blocks.push((x, wt, 1));
        while blocks.len() > 1 {
            let (b, a) = (blocks[blocks.len() - 1], blocks[blocks.len() - 2]);
            if a.0 >= b.0 {
                break;
            }
            blocks.pop();
            let last = blocks.len() - 1;
            let wsum = a.1 + b.1;
            blocks[last] = ((a.0 * a.1 + b.0 * b.1) / wsum, wsum, a.2 + b.2);
        }
    }
    let mut k = 0;
    for (mean, _, count) in blocks {
        for x in &mut v[k..k + count] {
            *x = mean;
        }
        k += count;
    }
}

/// Patches: union-find over the 8-nearest-neighbour graph, joining
/// neighbours in the same voxel whose normals agree and whose log
/// intensities are close. Returns a patch id per point (u32::MAX: none).
pub fn patches(
    cloud: &PointCloud,
    normals: [&[f32]; 3],
    log_i: &[f64],
    usable: &[bool],
    options: &SelfCalOptions,
) -> Vec<u32> {
    let n = cloud.len();
    let index = KnnIndex::build(cloud, |i| usable[i]);
    let m = index.len();
    let cos_max = options.patch_normal_deg.to_radians().cos() as f32;
    // The cube must hold many neighbours whatever the point spacing (an
    // airborne survey's points are a metre apart): at least 10 times the
    // typical distance to the 8th neighbour.
    let mut d8: Vec<f32> = (0..m)
        .step_by((m / 20_000).max(1))
        .map(|j| {
            let mut ids = Vec::with_capacity(9);
            index.nearest(j, 9, &mut ids);
            ids.last().map_or(0.0, |&q| {
                let (a, b) = (index.local[j], index.local[q as usize]);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
        })
        .collect();
    let spacing = if d8.is_empty() {
        0.0
    } else {
        let mid = d8.len() / 2;
        *d8.select_nth_unstable_by(mid, f32::total_cmp).1 as f64
    };
    let v = options.patch_voxel_m.max(10.0 * spacing).max(1e-3);
    let voxel = |i: usize| {
        [
            (cloud.x[i] / v).floor() as i64,
            (cloud.y[i] / v).floor() as i64,
            (cloud.z[i] / v).floor() as i64,
        ]
    };
    let [nx, ny, nz] = normals;
    // The intensity edge test uses each point's neighbourhood median, not
    // its own noisy value: a tolerance on single returns would cut patches
    // wherever noise is large, and keep only the flattest stretches — the
    // very places where range and angle change the least.
    let smooth_sorted: Vec<f64> =
        index.map_knn(9, false, Vec::new, |tmp: &mut Vec<f64>, _j, ids| {
            tmp.clear();
            tmp.extend(
                ids.iter()
                    .map(|&q| log_i[index.sorted[q as usize] as usize]),
            );
            let mid = tmp.len() / 2;
            let (_, m, _) = tmp.select_nth_unstable_by(mid, f64::total_cmp);
            *m
        });
    let mut smooth = vec![f64::NAN; n];
    for (j, &v) in smooth_sorted.iter().enumerate() {
        smooth[index.sorted[j] as usize] = v;
    }
    let log_i = &smooth;
    let edges: Vec<[u32; 8]> = index.map_knn(
        9,
        false,
        || (),
        |_, j, ids| {
            let a = index.sorted[j] as usize;
            let mut row = [u32::MAX; 8];
            let mut k = 0;
            for &q in ids.iter().skip(1) {
                let b = index.sorted[q as usize] as usize;
                let dot = (nx[a] * nx[b] + ny[a] * ny[b] + nz[a] * nz[b]).abs();
                if dot >= cos_max
                    && (log_i[a] - log_i[b]).abs() <= options.patch_log_tolerance
                    && voxel(a) == voxel(b)
                    && k < 8
                {
                    row[k] = q;
                    k += 1;
                }
            }
            row
        },
    );
    let mut parent: Vec<u32> = (0..m as u32).collect();
    fn find(p: &mut [u32], mut a: u32) -> u32 {
        while p[a as usize] != a {
            p[a as usize] = p[p[a as usize] as usize];
            a = p[a as usize];
        }
        a
    }
    for (j, row) in edges.iter().enumerate() {
        for &q in row.iter().take_while(|&&q| q != u32::MAX) {
            let (a, b) = (find(&mut parent, j as u32), find(&mut parent, q));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    let mut size = vec![0u32; m];
    let roots: Vec<u32> = (0..m as u32).map(|j| find(&mut parent, j)).collect();
    for &r in &roots {
        size[r as usize] += 1;
    }
    let mut id = vec![u32::MAX; m];
    let mut next = 0u32;
    let mut out = vec![u32::MAX; n];
    for (j, &r) in roots.iter().enumerate() {
        if (size[r as usize] as usize) < options.min_patch {
            continue;
        }
        if id[r as usize] == u32::MAX {
            id[r as usize] = next;
            next += 1;
        }
        out[index.sorted[j] as usize] = id[r as usize];
    }
    out
}

/// Fits the response. `range` (m) and `incidence_deg` per point (NaN where
/// unknown); `ring` per point when the cloud has one.
pub fn self_calibrate(
    cloud: &PointCloud,
    normals: [&[f32]; 3],
    range: &[f32],
    incidence_deg: &[f32],
    ring: Option<&[u32]>,
    options: &SelfCalOptions,
) -> Option<SelfCalibration> {
    let n = cloud.len();
    let intensity = cloud.intensity.as_ref()?;
    let usable: Vec<bool> = (0..n)
        .map(|i| {
            let (r, t, v) = (range[i], incidence_deg[i], intensity.values[i]);
            cloud.is_valid(i)
                && r.is_finite()
                && r > 0.0
                && t.is_finite()
                && (t as f64) <= options.max_incidence_deg
                && v.is_finite()
                && v > 0.0
                && normals[0][i].is_finite()
        })
        .collect();
    let log_i: Vec<f64> = (0..n)
        .map(|i| {
            if usable[i] {
                (intensity.values[i] as f64).ln()
            } else {
                f64::NAN
            }
        })
        .collect();
    let patch = patches(cloud, normals, &log_i, &usable, options);
    solve(cloud, &patch, &log_i, range, incidence_deg, ring, options)
}

/// The solver alone, for given patches (`u32::MAX`: a point not used).
/// Without a given `range_smoothness`, Z's penalty is the one whose curves
/// best predict held-out patches: patches split in two by id, each half
/// fitted and scored on the other by the robust σ of its within-patch
/// residuals.
pub fn solve(
    cloud: &PointCloud,
    patch: &[u32],
    log_i: &[f64],
    range: &[f32],
    incidence_deg: &[f32],
    ring: Option<&[u32]>,
    options: &SelfCalOptions,
) -> Option<SelfCalibration> {
    let fit = |patch: &[u32], lambda: f64| {
        solve_with(
            cloud,
            patch,
            log_i,
            range,
            incidence_deg,
            ring,
            options,
            lambda,
        )
    };
    if let Some(lambda) = options.range_smoothness {
        return fit(patch, lambda);
    }
    let folds: [Vec<u32>; 2] = [0u32, 1].map(|f| {
        patch
            .iter()
            .map(|&p| {
                if p != u32::MAX && p % 2 == f {
                    p
                } else {
                    u32::MAX
                }
            })
            .collect()
    });
    let scores: Vec<(f64, f64)> = RANGE_SMOOTHNESS_GRID
        .par_iter()
        .map(|&lambda| {
            let mut sigma = 0.0;
            for f in 0..2 {
                let score = fit(&folds[f], lambda).map(|cal| {
                    held_out_sigma(&cal, &folds[1 - f], log_i, range, incidence_deg, ring)
                });
                sigma += score.unwrap_or(f64::INFINITY) / 2.0;
            }
            (lambda, sigma)
        })
        .collect();
    let best = scores
        .iter()
        .filter(|s| s.1.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(RANGE_SMOOTHNESS_GRID[3], |s| s.0);
    let mut cal = fit(patch, best)?;
    cal.range_smoothness_cv = scores;
    Some(cal)
}

/// Held-out error of `cal` on the points of `patch`, each patch's mean
/// residual removed (its own ρ): the robust σ (1.4826 × median |e|) within
/// each 20 % band of range, averaged over the bands with at least 30
/// points — so that Z must predict every range it spans, not only the few
/// where most points lie.
fn held_out_sigma(
    cal: &SelfCalibration,
    patch: &[u32],
    log_i: &[f64],
    range: &[f32],
    incidence_deg: &[f32],
    ring: Option<&[u32]>,
) -> f64 {
    let att = cal.attenuation();
    let mut rows: Vec<(u32, f64, f64)> = (0..patch.len())
        .filter(|&i| patch[i] != u32::MAX && log_i[i].is_finite())
        .map(|i| {
            let gain = ring
                .and_then(|r| cal.ring_gain.get(r[i] as usize))
                .copied()
                .unwrap_or(1.0);
            let model =
                att.evaluate(range[i] as f64) * cal.angle_response(incidence_deg[i] as f64) * gain;
            (patch[i], log_i[i] - model.ln(), (range[i] as f64).ln())
        })
        .collect();
    rows.sort_unstable_by_key(|r| r.0);
    let mut banded: Vec<(i64, f64)> = Vec::with_capacity(rows.len());
    for group in rows.chunk_by(|a, b| a.0 == b.0) {
        let mean = group.iter().map(|r| r.1).sum::<f64>() / group.len() as f64;
        banded.extend(
            group
                .iter()
                .map(|r| ((r.2 / 0.2).floor() as i64, (r.1 - mean).abs())),
        );
    }
    banded.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let sigmas: Vec<f64> = banded
        .chunk_by(|a, b| a.0 == b.0)
        .filter(|band| band.len() >= 30)
        .map(|band| 1.4826 * band[band.len() / 2].1)
        .collect();
    if sigmas.is_empty() {
        return f64::INFINITY;
    }
    sigmas.iter().sum::<f64>() / sigmas.len() as f64
}

#[allow(clippy::too_many_arguments)]
fn solve_with(
    cloud: &PointCloud,
    patch: &[u32],
    log_i: &[f64],
    range: &[f32],
    incidence_deg: &[f32],
    ring: Option<&[u32]>,
    options: &SelfCalOptions,
    range_smoothness: f64,
) -> Option<SelfCalibration> {
    let n = cloud.len();
    let patch_count = patch
        .iter()
        .filter(|&&p| p != u32::MAX)
        .map(|&p| p + 1)
        .max()
        .unwrap_or(0) as usize;
    // The points the fit uses: in a patch.
    let used: Vec<usize> = (0..n)
        .filter(|&i| patch[i] != u32::MAX && log_i[i].is_finite())
        .collect();
    if used.len() < 100 || patch_count == 0 {
        return None;
    }
    let lr: Vec<f64> = used.iter().map(|&i| (range[i] as f64).ln()).collect();
    let th: Vec<f64> = used.iter().map(|&i| incidence_deg[i] as f64).collect();
    let y: Vec<f64> = used.iter().map(|&i| log_i[i]).collect();
    let pid: Vec<usize> = used.iter().map(|&i| patch[i] as usize).collect();
    let rings: Option<Vec<usize>> = ring
        .filter(|_| options.per_ring)
        .map(|r| used.iter().map(|&i| r[i] as usize).collect());
    let ring_count = rings
        .as_ref()
        .map_or(0, |r| r.iter().max().map_or(0, |m| m + 1));
    // Knots.
    let mut sorted = lr.clone();
    sorted.sort_by(f64::total_cmp);
    let q = |p: f64| sorted[((sorted.len() - 1) as f64 * p) as usize];
    let (lo, hi) = (q(0.01), q(1.0).max(q(0.01) + 1e-3));
    let kr = options
        .range_knots
        .unwrap_or(((hi - lo) / options.range_knot_step.max(1e-3)).round() as usize + 1)
        .clamp(2, 64);
    let knot_step = (hi - lo) / (kr - 1) as f64;
    let range_held_flat = hi - lo < options.min_range_span;
    let rknots: Vec<f64> = (0..kr)
        .map(|k| lo + (hi - lo) * k as f64 / (kr - 1) as f64)
        .collect();
    let ka = (options.max_incidence_deg / options.angle_step_deg).ceil() as usize + 1;
    let aknots: Vec<f64> = (0..ka)
        .map(|k| (k as f64 * options.angle_step_deg).min(options.max_incidence_deg))
        .collect();
    let lref = q(0.5);
    let m = used.len();
    let eval = |knots: &[f64], c: &[f64], x: f64| {
        let (i, f) = hat(knots, x);
        c[i] * (1.0 - f) + c[i + 1] * f
    };
    // The patch effects are eliminated exactly (the fixed-effects "within"
    // estimator): within each patch, the design and the data are taken
    // relative to their patch means, and all curve coefficients — Z's
    // knots, g's knots and the ring gains — are solved together. Plain
    // alternation between ρ and the curves (backfitting) crawls here: with
    // small patches it stalls near flat curves.
    let nr = ring_count;
    let dim = kr + ka + nr;
    // Nonzeros of one point's design row: (column, value), at most 5.
    let row = |j: usize, out: &mut [(usize, f64); 5]| -> usize {
        let (i, f) = hat(&rknots, lr[j]);
        out[0] = (i, 1.0 - f);
        out[1] = (i + 1, f);
        let (i, f) = hat(&aknots, th[j]);
        out[2] = (kr + i, 1.0 - f);
        out[3] = (kr + i + 1, f);
        match &rings {
            Some(r) => {
                out[4] = (kr + ka + r[j], 1.0);
                5
            }
            None => 4,
        }
    };
    // Points grouped by patch.
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_unstable_by_key(|&j| pid[j]);
    let mut starts = vec![0usize];
    for k in 1..m {
        if pid[order[k]] != pid[order[k - 1]] {
            starts.push(k);
        }
    }
    starts.push(m);
    let mut coef = vec![0.0f64; dim];
    let mut w = vec![1.0f64; m];
    let mut sigma = 1.0;
    let predict = |c: &[f64], j: usize| {
        let mut buf = [(0usize, 0.0f64); 5];
        let k = row(j, &mut buf);
        buf[..k].iter().map(|&(col, v)| c[col] * v).sum::<f64>()
    };
    for _ in 0..options.iterations.max(1) {
        // Patches in chunks of a size fixed by their count (not by the
        // threads), summed in order: the same sums on any machine and run.
        let patches = starts.len().saturating_sub(1);
        let chunk = patches.div_ceil(64).max(256);
        let windows: Vec<&[usize]> = starts.windows(2).collect();
        let partial: Vec<(Vec<f64>, Vec<f64>)> = windows
            .par_chunks(chunk)
            .map(|wins| {
                wins.iter().fold(
                    (vec![0.0f64; dim * dim], vec![0.0f64; dim]),
                    |(mut ata, mut atb), win| {
                        let members = &order[win[0]..win[1]];
                        let mut sw = 0.0;
                        let mut swy = 0.0;
                        let mut swb: Vec<(usize, f64)> = Vec::new();
                        let mut buf = [(0usize, 0.0f64); 5];
                        for &j in members {
                            let k = row(j, &mut buf);
                            let wj = w[j];
                            sw += wj;
                            swy += wj * y[j];
                            for a in 0..k {
                                let (ca, va) = buf[a];
                                atb[ca] += wj * va * y[j];
                                for &(cb, vb) in &buf[..k] {
                                    ata[ca * dim + cb] += wj * va * vb;
                                }
                                match swb.iter_mut().find(|e| e.0 == ca) {
                                    Some(e) => e.1 += wj * va,
                                    None => swb.push((ca, wj * va)),
                                }
                            }
                        }
                        if sw > 0.0 {
                            // Minus the patch means: Σw(B−B̄)(B−B̄)ᵀ = ΣwBBᵀ − (ΣwB)(ΣwB)ᵀ/Σw.
                            for &(ca, va) in &swb {
                                atb[ca] -= va * swy / sw;
                                for &(cb, vb) in &swb {
                                    ata[ca * dim + cb] -= va * vb / sw;
                                }
                            }
                        }
                        (ata, atb)
                    },
                )
            })
            .collect();
        let (ata, atb) = partial.into_iter().fold(
            (vec![0.0f64; dim * dim], vec![0.0f64; dim]),
            |(mut a1, mut b1), (a2, b2)| {
                a1.iter_mut().zip(&a2).for_each(|(x, y)| *x += y);
                b1.iter_mut().zip(&b2).for_each(|(x, y)| *x += y);
                (a1, b1)
            },
        );
        let total: f64 = w.iter().sum();
        let mut a = DMatrix::from_row_slice(dim, dim, &ata);
        // Smoothness on each curve's second differences; a tiny ridge fixes
        // the constants that the patch effects leave free (normalised below).
        // Z's penalty approximates ∫ f''² d ln r: (Δ²/h²)² · h per knot.
        let lz = range_smoothness * total / knot_step.powi(3);
        let lg = options.smoothness * total;
        if range_held_flat {
            // Z's knots tied together (first differences), so Z = 1.
            let tie = 1e6 * total.max(1.0);
            for i in 0..kr - 1 {
                for (p, q, v) in [
                    (i, i, 1.0),
                    (i + 1, i + 1, 1.0),
                    (i, i + 1, -1.0),
                    (i + 1, i, -1.0),
                ] {
                    a[(p, q)] += tie * v;
                }
            }
        }
        for (start, len, l) in [(0usize, kr, lz), (kr, ka, lg)] {
            for i in 1..len.saturating_sub(1) {
                let d = [
                    (start + i - 1, 1.0),
                    (start + i, -2.0),
                    (start + i + 1, 1.0),
                ];
                for &(p, dp) in &d {
                    for &(q, dq) in &d {
                        a[(p, q)] += l * dp * dq;
                    }
                }
            }
        }
        for i in 0..dim {
            a[(i, i)] += 1e-6 * total.max(1.0) / m as f64;
        }
        let Some(c) = a.lu().solve(&DVector::from_vec(atb)) else {
            break;
        };
        coef = c.iter().copied().collect();
        let mass = |i: usize| ata[i * dim + i].max(1e-9);
        if options.monotone_range {
            let mass_r: Vec<f64> = (0..kr).map(mass).collect();
            non_increasing(&mut coef[..kr], &mass_r);
        }
        if options.monotone {
            let mass_a: Vec<f64> = (kr..kr + ka).map(mass).collect();
            non_increasing(&mut coef[kr..kr + ka], &mass_a);
        }
        // Normalise: Z(r_ref) = 1, g(0°) = 1, ring gains of mean 1 (in log).
        let zshift = eval(&rknots, &coef[..kr], lref);
        coef[..kr].iter_mut().for_each(|v| *v -= zshift);
        let gshift = coef[kr];
        coef[kr..kr + ka].iter_mut().for_each(|v| *v -= gshift);
        if range_held_flat {
            coef[..kr].iter_mut().for_each(|v| *v = 0.0);
        }
        if options.lambertian_floor {
            for (c, &deg) in coef[kr..kr + ka].iter_mut().zip(&aknots) {
                *c = c.max(deg.to_radians().cos().max(1e-3).ln());
            }
        }
        if nr > 0 {
            let mean = coef[kr + ka..].iter().sum::<f64>() / nr as f64;
            coef[kr + ka..].iter_mut().for_each(|v| *v -= mean);
        }
        // Residuals from the patch means of what the curves leave; Huber weights.
        let mut e = vec![0.0f64; m];
        for win in starts.windows(2) {
            let members = &order[win[0]..win[1]];
            let (mut sw, mut s) = (0.0, 0.0);
            for &j in members {
                s += w[j] * (y[j] - predict(&coef, j));
                sw += w[j];
            }
            let rho = if sw > 0.0 { s / sw } else { 0.0 };
            for &j in members {
                e[j] = y[j] - predict(&coef, j) - rho;
            }
        }
        let mut abs: Vec<f64> = e.iter().map(|v| v.abs()).collect();
        let mid = abs.len() / 2;
        let (_, med, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
        sigma = (1.4826 * *med).max(1e-6);
        let c = options.huber * sigma;
        for (wj, ej) in w.iter_mut().zip(&e) {
            *wj = if ej.abs() <= c { 1.0 } else { c / ej.abs() };
        }
    }
    let zc: Vec<f64> = coef[..kr].to_vec();
    let gc: Vec<f64> = coef[kr..kr + ka].to_vec();
    let gain: Vec<f64> = coef[kr + ka..].to_vec();
    // What the data could not pin down.
    let mut r_mass = vec![0.0; kr];
    let mut a_mass = vec![0.0; ka];
    let mut a_logr: Vec<Vec<f64>> = vec![Vec::new(); ka];
    for j in 0..m {
        let (i, f) = hat(&rknots, lr[j]);
        r_mass[i] += 1.0 - f;
        r_mass[i + 1] += f;
        let (i, f) = hat(&aknots, th[j]);
        let nearest = if f < 0.5 { i } else { i + 1 };
        a_mass[i] += 1.0 - f;
        a_mass[i + 1] += f;
        a_logr[nearest].push(lr[j]);
    }
    let min_mass = (m as f64 * 0.002).max(30.0);
    let unpinned_ranges = rknots
        .iter()
        .zip(&r_mass)
        .filter(|(_, &c)| c < min_mass)
        .map(|(k, _)| k.exp())
        .collect();
    let mut unpinned_angles = Vec::new();
    for (k, mut v) in a_logr.into_iter().enumerate() {
        if a_mass[k] < min_mass {
            unpinned_angles.push((aknots[k], "too few points"));
            continue;
        }
        v.sort_by(f64::total_cmp);
        let iqr = v[v.len() * 3 / 4] - v[v.len() / 4];
        // The middle half of the ranges within ±10 %: one range only.
        if iqr < 0.2 {
            unpinned_angles.push((aknots[k], "seen at about one range only"));
        }
    }
    if options.lambertian_floor {
        for (k, (&c, &deg)) in gc.iter().zip(&aknots).enumerate() {
            let floor = deg.to_radians().cos().max(1e-3).ln();
            if k > 0 && c <= floor + 1e-9 && !unpinned_angles.iter().any(|a| a.0 == deg) {
                unpinned_angles.push((deg, "held at the Lambertian fall cos θ"));
            }
        }
    }
    Some(SelfCalibration {
        range: rknots.iter().map(|v| v.exp()).collect(),
        range_factor: zc.iter().map(|v| v.exp()).collect(),
        reference_range: lref.exp(),
        angle_deg: aknots,
        angle_factor: gc.iter().map(|v| v.exp()).collect(),
        ring_gain: gain.iter().map(|v| v.exp()).collect(),
        patches: patch_count,
        points_used: m,
        residual_sigma: sigma,
        range_smoothness,
        range_smoothness_cv: Vec::new(),
        range_held_flat,
        unpinned_ranges,
        unpinned_angles,
    })
}

/// A scan's geometry (PCA normals at k = 20, range, incidence) and its
/// self-calibration, for a cloud with a known sensor origin.
pub fn calibrate_scan(
    cloud: &PointCloud,
    ring: Option<&[u32]>,
    options: &SelfCalOptions,
) -> Option<(SelfCalibration, crate::geometry::RangeIncidence)> {
    use crate::geometry::{estimate_normals, range_and_incidence, NormalOptions};
    let fixed = NormalOptions {
        k: Some(20),
        ..Default::default()
    };
    let normals = estimate_normals(cloud, &fixed, &|_| {}).ok()?;
    let g = range_and_incidence(cloud, &normals);
    let cal = self_calibrate(
        cloud,
        [&normals.nx, &normals.ny, &normals.nz],
        &g.range,
        &g.incidence_deg,
        ring,
        options,
    )?;
    Some((cal, g))
}

/// Spearman's rank correlation of the pairs where both are finite.
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let pairs: Vec<(f64, f64)> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (*x, *y))
        .collect();
    let rank = |v: Vec<f64>| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut r = vec![0.0; v.len()];
        let mut k = 0;
        while k < idx.len() {
            let mut e = k;
            while e + 1 < idx.len() && v[idx[e + 1]] == v[idx[k]] {
                e += 1;
            }
            let mean = (k + e) as f64 / 2.0;
            for &i in &idx[k..=e] {
                r[i] = mean;
            }
            k = e + 1;
        }
        r
    };
    let ra = rank(pairs.iter().map(|p| p.0).collect());
    let rb = rank(pairs.iter().map(|p| p.1).collect());
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pava_gives_the_closest_non_increasing_sequence() {
        let mut v = vec![3.0, 1.0, 2.0, 0.0];
        non_increasing(&mut v, &[1.0; 4]);
        assert_eq!(v, vec![3.0, 1.5, 1.5, 0.0]);
    }

    #[test]
    fn spearman_of_monotone_pairs_is_one() {
        let a = [1.0, 2.0, 3.0, 4.0, f64::NAN];
        let b = [10.0, 20.0, 25.0, 100.0, 1.0];
        assert!((spearman(&a, &b) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[4.0, 3.0, 2.0, 1.0, 0.0]) + 1.0).abs() < 1e-12);
    }
}

#[cfg(test)]
mod recovery {
    use super::*;

    /// A spinning 64-beam scan of a street (ground, two facades, boxes,
    /// spheres and poles of three reflectances) with Z = 400 / (r² + 4) and
    /// Lambertian surfaces. On a plane cos θ = d / r, so within a planar
    /// patch g = cos θ looks exactly like one more power of 1/r in Z (the
    /// patch's ρ absorbs d): the split between Z and g is not pinned down by
    /// planes, and the solver must say so. What it must get is Z's fall.
    #[test]
    fn recovers_a_known_response_from_a_simulated_street() {
        let scene = r#"
[scanner]
type = "spinning"
position = [0, 0, 1.8]
beams = 64
top_deg = 2
bottom_deg = -24.8
azimuth_step_deg = 0.2
range_noise_m = 0.01
intensity_noise = 0.05
quantisation = "float"
max_range_m = 80
[scanner.attenuation]
model = "inverse-square"
a = 400.0
near = 4.0
[[material]]
name = "asphalt"
model = "lambertian"
kd = 0.15
roughness_deg = 1.0
[[material]]
name = "paint"
model = "lambertian"
kd = 0.6
roughness_deg = 1.0
[[material]]
name = "brick"
model = "lambertian"
kd = 0.35
roughness_deg = 1.0
[[object]]
shape = "plane"
material = "asphalt"
position = [0, 0, 0]
normal = [0, 0, 1]
[[object]]
shape = "box"
material = "brick"
position = [0, 9, 5]
size = [120, 2, 10]
[[object]]
shape = "box"
material = "paint"
position = [0, -9, 5]
size = [120, 2, 10]
[[object]]
shape = "box"
material = "brick"
position = [15, 3, 1]
size = [2, 2, 2]
[[object]]
shape = "box"
material = "paint"
position = [-20, -3, 1]
size = [3, 2, 2]
[[object]]
shape = "sphere"
material = "brick"
position = [6, -4, 1.5]
radius = 1.5
[[object]]
shape = "sphere"
material = "paint"
position = [-8, 4, 2]
radius = 2
[[object]]
shape = "cylinder"
material = "asphalt"
position = [12, -6, 3]
radius = 0.8
height = 6
[[object]]
shape = "cylinder"
material = "paint"
position = [-15, 6, 3]
radius = 1.0
height = 6
[[object]]
shape = "sphere"
material = "asphalt"
position = [25, 2, 2]
radius = 2
"#;
        let file = crate::simulate::SceneFile::parse(scene).unwrap();
        let l = file.load().unwrap();
        let sim = crate::simulate::scan(&l.scene, &l.scanner, &l.receiver, 3);
        let (cal, _) = calibrate_scan(&sim.cloud, None, &SelfCalOptions::default()).unwrap();
        let truth = |r: f64| 400.0 / (r * r + 4.0);
        let r_ref = cal.reference_range;
        eprintln!(
            "patches {} points {} ref {r_ref:.1} m",
            cal.patches, cal.points_used
        );
        for (r, z) in cal.range.iter().zip(&cal.range_factor) {
            eprintln!("  Z({r:5.1}) {z:.3}  truth {:.3}", truth(*r) / truth(r_ref));
        }
        for (a, f) in cal.angle_deg.iter().zip(&cal.angle_factor) {
            eprintln!("  g({a:4.0}) {f:.3}  cos {:.3}", a.to_radians().cos());
        }
        eprintln!(
            "  unpinned: {:?} {:?}",
            cal.unpinned_ranges, cal.unpinned_angles
        );
        let z =
            |r: f64| crate::reflectance::attenuation::interpolate(&cal.range, &cal.range_factor, r);
        assert!(
            z(35.0) < 0.25 * z(r_ref),
            "Z(35 m) {} against Z(r_ref) {}",
            z(35.0),
            z(r_ref)
        );
        assert!(z(5.0) > z(r_ref) && z(15.0) < z(r_ref));
        let flagged = cal
            .unpinned_angles
            .iter()
            .filter(|a| a.1 == "seen at about one range only")
            .count();
        assert!(
            flagged >= cal.angle_deg.len() / 2,
            "{:?}",
            cal.unpinned_angles
        );
    }
}

#[cfg(test)]
mod solver {
    use super::*;

    /// Patches whose points spread independently in range and angle: the
    /// fixed-effects solve must return Z and g exactly (noise-free).
    #[test]
    fn independent_range_and_angle_are_recovered() {
        let mut c = PointCloud::default();
        let (mut range, mut inc, mut log_i, mut patch) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut state = 12345u64;
        let mut u = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for p in 0..400u32 {
            let rho = (0.1 + 0.8 * u()).ln();
            for _ in 0..50 {
                let r = 3.0 + 60.0 * u();
                let t = 80.0 * u();
                c.x.push(r);
                c.y.push(0.0);
                c.z.push(0.0);
                range.push(r as f32);
                inc.push(t as f32);
                log_i.push(rho + (100.0 / (r * r + 4.0)).ln() + t.to_radians().cos().ln());
                patch.push(p);
            }
        }
        let o = SelfCalOptions {
            per_ring: false,
            smoothness: 1e-6,
            range_smoothness: Some(1e-9),
            range_knots: Some(12),
            ..Default::default()
        };
        let cal = solve(&c, &patch, &log_i, &range, &inc, None, &o).unwrap();
        let truth =
            |r: f64| (100.0 / (r * r + 4.0)) / (100.0 / (cal.reference_range.powi(2) + 4.0));
        for (r, z) in cal.range.iter().zip(&cal.range_factor) {
            assert!(
                (z / truth(*r) - 1.0).abs() < 0.05,
                "Z({r}) {z} vs {}",
                truth(*r)
            );
        }
        for (a, g) in cal.angle_deg.iter().zip(&cal.angle_factor) {
            if *a <= 80.0 {
                assert!(
                    (g / a.to_radians().cos() - 1.0).abs() < 0.05,
                    "g({a}) {g} vs {}",
                    a.to_radians().cos()
                );
            }
        }
    }
}
