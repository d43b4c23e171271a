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
use rayon::prelude::*;

mod joint;
mod pooled;
mod solver;
#[cfg(test)]
mod tests;

pub use joint::{
    scan_samples, self_calibrate_joint, solve_joint, JointCalibration, Scan, ScanSamples,
};
pub use pooled::PooledSamples;
use solver::solve_with;
pub use solver::Samples;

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
    /// Z is held at the extended-target law r^HELD_RANGE_EXPONENT when
    /// the ranges span less than this (in ln r; 0.1: 10 %), as from an
    /// aircraft: range and what lies there (ground lower than roofs)
    /// cannot be told apart over so little range.
    pub min_range_span: f64,
    /// Hold Z at the extended-target law whatever the span (set when a
    /// free fit gave a Z no receiver has).
    pub hold_range: bool,
    /// Keep Z non-increasing too. Off by default: real receivers are not
    /// monotone — the Ouster OS2's response (read off its own calibrated
    /// reflectivity) rises by half between 12 and 22 m before it falls,
    /// the bistatic overlap of emitter and receiver at short range.
    pub monotone_range: bool,
}

/// Z where it cannot be fitted: an extended target (ground, walls) that
/// fills the beam returns as 1/r² (the lidar equation's inverse-square law;
/// the paper measures Z_att, eq. 1, and gives no law for it).
pub const HELD_RANGE_EXPONENT: f64 = -2.0;

/// A free fit whose Z falls or rises faster than this between two pinned
/// knots (d ln Z / d ln r) is taken as range confounded with what lies
/// there, not a receiver. Real ones stay well inside: on the shared
/// Ouster, KITTI and terrestrial scans the steepest pinned slopes are −6.5
/// (OS1-32 beyond 50 m) and +2.9; mvk-thin's free fit went as r^54.
const PLAUSIBLE_RANGE_SLOPE: (f64, f64) = (-10.0, 10.0);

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
            hold_range: false,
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
    /// Gain per scan of a joint calibration (index = scan), mean 1 in log;
    /// empty for one scan.
    pub scan_gain: Vec<f64>,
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
    /// Where the pinned ranges end: Z held flat below the first (m) and at
    /// r⁻² above the last (m), instead of extrapolated; None where the
    /// data reach the end of the range grid.
    pub held_ends: (Option<f64>, Option<f64>),
    /// Angle knots with too few points, or whose points all come at about
    /// one range (so Z and g cannot be told apart there), or where g was
    /// held at the Lambertian fall.
    pub unpinned_angles: Vec<(f64, &'static str)>,
    /// Z was held at r^HELD_RANGE_EXPONENT (not fitted): the ranges span
    /// too little to fit it, or the free fit was implausible.
    pub range_held_flat: bool,
    /// The held-out error hardly changed across the penalty grid: (its
    /// relative spread, the largest factor between Z at the two ends of
    /// the grid over the pinned ranges). Z's shape is then a choice the
    /// data did not make.
    pub range_undecided: Option<(f64, f64)>,
    /// The free fit set aside as implausible: its steepest slope
    /// d ln Z / d ln r and the ranges (m) between which it came.
    pub range_implausible: Option<(f64, f64, f64)>,
}

