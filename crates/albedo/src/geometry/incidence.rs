//! Range and incidence angle per point.

use super::normals::Normals;
use crate::cloud::{filled, PointCloud};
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
    let mut out = RangeIncidence {
        range: filled(n, f32::NAN),
        incidence_deg: filled(n, f32::NAN),
        facing_away: 0,
    };
    // Written in place: no per-point tuple buffer on top of the outputs.
    out.facing_away = out
        .range
        .par_iter_mut()
        .zip(out.incidence_deg.par_iter_mut())
        .enumerate()
        .map(|(i, (range, incidence))| {
            let Some(o) = cloud.origin.of_point(i) else {
                return 0;
            };
            let d = [cloud.x[i] - o[0], cloud.y[i] - o[1], cloud.z[i] - o[2]];
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if !cloud.is_valid(i) || r <= 0.0 {
                return 0;
            }
            *range = r as f32;
            let nrm = [
                normals.nx[i] as f64,
                normals.ny[i] as f64,
                normals.nz[i] as f64,
            ];
            let dot = (nrm[0] * d[0] + nrm[1] * d[1] + nrm[2] * d[2]) / r;
            // No normal, no angle (f64::min would turn NaN into 1, i.e. 0°).
            if dot.is_nan() {
                return 0;
            }
            *incidence = dot.abs().min(1.0).acos().to_degrees() as f32;
            // The normal faces the sensor when it points against the ray; a
            // normal at right angles to the ray (|cos| < 1e-6) is neither.
            usize::from(dot > 1e-6)
        })
        .sum();
    out
}
