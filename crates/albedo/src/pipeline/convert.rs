//! The convert job: any readable format to any writable one.

use super::inputs::read_cloud;
use super::{write_cloud, Log};
use crate::error::Result;
use crate::io::{ReadOptions, WriteOptions};
use serde::Serialize;
use std::path::PathBuf;

pub struct ConvertJob {
    pub input: PathBuf,
    pub output: PathBuf,
    pub read: ReadOptions,
    pub write: WriteOptions,
}

#[derive(Debug, Serialize)]
pub struct ConvertReport {
    pub input: String,
    pub output: String,
    pub input_format: String,
    pub points: usize,
    pub fields: Vec<String>,
    /// What the target format cannot hold.
    pub not_kept: Vec<String>,
}

pub fn run(job: &ConvertJob, log: &mut Log) -> Result<ConvertReport> {
    super::check_output(&job.output)?;
    let read = read_cloud(&job.input, &job.read, log)?;
    let cloud = &read.cloud;
    let not_kept = write_cloud(&job.output, cloud, &job.write, log)?;
    Ok(ConvertReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        input_format: read.format.name().to_string(),
        points: cloud.len(),
        fields: cloud.field_names(),
        not_kept,
    })
}
