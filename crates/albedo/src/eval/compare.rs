//! Agreement of one surface seen twice: each point of one cloud matched to
//! the nearest point of another on the same surface (within a radius,
//! normals agreeing), and the spread of |ln v_A − ln v_B| over the matches.
//! If k_d is a property of the surface, two scans of it agree where raw
//! intensity, which holds range and angle, does not.

use crate::geometry::neighbours::KnnIndex;
use crate::PointCloud;
use rayon::prelude::*;
use serde::Serialize;

/// Normals (nx, ny, nz) of a cloud, when it has them.
pub type NormalFields<'a> = [&'a [f32]; 3];

#[derive(Clone, Debug)]
pub struct MatchOptions {
    /// Largest distance between matched points; None: three times the
    /// second cloud's median point spacing.
    pub radius: Option<f64>,
    /// Largest angle between matched points' normals (when both have them).
    pub max_normal_deg: f64,
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions {
            radius: None,
            max_normal_deg: 10.0,
        }
    }
}

/// Pairs (point of A, point of B) on the same surface.
#[derive(Clone, Debug, Default)]
pub struct Matches {
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    /// The radius used.
    pub radius: f64,
    /// Whether normals were compared (both clouds had them).
    pub normals_checked: bool,
}

/// The median distance from a point of the index to its nearest other
/// point, from a sample of at most 20,000 points.
pub fn median_spacing(index: &KnnIndex) -> f64 {
    let n = index.len();
    if n < 2 {
        return f64::NAN;
    }
    let stride = (n / 20_000).max(1);
    let mut d: Vec<f64> = (0..n)
        .into_par_iter()
        .step_by(stride)
        .map_init(Vec::new, |ids, j| {
            index.nearest(j, 2, ids);
            let p = index.local[j];
            ids.get(1).map_or(f64::NAN, |&q| {
                let l = index.local[q as usize];
                let sq: f32 = (0..3).map(|a| (l[a] - p[a]) * (l[a] - p[a])).sum();
                (sq as f64).sqrt()
            })
        })
        .filter(|v| v.is_finite())
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// Matches every valid point of `a` (those `keep_a` accepts) to the nearest
/// valid point of `b` (those `keep_b` accepts), within the radius and with
/// normals within the angle.
pub fn match_surfaces(
    (a, keep_a): (&PointCloud, &(dyn Fn(usize) -> bool + Sync)),
    (b, keep_b): (&PointCloud, &(dyn Fn(usize) -> bool + Sync)),
    normals: Option<(NormalFields, NormalFields)>,
    options: &MatchOptions,
) -> Matches {
    let index = KnnIndex::build(b, |i| b.is_valid(i) && keep_b(i));
    let radius = options
        .radius
        .unwrap_or_else(|| 3.0 * median_spacing(&index));
    let cos_max = options.max_normal_deg.to_radians().cos();
    let agree = |i: usize, k: usize| match normals {
        Some((na, nb)) => {
            let dot: f32 = (0..3).map(|c| na[c][i] * nb[c][k]).sum();
            dot.is_finite() && (dot.abs() as f64) >= cos_max
        }
        None => true,
    };
    let pairs: Vec<(u32, u32)> = (0..a.len())
        .into_par_iter()
        .filter(|&i| a.is_valid(i) && keep_a(i))
        .filter_map(|i| {
            // A hair beyond the radius, so that the f32 tree misses none
            // that the check below (in f64, as before) keeps.
            let (j, d) = index.nearest_within([a.x[i], a.y[i], a.z[i]], radius * (1.0 + 1e-5))?;
            let k = *index.sorted.get(j)? as usize;
            (d <= radius && agree(i, k)).then_some((i as u32, k as u32))
        })
        .collect();
    let (a_idx, b_idx) = pairs.into_iter().unzip();
    Matches {
        a: a_idx,
        b: b_idx,
        radius,
        normals_checked: normals.is_some(),
    }
}

/// How closely the matched points agree in one value.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Agreement {
    /// Matched pairs where both values are positive and finite.
    pub pairs: usize,
    /// Median and 90th percentile of |ln v_A − ln v_B|.
    pub median_abs_log_diff: f64,
    pub p90_abs_log_diff: f64,
    /// The median signed ln v_A − ln v_B (a gain between the scans).
    pub median_log_diff: f64,
    /// The interquartile range of ln v over the matched points of A: the
    /// scene's own spread, to read the differences against.
    pub iqr_log: f64,
    /// median |Δ ln| / IQR of ln: below 1, the scans agree better than the
    /// scene's materials differ.
    pub median_over_iqr: f64,
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let k = (((v.len() - 1) as f64) * q).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    *x
}

/// The agreement of `va` (per point of A) and `vb` (per point of B) over
/// the matches whose index into `matches` passes `keep`.
pub fn agreement(va: &[f64], vb: &[f64], m: &Matches, keep: impl Fn(usize) -> bool) -> Agreement {
    let mut diff = Vec::new();
    let mut la = Vec::new();
    for (k, (&i, &j)) in m.a.iter().zip(&m.b).enumerate() {
        let (Some(&x), Some(&y)) = (va.get(i as usize), vb.get(j as usize)) else {
            continue;
        };
        if keep(k) && x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite() {
            diff.push(x.ln() - y.ln());
            la.push(x.ln());
        }
    }
    let pairs = diff.len();
    let median_log_diff = quantile(&mut diff.clone(), 0.5);
    let mut abs: Vec<f64> = diff.iter().map(|d| d.abs()).collect();
    let iqr_log = quantile(&mut la.clone(), 0.75) - quantile(&mut la, 0.25);
    let median = quantile(&mut abs, 0.5);
    Agreement {
        pairs,
        median_abs_log_diff: median,
        p90_abs_log_diff: quantile(&mut abs, 0.9),
        median_log_diff,
        iqr_log,
        median_over_iqr: median / iqr_log,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(offset: f64) -> PointCloud {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..30 {
            for j in 0..30 {
                x.push(i as f64 * 0.1 + offset);
                y.push(j as f64 * 0.1);
            }
        }
        PointCloud {
            z: vec![0.0; x.len()],
            x,
            y,
            ..Default::default()
        }
    }

    #[test]
    fn overlapping_grids_match_where_they_overlap() {
        let (a, b) = (grid(0.0), grid(1.55));
        let all = |_: usize| true;
        let m = match_surfaces((&a, &all), (&b, &all), None, &MatchOptions::default());
        assert!((m.radius - 0.3).abs() < 1e-6, "{}", m.radius);
        // Columns of A at x ≥ 1.25 lie within 0.3 of B (which starts at 1.55).
        assert_eq!(m.a.len(), 30 * 17);
        let va: Vec<f64> = (0..a.len())
            .map(|i| 0.5 + 0.001 * (i % 30) as f64)
            .collect();
        let vb: Vec<f64> = va.iter().map(|v| v * 2.0).collect();
        let g = agreement(&va, &vb, &m, |_| true);
        assert_eq!(g.pairs, m.a.len());
        assert!((g.median_log_diff + 2f64.ln()).abs() < 0.01, "{g:?}");
    }
}
