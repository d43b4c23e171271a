//! Controls with no physics in them, so that a claim that k_d helps is
//! measured against what smoothing alone gives: raw intensity averaged over
//! the neighbourhood the k_d map fits over.

use crate::geometry::neighbours::KnnIndex;
use crate::PointCloud;

/// The mean raw intensity of each point's `k` nearest neighbours (itself
/// included), over the points with a finite position and intensity; NaN
/// for the others and without an intensity channel. The k_d map's default
/// neighbourhood is k = 20.
pub fn smoothed_intensity(cloud: &PointCloud, k: usize) -> Vec<f64> {
    let n = cloud.len();
    let mut out = vec![f64::NAN; n];
    let Some(intensity) = &cloud.intensity else {
        return out;
    };
    let v = &intensity.values;
    let index = KnnIndex::build(cloud, |i| {
        cloud.is_valid(i) && v.get(i).is_some_and(|x| x.is_finite())
    });
    let means: Vec<f64> = index.map_knn(
        k.max(1),
        false,
        || (),
        |_, _, ids| {
            let sum: f64 = ids
                .iter()
                .map(|&q| v[index.sorted[q as usize] as usize] as f64)
                .sum();
            sum / ids.len().max(1) as f64
        },
    );
    for (j, m) in means.into_iter().enumerate() {
        out[index.sorted[j] as usize] = m;
    }
    out
}

/// [`smoothed_intensity`] within each group of `ids` (one flight line's
/// neighbours only: the neighbourhood a k_d map split `--by` that field
/// fits over); points whose id is not finite get NaN.
pub fn smoothed_intensity_within(cloud: &PointCloud, k: usize, ids: &[f32]) -> Vec<f64> {
    let mut groups: std::collections::BTreeMap<i64, Vec<usize>> = Default::default();
    for (i, v) in ids.iter().enumerate().take(cloud.len()) {
        if v.is_finite() {
            groups.entry(*v as i64).or_default().push(i);
        }
    }
    let mut out = vec![f64::NAN; cloud.len()];
    for idx in groups.values() {
        let smooth = smoothed_intensity(&cloud.select(idx), k);
        for (&i, v) in idx.iter().zip(smooth) {
            if let Some(slot) = out.get_mut(i) {
                *slot = v;
            }
        }
    }
    out
}

/// A control named on the command line: `smooth` or `smooth:K`.
pub fn parse_control(s: &str) -> Result<usize, String> {
    match s.split_once(':') {
        None if s == "smooth" => Ok(20),
        Some(("smooth", k)) => match k.parse::<usize>() {
            Ok(k) if k >= 1 => Ok(k),
            _ => Err(format!("'{s}': K in smooth:K must be a whole number ≥ 1")),
        },
        _ => Err(format!(
            "'{s}' is not a control (smooth, or smooth:K for K neighbours)"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FieldData, Intensity};

    #[test]
    fn each_point_gets_the_mean_of_its_neighbourhood() {
        let mut c = PointCloud {
            x: vec![0.0, 1.0, 2.0, 10.0, 11.0],
            y: vec![0.0; 5],
            z: vec![0.0; 5],
            ..Default::default()
        };
        c.intensity = Some(Intensity::from_raw(
            "intensity",
            &FieldData::F32(vec![0.2, 0.4, 0.6, 1.0, f32::NAN]),
        ));
        let s = smoothed_intensity(&c, 2);
        assert!((s[0] - 0.3).abs() < 1e-6, "{s:?}");
        assert!((s[2] - 0.5).abs() < 1e-6, "{s:?}");
        assert!(s[4].is_nan());
        assert_eq!(parse_control("smooth"), Ok(20));
        assert_eq!(parse_control("smooth:7"), Ok(7));
        assert!(parse_control("smooth:0").is_err() && parse_control("blur").is_err());
    }

    #[test]
    fn within_groups_a_point_averages_its_own_group_only() {
        let mut c = PointCloud {
            x: vec![0.0, 0.1, 0.2, 0.3],
            y: vec![0.0; 4],
            z: vec![0.0; 4],
            ..Default::default()
        };
        c.intensity = Some(Intensity::from_raw(
            "intensity",
            &FieldData::F32(vec![0.2, 0.9, 0.4, 0.7]),
        ));
        let s = smoothed_intensity_within(&c, 2, &[1.0, 2.0, 1.0, f32::NAN]);
        assert!(
            (s[0] - 0.3).abs() < 1e-6 && (s[2] - 0.3).abs() < 1e-6,
            "{s:?}"
        );
        assert!((s[1] - 0.9).abs() < 1e-6 && s[3].is_nan(), "{s:?}");
    }
}
