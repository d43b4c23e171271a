//! The fixed-effects solve of the self-calibration model for one choice of
//! Z's roughness penalty: the design (knots of Z and g, ring columns,
//! points grouped by patch), iteratively reweighted normal equations with
//! the patch means taken out, and what the data could not pin down.

use super::{SelfCalOptions, SelfCalibration, HELD_RANGE_EXPONENT};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Hat-function weights of x on knots `xs`: (index of the left knot, weight of the right).
#[inline]
pub(super) fn hat(xs: &[f64], x: f64) -> (usize, f64) {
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
pub(super) fn non_increasing(v: &mut [f64], w: &[f64]) {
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

/// The per-point inputs of the solve, all of one length.
#[derive(Clone, Copy)]
pub struct Samples<'a> {
    /// Each point's patch (`u32::MAX`: not used).
    pub patch: &'a [u32],
    pub log_i: &'a [f64],
    pub range: &'a [f32],
    pub incidence_deg: &'a [f32],
    pub ring: Option<&'a [u32]>,
    /// Which scan each point came from: a joint calibration's per-scan gain.
    pub scan: Option<&'a [u32]>,
}

impl Samples<'_> {
    pub fn len(&self) -> usize {
        self.patch.len()
    }

    pub fn is_empty(&self) -> bool {
        self.patch.is_empty()
    }
}

/// The design of the solve: for each point used, its log range, its place
/// on the knots, log intensity and patch; the knots of Z (in log range) and g (in
/// degrees); columns Z | g | ring gains | scan gains; the points grouped by
/// patch.
struct Design {
    lr: Vec<f64>,
    y: Vec<f64>,
    rings: Option<Vec<usize>>,
    scans: Option<Vec<usize>>,
    rknots: Vec<f64>,
    aknots: Vec<f64>,
    kr: usize,
    ka: usize,
    nr: usize,
    dim: usize,
    /// Z's knot spacing in log range.
    knot_step: f64,
    /// The log reference range (the median), where Z = 1.
    lref: f64,
    range_held_flat: bool,
    /// Where each patch starts in the points, held in patch order (plus the end).
    starts: Vec<usize>,
    patch_count: usize,
    /// Each point's place on Z's and g's knots.
    cells: Vec<Cell>,
    /// The design's points (held in patch order) in the samples' order.
    in_samples_order: Vec<usize>,
}

/// AᵀWA (row-major) and AᵀWy, summed into.
type Sums<'a> = (&'a mut [f64], &'a mut [f64]);

/// One patch's Σ w B by column, dense, and the columns it touched in the
/// order first touched (a search of a short list for every nonzero had
/// been a fifth of the solve's time).
struct ColumnSums {
    sum: Vec<f64>,
    seen: Vec<bool>,
    touched: Vec<usize>,
}

impl ColumnSums {
    fn new(dim: usize) -> ColumnSums {
        ColumnSums {
            sum: vec![0.0; dim],
            seen: vec![false; dim],
            touched: Vec::new(),
        }
    }

    fn add(&mut self, column: usize, v: f64) {
        if let (Some(s), Some(seen)) = (self.sum.get_mut(column), self.seen.get_mut(column)) {
            if !*seen {
                *seen = true;
                self.touched.push(column);
            }
            *s += v;
        }
    }

    fn clear(&mut self) {
        for &c in &self.touched {
            self.sum[c] = 0.0;
            self.seen[c] = false;
        }
        self.touched.clear();
    }
}

/// A point's hat-function place on Z's knots and on g's: (left knot, weight
/// of the right), found once. Two binary searches a point in every pass of
/// every solve (the normal equations, then the residuals twice) had been
/// the self-calibration's largest cost.
#[derive(Clone, Copy)]
struct Cell {
    range: (usize, f64),
    angle: (usize, f64),
}

