//! The normals job: read, estimate normals, range and incidence, write.

use super::geometry::set_geometry_fields;
use super::inputs::{in_file, read_cloud};
use super::{write_cloud, Log};
use crate::error::Result;
use crate::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use crate::io::{ReadOptions, WriteOptions};
use serde::Serialize;
use std::path::PathBuf;

pub struct NormalsJob {
    pub input: PathBuf,
    pub output: PathBuf,
    pub read: ReadOptions,
    pub write: WriteOptions,
    pub normals: NormalOptions,
    /// The names of the method and the neighbour search, for the report.
    pub method_name: String,
    pub neighbours_name: String,
}

/// What the normals job did (the CLI's `--json`).
#[derive(Debug, Serialize)]
pub struct NormalsReport {
    pub input: String,
    pub output: String,
    pub points: usize,
    pub valid_points: usize,
    pub with_normal: usize,
    pub degenerate: usize,
    pub facing_sensor: usize,
    pub share_with_normal: f64,
    pub share_facing_sensor: f64,
    pub method: String,
    pub neighbours: String,
    pub k: Option<usize>,
    /// Where the sensor positions came from: `the file`, `--origin`,
    /// `--trajectory FILE`, `reconstructed from the points` or `unknown`.
    pub sensor_position: String,
}

pub fn run(job: &NormalsJob, log: &mut Log) -> Result<NormalsReport> {
    crate::timing::mark("start");
    super::check_output(&job.output)?;
    let mut cloud = read_cloud(&job.input, &job.read, log)?.cloud;
    crate::timing::mark("read");
    let known_before = cloud.origin.is_known();
    super::trajectory::ensure_origin(
        &mut cloud,
        &job.input,
        job.read.write_trajectory.as_deref(),
        log,
    )?;
    let n = cloud.len();
    let normals = log.with_progress("normals", n, |p| {
        in_file(&job.input, estimate_normals(&cloud, &job.normals, p))
    })?;
    crate::timing::mark("normals");
    let geometry = range_and_incidence(&cloud, &normals);
    crate::timing::mark("range");
    let valid_points = n - normals.invalid;
    let with_normal = normals.nx.iter().filter(|v| !v.is_nan()).count();
    let facing = with_normal - geometry.facing_away;
    warn_of_gaps(job, &cloud, normals.degenerate, normals.invalid, log);
    let report = NormalsReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        points: n,
        valid_points,
        with_normal,
        degenerate: normals.degenerate,
        facing_sensor: facing,
        share_with_normal: with_normal as f64 / valid_points.max(1) as f64,
        share_facing_sensor: facing as f64 / with_normal.max(1) as f64,
        method: job.method_name.clone(),
        neighbours: job.neighbours_name.clone(),
        k: job.normals.k,
        sensor_position: super::trajectory::position_source(
            &job.read,
            known_before,
            cloud.origin.is_known(),
        ),
    };
    set_geometry_fields(&mut cloud, normals, geometry.range, geometry.incidence_deg);
    write_cloud(&job.output, &cloud, &job.write, log)?;
    crate::timing::mark("write");
    Ok(report)
}

/// Says which points got no geometry, and why.
fn warn_of_gaps(
    job: &NormalsJob,
    cloud: &crate::PointCloud,
    degenerate: usize,
    invalid: usize,
    log: &mut Log,
) {
    if degenerate > 0 {
        log.warn(format!(
            "{}: {degenerate} points have a degenerate neighbourhood (fewer than 3 distinct points, or collinear): their normals are NaN",
            job.input.display(),
        ));
    }
    if invalid > 0 {
        log.warn(format!(
            "{}: {invalid} points are not measurements (NaN coordinates or at the sensor origin): their geometry fields are NaN",
            job.input.display(),
        ));
    }
    if !cloud.origin.is_known() {
        log.warn(
            "the sensor origin is unknown: range and incidence_deg are NaN (give --origin x,y,z or --trajectory FILE.csv)",
        );
    }
}
