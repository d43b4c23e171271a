//! The geometry stage as the jobs run it: normals, range and incidence,
//! computed when the cloud does not carry them, and added as fields.

use super::inputs::{field_f32, in_file};
use super::Log;
use crate::cloud::{names, FieldData, PointCloud};
use crate::error::Result;
use crate::geometry::trajectory::{reconstruct, TrajectoryOptions};
use crate::geometry::{estimate_normals, range_and_incidence, NormalOptions, Normals};
use std::path::Path;

/// `range` and `incidence_deg` per point, and whether they were computed.
pub struct Geometry {
    pub range: Vec<f32>,
    pub incidence_deg: Vec<f32>,
    /// False when the cloud carried both fields already.
    pub computed: bool,
}

/// The cloud's own `range` and `incidence_deg` when it has both, else the
/// geometry stage (normals with `k`, or adaptive when None) is run and its
/// fields added to the cloud.
pub fn ensure_geometry(
    cloud: &mut PointCloud,
    path: &Path,
    k: Option<usize>,
    log: &mut Log,
) -> Result<Geometry> {
    if let (Some(range), Some(incidence_deg)) = (
        field_f32(cloud, names::RANGE),
        field_f32(cloud, names::INCIDENCE_DEG),
    ) {
        return Ok(Geometry {
            range,
            incidence_deg,
            computed: false,
        });
    }
    ensure_origin(cloud, path, log);
    let options = NormalOptions {
        k,
        ..Default::default()
    };
    let normals = log.with_progress("normals", cloud.len(), |p| {
        in_file(path, estimate_normals(cloud, &options, p))
    })?;
    if normals.degenerate > 0 {
        log.warn(format!(
            "{}: {} points have a degenerate neighbourhood: no normal, no k_d",
            path.display(),
            normals.degenerate
        ));
    }
    let g = range_and_incidence(cloud, &normals);
    set_geometry_fields(cloud, normals, g.range.clone(), g.incidence_deg.clone());
    Ok(Geometry {
        range: g.range,
        incidence_deg: g.incidence_deg,
        computed: true,
    })
}

/// Where the file and the caller gave no sensor origin, an airborne
/// scan's trajectory is reconstructed from its multi-return pulses (each
/// point's ray then starts at the sensor's position at its GPS time), and
/// the log says so with the fit's residual; otherwise nothing changes.
pub fn ensure_origin(cloud: &mut PointCloud, path: &Path, log: &mut Log) {
    if cloud.origin.is_known() || cloud.field("gps_time").is_none() {
        return;
    }
    match reconstruct(cloud, &TrajectoryOptions::default()) {
        Ok((tracks, origin)) => {
            let lines: Vec<String> = tracks
                .iter()
                .map(|t| {
                    if t.pulses > 0 {
                        format!(
                            "line {}: {} multi-return pulses, residual {:.2}",
                            t.line, t.pulses, t.residual_m
                        )
                    } else {
                        format!(
                            "line {}: from scan angles, residual {:.2}",
                            t.line, t.residual_m
                        )
                    }
                })
                .collect();
            log.note(format!(
                "{}: no sensor origin stored: each flight line's trajectory was reconstructed from the points ({})",
                path.display(),
                lines.join("; ")
            ));
            cloud.origin = origin;
        }
        Err(e) => log.note(format!(
            "{}: no sensor origin stored, and no trajectory could be reconstructed: {e}",
            path.display()
        )),
    }
}

/// Adds the geometry stage's fields: `nx ny nz curvature planarity range incidence_deg`.
pub fn set_geometry_fields(
    cloud: &mut PointCloud,
    normals: Normals,
    range: Vec<f32>,
    incidence_deg: Vec<f32>,
) {
    for (name, values) in [
        (names::NX, normals.nx),
        (names::NY, normals.ny),
        (names::NZ, normals.nz),
        (names::CURVATURE, normals.curvature),
        ("planarity", normals.planarity),
        (names::RANGE, range),
        (names::INCIDENCE_DEG, incidence_deg),
    ] {
        cloud.set_field(name, FieldData::F32(values));
    }
}

/// Range and incidence of a cloud with normals of `k` neighbours (the
/// adaptive default when None), without adding fields: for the
/// calibration series, whose clouds are read only for their returns.
pub fn range_incidence_of(
    cloud: &PointCloud,
    path: &Path,
    k: Option<usize>,
) -> Result<crate::geometry::RangeIncidence> {
    let options = NormalOptions {
        k,
        ..Default::default()
    };
    let normals = in_file(path, estimate_normals(cloud, &options, &|_| {}))?;
    Ok(range_and_incidence(cloud, &normals))
}