impl Design {
    fn new(s: &Samples, options: &SelfCalOptions) -> Option<Design> {
        let (n, patch, log_i) = (s.len(), s.patch, s.log_i);
        let (range, incidence_deg) = (s.range, s.incidence_deg);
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
        // Held in patch order: every pass walks the points patch by patch,
        // and read in the scan's order each patch's rows lay scattered
        // (the same points in the same sequence, so the same sums).
        let (by_patch, starts) =
            grouped_by_patch(&used.iter().map(|&i| patch[i] as usize).collect::<Vec<_>>());
        let used: Vec<usize> = by_patch.iter().map(|&j| used[j]).collect();
        // Where each point of the samples' order now sits: sums over all
        // points keep that order (the same sums, to the last bit).
        let mut in_samples_order = vec![0usize; used.len()];
        for (d, &j) in by_patch.iter().enumerate() {
            if let Some(slot) = in_samples_order.get_mut(j) {
                *slot = d;
            }
        }
        let lr: Vec<f64> = used.iter().map(|&i| (range[i] as f64).ln()).collect();
        let th: Vec<f64> = used.iter().map(|&i| incidence_deg[i] as f64).collect();
        let mut y: Vec<f64> = used.iter().map(|&i| log_i[i]).collect();
        let column =
            |ids: &[u32]| -> Vec<usize> { used.iter().map(|&i| ids[i] as usize).collect() };
        let count = |c: &Option<Vec<usize>>| {
            c.as_ref()
                .map_or(0, |r| r.iter().max().map_or(0, |m| m + 1))
        };
        let rings = s.ring.filter(|_| options.per_ring).map(column);
        let scans = s.scan.map(column);
        let (nr, ns) = (count(&rings), count(&scans));
        // Knots.
        let mut sorted = lr.clone();
        sorted.sort_by(f64::total_cmp);
        let q = |p: f64| sorted[((sorted.len() - 1) as f64 * p) as usize];
        let (lo, hi) = (q(0.01), q(1.0).max(q(0.01) + 1e-3));
        let kr = options
            .range_knots
            .unwrap_or(((hi - lo) / options.range_knot_step.max(1e-3)).round() as usize + 1)
            .clamp(2, 64);
        let rknots: Vec<f64> = (0..kr)
            .map(|k| lo + (hi - lo) * k as f64 / (kr - 1) as f64)
            .collect();
        let ka = (options.max_incidence_deg / options.angle_step_deg).ceil() as usize + 1;
        let aknots: Vec<f64> = (0..ka)
            .map(|k| (k as f64 * options.angle_step_deg).min(options.max_incidence_deg))
            .collect();
        let cells = lr
            .iter()
            .zip(&th)
            .map(|(&l, &t)| Cell {
                range: hat(&rknots, l),
                angle: hat(&aknots, t),
            })
            .collect();
        let lref = q(0.5);
        let range_held_flat = options.hold_range || hi - lo < options.min_range_span;
        if range_held_flat {
            // The held law moves to the data's side: Z's knots stay at 0
            // in the solve and take the law afterwards.
            for (v, &l) in y.iter_mut().zip(&lr) {
                *v -= HELD_RANGE_EXPONENT * (l - lref);
            }
        }
        Some(Design {
            lr,
            y,
            rings,
            scans,
            rknots,
            aknots,
            kr,
            ka,
            nr,
            dim: kr + ka + nr + ns,
            knot_step: (hi - lo) / (kr - 1) as f64,
            lref,
            range_held_flat,
            starts,
            patch_count,
            cells,
            in_samples_order,
        })
    }

    /// Σ w over the points, summed in the samples' order.
    fn total_weight(&self, w: &[f64]) -> f64 {
        self.in_samples_order
            .iter()
            .map(|&d| w.get(d).copied().unwrap_or(0.0))
            .sum()
    }

    fn points(&self) -> usize {
        self.y.len()
    }

    /// Nonzeros of one point's design row: (column, value), at most 6.
    fn row(&self, j: usize, out: &mut [(usize, f64); 6]) -> usize {
        let Cell { range, angle } = self.cells[j];
        let (i, f) = range;
        out[0] = (i, 1.0 - f);
        out[1] = (i + 1, f);
        let (i, f) = angle;
        out[2] = (self.kr + i, 1.0 - f);
        out[3] = (self.kr + i + 1, f);
        let mut k = 4;
        if let Some(r) = &self.rings {
            out[k] = (self.kr + self.ka + r[j], 1.0);
            k += 1;
        }
        if let Some(s) = &self.scans {
            out[k] = (self.kr + self.ka + self.nr + s[j], 1.0);
            k += 1;
        }
        k
    }

