//! Inputs that are the tiles of one survey (`albedo reflectance
//! tiles/*.laz --out-dir D`): their x/y bounds meet without overlapping, as
//! a survey cut into a grid of files is. Mapped one file at a time, a
//! point near a tile's edge would lose the neighbours across it and a seam
//! would show; so the files are read as one cloud, in spatial tiles with
//! halos that reach into the neighbouring files (as lidR's LAScatalog
//! buffers do), and each file is written back whole, in its own order.

use super::{read_options, SurveyJob, SurveyReport};
use crate::error::Result;
use crate::pipeline::tiles::{default_budget, run_reflectance_tiles, TileInput};
use crate::pipeline::Log;
use std::path::PathBuf;

/// The largest share of the smaller of two files' x/y rectangles that
/// they may have in common and still be tiles of one survey (neighbouring
/// tiles share their edge, and a LAS header's bounds are rounded).
const MAX_OVERLAP: f64 = 0.01;

/// Budget of a tiled survey given no --max-memory where the machine's
/// memory cannot be read.
const FALLBACK_BUDGET: u64 = 4 << 30;

/// Whether the job's inputs are tiles of one survey to be mapped with
/// halos: several LAS/LAZ files whose header bounds overlap by at most
/// [`MAX_OVERLAP`], without materials (a self-calibration is then one
/// over all the tiles).
pub(super) fn is_tiled_survey(job: &SurveyJob, log: &mut Log) -> Result<bool> {
    if job.inputs.len() < 2 || job.no_halos || job.by.is_some() || job.job.materials.is_some() {
        return Ok(false);
    }
    let mut rects = Vec::with_capacity(job.inputs.len());
    for (k, input) in job.inputs.iter().enumerate() {
        match crate::io::header_bounds(input, &read_options(job, k))? {
            Some(r) => rects.push(r),
            None => return Ok(false),
        }
    }
    if !tiles_of_one_survey(&rects) {
        return Ok(false);
    }
    let las_out = match job.job.write.format {
        None => true,
        Some(f) => matches!(f, crate::io::Format::Las | crate::io::Format::Laz),
    };
    if !las_out {
        log.warn(format!(
            "{} inputs are tiles of one survey, but their halos need LAS/LAZ outputs: each is mapped alone, and a seam may show at their edges (drop --to)",
            job.inputs.len()
        ));
    }
    Ok(las_out)
}

/// True when no two rectangles `[x0, y0, x1, y1]` share more than
/// [`MAX_OVERLAP`] of the smaller one's area.
pub(super) fn tiles_of_one_survey(rects: &[[f64; 4]]) -> bool {
    let area = |r: &[f64; 4]| ((r[2] - r[0]) * (r[3] - r[1])).max(0.0);
    rects.iter().enumerate().all(|(i, a)| {
        rects.iter().skip(i + 1).all(|b| {
            let w = a[2].min(b[2]) - a[0].max(b[0]);
            let h = a[3].min(b[3]) - a[1].max(b[1]);
            let common = if w > 0.0 && h > 0.0 { w * h } else { 0.0 };
            common <= MAX_OVERLAP * area(a).min(area(b)).max(1e-12)
        })
    })
}

/// Maps the tiles as one cloud and writes each to its output.
pub(super) fn run_tiled(
    job: &SurveyJob,
    outputs: &[PathBuf],
    log: &mut Log,
) -> Result<SurveyReport> {
    let inputs: Vec<TileInput> = job
        .inputs
        .iter()
        .enumerate()
        .map(|(k, p)| TileInput {
            path: p.clone(),
            read: read_options(job, k),
        })
        .collect();
    let budget = job
        .job
        .max_memory
        .or_else(default_budget)
        .unwrap_or(FALLBACK_BUDGET);
    log.note(format!(
        "{} inputs are tiles of one survey (their x/y bounds meet without overlapping): neighbours are sought across the tiles' edges, within {} MiB (--no-halos maps each alone)",
        inputs.len(),
        budget >> 20
    ));
    let calibration = super::joint_calibration_path(job);
    let summaries = run_reflectance_tiles(
        &job.job,
        (&inputs, outputs),
        calibration.as_deref(),
        budget,
        log,
    )?;
    Ok(SurveyReport {
        inputs: summaries,
        calibrations: calibration
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        joint: calibration.is_some(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_of_files_is_one_survey_and_overlapping_scans_are_not() {
        let grid = [
            [0.0, 0.0, 10.0, 10.0],
            [10.0, 0.0, 20.0, 10.0],
            [0.0, 10.0, 10.0, 20.0],
            [10.0, 10.0, 20.0, 20.0],
        ];
        assert!(tiles_of_one_survey(&grid));
        // Bounds rounded outward by a millimetre still tile.
        assert!(tiles_of_one_survey(&[
            [0.0, 0.0, 10.001, 10.0],
            [9.999, 0.0, 20.0, 10.0]
        ]));
        // Two stations, or two flight strips with side lap, overlap.
        assert!(!tiles_of_one_survey(&[
            [0.0, 0.0, 10.0, 10.0],
            [3.0, -2.0, 13.0, 8.0]
        ]));
        assert!(!tiles_of_one_survey(&[
            [0.0, 0.0, 100.0, 10.0],
            [0.0, 7.0, 100.0, 17.0]
        ]));
    }
}
