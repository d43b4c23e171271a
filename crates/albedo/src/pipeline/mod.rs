//! The pipeline: each command of the `albedo` program as a typed job with
//! a run that returns a report, so that the CLI, the Python package and
//! distributed runs call the same code.
//!
//! A job reads its inputs, strings the stages together (`io` → `geometry`
//! → `reflectance` → `segment` → `eval`, with `render` for pictures) and
//! writes its outputs. It says what happens through a [`Log`] (messages as
//! they come, progress over long loops) and returns what a caller prints
//! or keeps: counts, figures and the paths written.
//!
//! ```no_run
//! use albedo::pipeline::{reflectance, Log, Quiet};
//! let job = reflectance::ReflectanceJob {
//!     input: "frame.bin".into(),
//!     output: "frame_kd.ply".into(),
//!     calibration: reflectance::CalibrationSource::SelfCalibrate(Default::default()),
//!     ..Default::default()
//! };
//! let mut log = Log::new(&Quiet);
//! let report = reflectance::run(&job, &mut log)?;
//! println!("k_d for {} of {} points", report.summary.with_kd, report.summary.points);
//! # Ok::<(), albedo::Error>(())
//! ```

pub mod auto_model;
pub mod calibrate;
pub mod characterize;
pub mod compare;
pub mod convert;
pub mod demo;
pub mod geometry;
pub mod groups;
pub mod info;
pub mod inputs;
mod log;
pub mod normals;
pub mod reflectance;
pub mod render;
pub mod roc;
pub mod segment;
pub mod selfcal;
pub mod simulate;
pub mod survey;
pub mod tiles;
pub mod trajectory;
pub mod view;

pub use log::{Level, Log, Message, Observer, Quiet};

use crate::error::Result;
use crate::io::WriteOptions;
use crate::PointCloud;
use std::path::Path;

/// Writes the cloud (atomically), warning about every field the target
/// format cannot hold; returns those.
pub fn write_cloud(
    path: &Path,
    cloud: &PointCloud,
    options: &WriteOptions,
    log: &mut Log,
) -> Result<Vec<String>> {
    let lost = crate::io::write(path, cloud, options)?;
    for l in &lost {
        log.warn(format!("{}: not kept as it was: {l}", path.display()));
    }
    Ok(lost)
}

/// A JSON number, or null for NaN and infinities.
pub fn json_number(v: f64) -> serde_json::Value {
    serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number)
}

/// Checks, before any work, that `path` can be created: its folder exists.
/// A typo in an output folder then fails at once, not after minutes of
/// computing (and nothing is written).
pub fn check_output(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if path.is_dir() {
        return Err(crate::Error::bad_input(
            path,
            "cannot be written: it is a folder (give a file name)",
        ));
    }
    if dir.is_dir() {
        return Ok(());
    }
    Err(crate::Error::bad_input(
        path,
        format!(
            "cannot be written: the folder {} does not exist",
            dir.display()
        ),
    ))
}

/// Writes a text file atomically.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    crate::io::atomic_write(path, |w| std::io::Write::write_all(w, text.as_bytes()))
}

/// `dir/calibration.toml` + "attenuation" → `dir/calibration_attenuation.png`.
pub fn beside(output: &Path, what: &str) -> std::path::PathBuf {
    let stem = output
        .file_stem()
        .map_or("albedo".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}_{what}.png"))
}
