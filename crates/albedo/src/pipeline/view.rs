//! The view job: a cloud as one self-contained interactive HTML page
//! (WebGL through three.js), spatially subsampled to a size a browser
//! holds.

use super::inputs::{read_cloud, values_of};
use super::render::ID_FIELDS;
use super::{write_text, Log};
use crate::cloud::names;
use crate::error::{Error, Result};
use crate::io::ReadOptions;
use crate::render::viewer::{spatial_subsample, viewer_html, ViewerOptions};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Clone, Debug)]
pub struct ViewJob {
    pub input: PathBuf,
    pub output: PathBuf,
    pub read: ReadOptions,
    /// The field coloured when the page opens (any field can be chosen in
    /// it); None: kd where the cloud has it, else intensity.
    pub field: Option<String>,
    /// Points kept by the spatial subsample.
    pub max_points: usize,
    pub title: Option<String>,
}

impl Default for ViewJob {
    fn default() -> Self {
        ViewJob {
            input: PathBuf::new(),
            output: PathBuf::new(),
            read: ReadOptions::default(),
            field: None,
            max_points: 2_000_000,
            title: None,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct ViewReport {
    pub input: String,
    pub output: String,
    pub points: usize,
    /// Points in the page (after the spatial subsample).
    pub shown: usize,
    /// The field coloured when the page opens.
    pub field: String,
    pub fields: Vec<String>,
    pub bytes: usize,
}

pub fn run(job: &ViewJob, log: &mut Log) -> Result<ViewReport> {
    super::check_output(&job.output)?;
    if job.max_points == 0 {
        return Err(Error::Usage("--max-points must be at least 1".into()));
    }
    let cloud = read_cloud(&job.input, &job.read, log)?.cloud;
    let field = match &job.field {
        Some(f) => {
            // It must exist (intensity is offered whenever there is one).
            if f != "intensity" || cloud.intensity.is_none() {
                values_of(&cloud, &job.input, f)?;
            }
            f.clone()
        }
        None if cloud.field(names::KD).is_some() => names::KD.to_string(),
        None => {
            log.note(format!(
                "{}: no kd field (run albedo reflectance first for a k_d map): coloured by intensity",
                job.input.display()
            ));
            "intensity".to_string()
        }
    };
    let keep = spatial_subsample(&cloud, job.max_points);
    if keep.len() < cloud.len() {
        log.note(format!(
            "{}: {} of {} points shown (one per cell of a grid: a spatial subsample, --max-points {})",
            job.input.display(),
            keep.len(),
            cloud.len(),
            job.max_points
        ));
    }
    let shown = cloud.select(&keep);
    let options = ViewerOptions {
        title: job.title.clone().unwrap_or_else(|| {
            format!(
                "{}: {}",
                job.input
                    .file_name()
                    .map_or("".into(), |s| s.to_string_lossy().into_owned()),
                field
            )
        }),
        field: field.clone(),
        id_fields: ID_FIELDS
            .iter()
            .map(|s| s.to_string())
            .chain(["point_source_id".to_string(), "kd_material".to_string()])
            .collect(),
    };
    let page =
        viewer_html(&shown, &options).map_err(|e| Error::bad_input(&job.input, e.to_string()))?;
    write_text(&job.output, &page.html)?;
    Ok(ViewReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        points: cloud.len(),
        shown: shown.len(),
        field,
        fields: page.fields,
        bytes: page.html.len(),
    })
}
