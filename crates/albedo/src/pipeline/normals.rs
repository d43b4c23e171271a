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
    /// Work in tiles within this many bytes (`--max-memory`); None: in
    /// memory unless the input would not fit in half the machine's memory.
    pub max_memory: Option<u64>,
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
    /// Tiles of an out-of-core run (`--max-memory`); absent in memory.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tiles: Option<usize>,
    /// Points of a tiled run whose neighbourhood reached past their tile's
    /// halo (their normals may differ from an in-memory run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points_past_halo: Option<usize>,
}

pub fn run(job: &NormalsJob, log: &mut Log) -> Result<NormalsReport> {
    crate::timing::mark("start");
    super::check_output(&job.output)?;
    if let Some(budget) = tile_budget(
        (&job.input, &job.output),
        (&job.read, &job.write),
        job.max_memory,
        log,
    )? {
        return super::tiles::run_normals(job, budget, log);
    }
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
    let options = super::geometry::options_for_scan(&job.normals, &cloud, &job.input);
    let normals = log.with_progress("normals", n, |p| {
        in_file(&job.input, estimate_normals(&cloud, &options, p))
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
        tiles: None,
        points_past_halo: None,
    };
    set_geometry_fields(&mut cloud, normals, geometry.range, geometry.incidence_deg);
    write_cloud(&job.output, &cloud, &job.write, log)?;
    crate::timing::mark("write");
    Ok(report)
}

/// The memory budget of a tiled run: `--max-memory`, or half the machine's
/// available memory when a LAS/LAZ input would not fit in it (said in a note).
pub(crate) fn tile_budget(
    (input, output): (&std::path::Path, &std::path::Path),
    (read, write): (&ReadOptions, &WriteOptions),
    max_memory: Option<u64>,
    log: &mut Log,
) -> Result<Option<u64>> {
    if max_memory.is_some() {
        return Ok(max_memory);
    }
    let (Some(points), Some(budget)) = (
        crate::io::point_count(input, read)?,
        super::tiles::default_budget(),
    ) else {
        return Ok(None);
    };
    let las_out = matches!(
        write
            .format
            .or_else(|| crate::io::Format::from_path(output)),
        Some(crate::io::Format::Las | crate::io::Format::Laz)
    );
    if !super::tiles::needs_tiles(points, budget) || !las_out {
        return Ok(None);
    }
    log.note(format!(
        "{}: {points} points would not fit in half the available memory: working in tiles within {} MiB (--max-memory sets it)",
        input.display(),
        budget >> 20
    ));
    Ok(Some(budget))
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
