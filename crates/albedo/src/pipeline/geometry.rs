//! The geometry stage as the jobs run it: normals, range and incidence,
//! computed when the cloud does not carry them, and added as fields.

use super::inputs::{field_f32, in_file};
use super::Log;
use crate::cloud::{names, FieldData, PointCloud};
use crate::error::Result;
use crate::geometry::{estimate_normals, range_and_incidence, JetMode, NormalOptions, Normals};
use std::path::Path;

/// `range` and `incidence_deg` per point, and whether they were computed.
pub struct Geometry {
    pub range: Vec<f32>,
    pub incidence_deg: Vec<f32>,
    /// False when the cloud carried both fields already.
    pub computed: bool,
}

/// The cloud's own `range` and `incidence_deg` when it has both, else the
/// geometry stage (normals with `options`) is run and its
/// fields added to the cloud.
pub fn ensure_geometry(
    cloud: &mut PointCloud,
    path: &Path,
    (options, write_trajectory): (&NormalOptions, Option<&Path>),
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
    compute_geometry(cloud, path, options, write_trajectory, log)
}

/// The normal options for this scan: the adaptive rule's bend term
/// (`NormalOptions::bend`) and the default normal at the point
/// (`JetMode::Adaptive`) off for a spinning scanner's frame — a cloud with
/// a `ring` field, or KITTI's ringless `.bin` —, whose beams sit apart by
/// their own calibration. On the shared KITTI and Ouster frames the bend
/// term moved 5 % of the normals by more than 1° for the worse (road
/// normals' 99th percentile off vertical 12° → 19–23°; the OS2-128's
/// Spearman with its reflectivity 0.973 → 0.967); the jet moved KITTI's
/// self-calibration to another, equally good split of Z(r) from g(θ)
/// (see the README). A jet asked for (`JetMode::Always`) is kept.
pub fn options_for_scan(options: &NormalOptions, cloud: &PointCloud, path: &Path) -> NormalOptions {
    let spinning = kitti_bin(path) || cloud.field(names::RING).is_some();
    let jet = match options.jet {
        JetMode::Adaptive if spinning => JetMode::Never,
        jet => jet,
    };
    NormalOptions {
        bend: options.bend && !spinning,
        jet,
        ..options.clone()
    }
}

/// A KITTI-style `.bin` frame: a spinning scanner's, stored without a ring
/// field.
pub(crate) fn kitti_bin(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("bin"))
}

/// The geometry stage with the given normal options, its fields added to
/// the cloud (whatever it carried).
pub fn compute_geometry(
    cloud: &mut PointCloud,
    path: &Path,
    options: &NormalOptions,
    write_trajectory: Option<&Path>,
    log: &mut Log,
) -> Result<Geometry> {
    super::trajectory::ensure_origin(cloud, path, write_trajectory, log)?;
    let options = options_for_scan(options, cloud, path);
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
        (names::PLANARITY, normals.planarity),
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
    let options = options_for_scan(&options, cloud, path);
    let normals = in_file(path, estimate_normals(cloud, &options, &|_| {}))?;
    Ok(range_and_incidence(cloud, &normals))
}