    fn predict(&self, c: &[f64], j: usize) -> f64 {
        let mut buf = [(0usize, 0.0f64); 6];
        let k = self.row(j, &mut buf);
        buf[..k].iter().map(|&(col, v)| c[col] * v).sum::<f64>()
    }

    /// One patch's share of the weighted normal equations, its means taken
    /// out: Σw(B−B̄)(B−B̄)ᵀ = ΣwBBᵀ − (ΣwB)(ΣwB)ᵀ/Σw, likewise for Bᵀy.
    fn add_patch(
        &self,
        members: std::ops::Range<usize>,
        w: &[f64],
        sums: &mut ColumnSums,
        (ata, atb): Sums<'_>,
    ) {
        let dim = self.dim;
        let mut sw = 0.0;
        let mut swy = 0.0;
        let mut buf = [(0usize, 0.0f64); 6];
        for j in members {
            let k = self.row(j, &mut buf);
            let wj = w[j];
            sw += wj;
            swy += wj * self.y[j];
            for a in 0..k {
                let (ca, va) = buf[a];
                atb[ca] += wj * va * self.y[j];
                for &(cb, vb) in &buf[..k] {
                    ata[ca * dim + cb] += wj * va * vb;
                }
                sums.add(ca, wj * va);
            }
        }
        if sw > 0.0 {
            for &ca in &sums.touched {
                let va = sums.sum[ca];
                atb[ca] -= va * swy / sw;
                for &cb in &sums.touched {
                    ata[ca * dim + cb] -= va * sums.sum[cb] / sw;
                }
            }
        }
        sums.clear();
    }

    /// The weighted normal equations (AᵀWA, AᵀWy) with the patch effects
    /// eliminated exactly (the fixed-effects "within" estimator).
    fn normal_equations(&self, w: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let dim = self.dim;
        // Patches in chunks of a size fixed by their count (not by the
        // threads), summed in order: the same sums on any machine and run.
        let patches = self.starts.len().saturating_sub(1);
        let chunk = patches.div_ceil(64).max(256);
        let windows: Vec<&[usize]> = self.starts.windows(2).collect();
        let partial: Vec<(Vec<f64>, Vec<f64>)> = windows
            .par_chunks(chunk)
            .map(|wins| {
                let (mut ata, mut atb) = (vec![0.0f64; dim * dim], vec![0.0f64; dim]);
                let mut sums = ColumnSums::new(dim);
                for win in wins {
                    self.add_patch(win[0]..win[1], w, &mut sums, (&mut ata, &mut atb));
                }
                (ata, atb)
            })
            .collect();
        partial.into_iter().fold(
            (vec![0.0f64; dim * dim], vec![0.0f64; dim]),
            |(mut a1, mut b1), (a2, b2)| {
                a1.iter_mut().zip(&a2).for_each(|(x, y)| *x += y);
                b1.iter_mut().zip(&b2).for_each(|(x, y)| *x += y);
                (a1, b1)
            },
        )
    }

    /// Solves the normal equations with the smoothness penalties on each
    /// curve's second differences and a tiny ridge that fixes the
    /// constants the patch effects leave free (normalised afterwards).
    /// Z's penalty approximates ∫ f''² d ln r: (Δ²/h²)² · h per knot.
    fn solve_penalised(
        &self,
        (ata, atb): (&[f64], Vec<f64>),
        total: f64,
        (range_smoothness, smoothness): (f64, f64),
    ) -> Option<Vec<f64>> {
        let (dim, kr, ka) = (self.dim, self.kr, self.ka);
        let mut a = DMatrix::from_row_slice(dim, dim, ata);
        let lz = range_smoothness * total / self.knot_step.powi(3);
        let lg = smoothness * total;
        if self.range_held_flat {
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
            a[(i, i)] += 1e-6 * total.max(1.0) / self.points() as f64;
        }
        let c = a.lu().solve(&DVector::from_vec(atb))?;
        Some(c.iter().copied().collect())
    }