impl SelfCalibration {
    /// Whether the data pin Z down at range knot `r` (m).
    pub fn is_pinned(&self, r: f64) -> bool {
        !self
            .unpinned_ranges
            .iter()
            .any(|u| (u - r).abs() <= 1e-9 * r.abs())
    }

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

/// Which points the fit can use (valid, with range, angle within
/// `max_incidence_deg`, normal and a positive intensity), and their log
/// intensity (NaN elsewhere). None without an intensity channel.
pub(super) fn usable_and_log(
    cloud: &PointCloud,
    range: &[f32],
    incidence_deg: &[f32],
    normals: [&[f32]; 3],
    options: &SelfCalOptions,
) -> Option<(Vec<bool>, Vec<f64>)> {
    let intensity = cloud.intensity.as_ref()?;
    let usable: Vec<bool> = (0..cloud.len())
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
    let log_i: Vec<f64> = usable
        .iter()
        .zip(&intensity.values)
        .map(|(&u, &v)| if u { (v as f64).ln() } else { f64::NAN })
        .collect();
    Some((usable, log_i))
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
    let (usable, log_i) = usable_and_log(cloud, range, incidence_deg, normals, options)?;
    let patch = patches(cloud, normals, &log_i, &usable, options);
    let samples = Samples {
        patch: &patch,
        log_i: &log_i,
        range,
        incidence_deg,
        ring,
        scan: None,
    };
    solve(&samples, options)
}

/// The solver alone, for given patches (`u32::MAX`: a point not used).
/// Without a given `range_smoothness`, Z's penalty is the one whose curves
/// best predict held-out patches: patches split in two by id, each half
/// fitted and scored on the other by the robust σ of its within-patch
/// residuals.
pub fn solve(samples: &Samples, options: &SelfCalOptions) -> Option<SelfCalibration> {
    let fit =
        |patch: &[u32], lambda: f64| solve_with(&Samples { patch, ..*samples }, options, lambda);
    if let Some(lambda) = options.range_smoothness {
        return fit(samples.patch, lambda).map(hold_unpinned_ends);
    }
    let folds: [Vec<u32>; 2] = [0u32, 1].map(|f| {
        samples
            .patch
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
        .map(|&lambda| (lambda, cross_validated(samples, &folds, options, lambda)))
        .collect();
    let best = scores
        .iter()
        .filter(|s| s.1.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(RANGE_SMOOTHNESS_GRID[3], |s| s.0);
    let mut cal = fit(samples.patch, best)?;
    if let Some(steep) = implausible_range(&cal) {
        let held = SelfCalOptions {
            hold_range: true,
            range_smoothness: Some(best),
            ..options.clone()
        };
        let mut refit = solve(samples, &held)?;
        refit.range_implausible = Some(steep);
        return Some(refit);
    }
    // Only for a fit that is kept: a held Z has no shape to choose.
    cal.range_undecided = undecided_shape(&cal, &scores, |lambda| fit(samples.patch, lambda));
    cal.range_smoothness_cv = scores;
    Some(hold_unpinned_ends(cal))
}

/// Held-out errors that differ by less than this (relative) across the
/// whole penalty grid do not choose Z's shape.
const CV_UNDECIDED: f64 = 0.01;

/// Where the held-out error is flat across the penalty grid, the data do
/// not choose Z's shape, and the choice follows perturbations as small as
/// tenths of a degree in the normals (SemanticKITTI 000000: 0.8 % from the
/// roughest Z to the smoothest, and the roughest won with one set of
/// normals, the smoothest with another; the AUCs then moved by up to
/// 0.07). Returns (the held-out error's relative spread, the largest
/// factor between Z under the chosen penalty and under the other end of
/// the grid over the pinned knots), or None where the data decide.
fn undecided_shape(
    cal: &SelfCalibration,
    scores: &[(f64, f64)],
    refit: impl Fn(f64) -> Option<SelfCalibration>,
) -> Option<(f64, f64)> {
    let finite = || scores.iter().map(|s| s.1).filter(|v| v.is_finite());
    let lo = finite().fold(f64::INFINITY, f64::min);
    let hi = finite().fold(f64::NEG_INFINITY, f64::max);
    let spread = hi / lo - 1.0;
    if !(spread.is_finite() && spread < CV_UNDECIDED) {
        return None;
    }
    let (first, last) = (scores.first()?.0, scores.last()?.0);
    // The end of the grid farther from the choice, in log λ.
    let chosen = cal.range_smoothness;
    let other = if (chosen / first).ln().abs() > (last / chosen).ln().abs() {
        first
    } else {
        last
    };
    let alt = refit(other)?;
    let apart = cal
        .range
        .iter()
        .zip(cal.range_factor.iter().zip(&alt.range_factor))
        .filter(|(r, _)| cal.is_pinned(**r))
        .map(|(_, (a, b))| (a.ln() - b.ln()).abs())
        .filter(|d| d.is_finite())
        .fold(0.0, f64::max);
    Some((spread, apart.exp()))
}

/// Z beyond the ranges the data pin down is not extrapolated: the
/// smoothness penalty alone would carry the last fitted slope on (OS2-128:
/// r^−1.05 from 59 to 108 m, where the sensor's own calibration falls as
/// r⁻²). Beyond the last pinned knot Z follows the extended-target law
/// r⁻² (the lidar equation for a surface that fills the beam; the paper
/// measures Z_att, eq. 1, and gives no law for it); below the first
/// it is held flat, since there the receiver's near field (overlap, gain)
/// may do anything. Applied to the chosen fit only, not inside the
/// cross-validation: the penalty is chosen on the ranges the data cover.
fn hold_unpinned_ends(mut cal: SelfCalibration) -> SelfCalibration {
    if cal.range_held_flat {
        return cal;
    }
    let pinned = |k: usize| cal.is_pinned(cal.range[k]);
    let n = cal.range.len().min(cal.range_factor.len());
    let (Some(first), Some(last)) = (
        (0..n).find(|&k| pinned(k)),
        (0..n).rev().find(|&k| pinned(k)),
    ) else {
        return cal;
    };
    let (z_first, z_last, r_last) = (
        cal.range_factor[first],
        cal.range_factor[last],
        cal.range[last],
    );
    for k in 0..first {
        cal.range_factor[k] = z_first;
    }
    for k in last + 1..n {
        cal.range_factor[k] = z_last * (cal.range[k] / r_last).powf(HELD_RANGE_EXPONENT);
    }
    cal.held_ends = (
        (first > 0).then(|| cal.range[first]),
        (last + 1 < n).then_some(r_last),
    );
    cal
}

/// The two-fold held-out error of the curves fitted with Z's penalty
/// `lambda` (each half of the patches fitted, scored on the other).
fn cross_validated(
    samples: &Samples,
    folds: &[Vec<u32>; 2],
    options: &SelfCalOptions,
    lambda: f64,
) -> f64 {
    let mut sigma = 0.0;
    for f in 0..2 {
        let train = Samples {
            patch: &folds[f],
            ..*samples
        };
        let held_out = Samples {
            patch: &folds[1 - f],
            ..*samples
        };
        let score = solve_with(&train, options, lambda).map(|cal| held_out_sigma(&cal, &held_out));
        sigma += score.unwrap_or(f64::INFINITY) / 2.0;
    }
    sigma
}

/// The steepest slope of a freely fitted Z between two pinned knots, and
/// where, when it lies beyond [`PLAUSIBLE_RANGE_SLOPE`].
fn implausible_range(cal: &SelfCalibration) -> Option<(f64, f64, f64)> {
    if cal.range_held_flat {
        return None;
    }
    let pinned = |r: f64| cal.is_pinned(r);
    let (lo, hi) = PLAUSIBLE_RANGE_SLOPE;
    cal.range
        .windows(2)
        .zip(cal.range_factor.windows(2))
        .filter(|(r, _)| pinned(r[0]) && pinned(r[1]))
        .map(|(r, z)| {
            (
                (z[1].ln() - z[0].ln()) / (r[1].ln() - r[0].ln()),
                r[0],
                r[1],
            )
        })
        .filter(|(s, _, _)| s.is_finite() && (*s < lo || *s > hi))
        .max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
}

/// Held-out error of `cal` on the points of `patch`, each patch's mean
/// residual removed (its own ρ): the robust σ (1.4826 × median |e|) within
/// each 20 % band of range, averaged over the bands with at least 30
/// points — so that Z must predict every range it spans, not only the few
/// where most points lie.
fn held_out_sigma(cal: &SelfCalibration, s: &Samples) -> f64 {
    let (patch, log_i, range, incidence_deg) = (s.patch, s.log_i, s.range, s.incidence_deg);
    let att = cal.attenuation();
    let gain_of = |ids: Option<&[u32]>, gains: &[f64], i: usize| {
        ids.and_then(|r| gains.get(r[i] as usize))
            .copied()
            .unwrap_or(1.0)
    };
    let mut rows: Vec<(u32, f64, f64)> = (0..patch.len())
        .filter(|&i| patch[i] != u32::MAX && log_i[i].is_finite())
        .map(|i| {
            let gain = gain_of(s.ring, &cal.ring_gain, i) * gain_of(s.scan, &cal.scan_gain, i);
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
