//! The render job: a colour-mapped picture of any field.

use super::inputs::{read_cloud, values_of};
use super::Log;
use crate::cloud::names;
use crate::error::{Error, Result};
use crate::io::ReadOptions;
use crate::render::image::{render_png, Colormap, RenderOptions, RenderStats, View};
use std::path::PathBuf;

/// Fields whose values are ids: one distinct colour each.
pub const ID_FIELDS: [&str; 5] = [
    names::SEGMENT,
    names::MATERIAL,
    names::LABEL,
    names::INSTANCE,
    "classification",
];

/// Legends list the ids present up to this many.
const MAX_LEGEND: usize = 30;

#[derive(Clone, Debug)]
pub struct RenderJob {
    pub input: PathBuf,
    pub output: PathBuf,
    pub read: ReadOptions,
    pub field: String,
    /// panorama, top, front or perspective.
    pub view: String,
    /// jet, turbo, viridis or gray.
    pub colormap: String,
    pub range: Option<(f64, f64)>,
    pub width: u32,
    pub title: Option<String>,
    /// Colour each id apart (automatic for the id fields).
    pub categorical: bool,
}

pub fn run(job: &RenderJob, log: &mut Log) -> Result<RenderStats> {
    let Some(view) = View::from_name(&job.view) else {
        return Err(Error::Usage(format!(
            "--view {}: one of panorama, top, front, perspective",
            job.view
        )));
    };
    let Some(colormap) = Colormap::from_name(&job.colormap) else {
        return Err(Error::Usage(format!(
            "--colormap {}: one of jet, turbo, viridis, gray",
            job.colormap
        )));
    };
    super::check_output(&job.output)?;
    let cloud = read_cloud(&job.input, &job.read, log)?.cloud;
    let values = values_of(&cloud, &job.input, &job.field)?;
    if view == View::Panorama && !cloud.origin.is_known() && cloud.grid.is_none() {
        return Err(Error::bad_input(
            &job.input,
            "a panorama needs the sensor origin (--origin x,y,z) or a scan grid",
        ));
    }
    let title = job.title.clone().unwrap_or_else(|| {
        format!(
            "{}: {}",
            job.input
                .file_name()
                .map_or("".into(), |s| s.to_string_lossy().into_owned()),
            job.field
        )
    });
    let categorical = job.categorical || ID_FIELDS.contains(&job.field.as_str());
    let legend = if categorical {
        legend_of_ids(&values)
    } else {
        Vec::new()
    };
    render_png(
        &job.output,
        &cloud,
        &values,
        &RenderOptions {
            view,
            colormap,
            range: job.range,
            width: job.width,
            title,
            label: job.field.clone(),
            categorical,
            legend,
        },
    )
}

/// A legend of the ids present, when they are few enough to list.
pub fn legend_of_ids(values: &[f64]) -> Vec<(i64, String)> {
    let mut ids: Vec<i64> = values
        .iter()
        .filter(|v| v.is_finite())
        .map(|&v| v as i64)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    if ids.len() > MAX_LEGEND {
        return Vec::new();
    }
    ids.into_iter().map(|id| (id, id.to_string())).collect()
}
