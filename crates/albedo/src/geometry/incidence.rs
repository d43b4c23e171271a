//! Range and incidence angle per point.

use super::normals::Normals;
use crate::cloud::PointCloud;
use rayon::prelude::*;

/// `range` (m) = |p − origin|; `incidence_deg` = arccos(|n · ray|) in degrees,
/// the angle θ of eq. 1 between the laser ray and the surface normal.
#[derive(Clone, Debug, Default)]
pub struct RangeIncidence {
    pub range: Vec<f32>,
    pub incidence_deg: Vec<f32>,
    /// Points whose normal faces away from the sensor (n · (origin − p) < 0,
    /// beyond rounding at 90° incidence).
    pub facing_away: usize,
}

pub fn range_and_incidence(cloud: &PointCloud, normals: &Normals) -> RangeIncidence {
    let n = cloud.len();
    let per_point: Vec<(f32, f32, bool)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let Some(o) = cloud.origin.of_point(i) else {
                return (f32::NAN, f32::NAN, false);
            };
            let d = [cloud.x[i] - o[0], cloud.y[i] - o[1], cloud.z[i] - o[2]];
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if !cloud.is_valid(i) || r <= 0.0 {
                return (f32::NAN, f32::NAN, false);
            }
            let nrm = [
                normals.nx[i] as f64,
                normals.ny[i] as f64,
                normals.nz[i] as f64,
            ];
            let dot = (nrm[0] * d[0] + nrm[1] * d[1] + nrm[2] * d[2]) / r;
            let theta = dot.abs().min(1.0).acos().to_degrees();
            // The normal faces the sensor when it points against the ray; a
            // normal at right angles to the ray (|cos| < 1e-6) is neither.
            (r as f32, theta as f32, dot > 1e-6)
        })
        .collect();
    let mut out = RangeIncidence {
        range: Vec::with_capacity(n),
        incidence_deg: Vec::with_capacity(n),
        facing_away: 0,
    };
    for (r, t, away) in per_point {
        out.range.push(r);
        out.incidence_deg.push(t);
        out.facing_away += away as usize;
    }
    out
}