    /// Shapes and normalises the coefficients: monotone where asked,
    /// Z(r_ref) = 1, g(0°) = 1, g at or above cos θ where asked, ring gains
    /// and scan gains each of mean 1 (all in log).
    fn normalise(&self, coef: &mut [f64], ata: &[f64], options: &SelfCalOptions) {
        let (dim, kr, ka, nr) = (self.dim, self.kr, self.ka, self.nr);
        let mass = |i: usize| ata[i * dim + i].max(1e-9);
        if options.monotone_range {
            let mass_r: Vec<f64> = (0..kr).map(mass).collect();
            non_increasing(&mut coef[..kr], &mass_r);
        }
        if options.monotone {
            let mass_a: Vec<f64> = (kr..kr + ka).map(mass).collect();
            non_increasing(&mut coef[kr..kr + ka], &mass_a);
        }
        let (i, f) = hat(&self.rknots, self.lref);
        let zshift = coef[i] * (1.0 - f) + coef[i + 1] * f;
        coef[..kr].iter_mut().for_each(|v| *v -= zshift);
        let gshift = coef[kr];
        coef[kr..kr + ka].iter_mut().for_each(|v| *v -= gshift);
        if self.range_held_flat {
            coef[..kr].iter_mut().for_each(|v| *v = 0.0);
        }
        if options.lambertian_floor {
            for (c, &deg) in coef[kr..kr + ka].iter_mut().zip(&self.aknots) {
                *c = c.max(deg.to_radians().cos().max(1e-3).ln());
            }
        }
        for gains in [kr + ka..kr + ka + nr, kr + ka + nr..dim] {
            if !gains.is_empty() {
                let mean = coef[gains.clone()].iter().sum::<f64>() / gains.len() as f64;
                coef[gains].iter_mut().for_each(|v| *v -= mean);
            }
        }
    }

    /// Residuals from the patch means of what the curves leave; sets the
    /// Huber weights and returns the robust σ.
    fn reweight(&self, coef: &[f64], w: &mut [f64], huber: f64) -> f64 {
        let mut e = vec![0.0f64; self.points()];
        for win in self.starts.windows(2) {
            let members = win[0]..win[1];
            let (mut sw, mut s) = (0.0, 0.0);
            for j in members.clone() {
                // What the curves leave, kept to take the patch's mean from.
                e[j] = self.y[j] - self.predict(coef, j);
                s += w[j] * e[j];
                sw += w[j];
            }
            let rho = if sw > 0.0 { s / sw } else { 0.0 };
            for j in members {
                e[j] -= rho;
            }
        }
        let mut abs: Vec<f64> = e.iter().map(|v| v.abs()).collect();
        let mid = abs.len() / 2;
        let (_, med, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
        let sigma = (1.4826 * *med).max(1e-6);
        let c = huber * sigma;
        for (wj, ej) in w.iter_mut().zip(&e) {
            *wj = if ej.abs() <= c { 1.0 } else { c / ej.abs() };
        }
        sigma
    }

    /// Ranges with too few points to pin Z down, and angles g cannot be
    /// told apart from Z at (too few points, one range only, or held at
    /// the Lambertian floor).
    fn unpinned(&self, gc: &[f64], lambertian_floor: bool) -> (Vec<f64>, Vec<(f64, &'static str)>) {
        let (kr, ka, m) = (self.kr, self.ka, self.points());
        let mut r_mass = vec![0.0; kr];
        let mut a_mass = vec![0.0; ka];
        let mut a_logr: Vec<Vec<f64>> = vec![Vec::new(); ka];
        for &j in self.in_samples_order.iter().take(m) {
            let Some(cell) = self.cells.get(j) else {
                continue;
            };
            let (i, f) = cell.range;
            r_mass[i] += 1.0 - f;
            r_mass[i + 1] += f;
            let (i, f) = cell.angle;
            let nearest = if f < 0.5 { i } else { i + 1 };
            a_mass[i] += 1.0 - f;
            a_mass[i + 1] += f;
            a_logr[nearest].push(self.lr[j]);
        }
        let min_mass = (m as f64 * 0.002).max(30.0);
        let unpinned_ranges = self
            .rknots
            .iter()
            .zip(&r_mass)
            .filter(|(_, &c)| c < min_mass)
            .map(|(k, _)| k.exp())
            .collect();
        let aknots = &self.aknots;
        let mut unpinned_angles = Vec::new();
        for (k, mut v) in a_logr.into_iter().enumerate() {
            if a_mass[k] < min_mass {
                unpinned_angles.push((aknots[k], "too few points"));
                continue;
            }
            v.sort_by(f64::total_cmp);
            // Mass from both sides, but no point nearest this knot.
            let (Some(q3), Some(q1)) = (v.get(v.len() * 3 / 4), v.get(v.len() / 4)) else {
                unpinned_angles.push((aknots[k], "too few points"));
                continue;
            };
            let iqr = q3 - q1;
            // The middle half of the ranges within ±10 %: one range only.
            if iqr < 0.2 {
                unpinned_angles.push((aknots[k], "seen at about one range only"));
            }
        }
        if lambertian_floor {
            for (k, (&c, &deg)) in gc.iter().zip(aknots).enumerate() {
                let floor = deg.to_radians().cos().max(1e-3).ln();
                if k > 0 && c <= floor + 1e-9 && !unpinned_angles.iter().any(|a| a.0 == deg) {
                    unpinned_angles.push((deg, "held at the Lambertian fall cos θ"));
                }
            }
        }
        (unpinned_ranges, unpinned_angles)
    }
}

/// Point indices sorted by patch id, and where each patch starts (plus the end).
fn grouped_by_patch(pid: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let m = pid.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_unstable_by_key(|&j| pid[j]);
    let mut starts = vec![0usize];
    for k in 1..m {
        if pid[order[k]] != pid[order[k - 1]] {
            starts.push(k);
        }
    }
    starts.push(m);
    (order, starts)
}

/// The self-calibration for one roughness penalty on Z: iteratively
/// reweighted least squares of `log I = ρ(patch) + log Z + log g [+ gain]`
/// with the patch effects eliminated (plain alternation between ρ and the
/// curves, backfitting, crawls here: with small patches it stalls near
/// flat curves), all curve coefficients solved together.
pub(super) fn solve_with(
    samples: &Samples,
    options: &SelfCalOptions,
    range_smoothness: f64,
) -> Option<SelfCalibration> {
    let d = Design::new(samples, options)?;
    let m = d.points();
    let mut coef = vec![0.0f64; d.dim];
    let mut w = vec![1.0f64; m];
    let mut sigma = 1.0;
    for _ in 0..options.iterations.max(1) {
        let (ata, atb) = d.normal_equations(&w);
        let total = d.total_weight(&w);
        let Some(c) = d.solve_penalised((&ata, atb), total, (range_smoothness, options.smoothness))
        else {
            break;
        };
        coef = c;
        d.normalise(&mut coef, &ata, options);
        sigma = d.reweight(&coef, &mut w, options.huber);
    }
    let (kr, ka, nr) = (d.kr, d.ka, d.nr);
    let gc: Vec<f64> = coef[kr..kr + ka].to_vec();
    let (unpinned_ranges, unpinned_angles) = d.unpinned(&gc, options.lambertian_floor);
    Some(SelfCalibration {
        range: d.rknots.iter().map(|v| v.exp()).collect(),
        range_factor: if d.range_held_flat {
            d.rknots
                .iter()
                .map(|l| (HELD_RANGE_EXPONENT * (l - d.lref)).exp())
                .collect()
        } else {
            coef[..kr].iter().map(|v| v.exp()).collect()
        },
        reference_range: d.lref.exp(),
        angle_deg: d.aknots.clone(),
        angle_factor: gc.iter().map(|v| v.exp()).collect(),
        ring_gain: coef[kr + ka..kr + ka + nr]
            .iter()
            .map(|v| v.exp())
            .collect(),
        scan_gain: coef[kr + ka + nr..].iter().map(|v| v.exp()).collect(),
        patches: d.patch_count,
        points_used: m,
        residual_sigma: sigma,
        range_smoothness,
        range_smoothness_cv: Vec::new(),
        range_held_flat: d.range_held_flat,
        range_implausible: None,
        range_undecided: None,
        held_ends: (None, None),
        unpinned_ranges,
        unpinned_angles,
    })
}
