//! What the jobs read besides the cloud itself: the cloud with its reader's
//! notes, calibration and materials files, fields as f32 and id lists.

use super::Log;
use crate::cloud::PointCloud;
use crate::error::{Error, Result};
use crate::io::{ReadOptions, ReadOutput};
use crate::reflectance::calibrate::CalibrationFile;
use crate::reflectance::materials::MaterialsFile;
use crate::reflectance::{Attenuation, Signature};
use std::path::Path;

/// Files above this size show that they are being read.
const LARGE_FILE: u64 = 64 << 20;

/// Reads a cloud, passing the reader's notes on.
pub fn read_cloud(path: &Path, options: &ReadOptions, log: &mut Log) -> Result<ReadOutput> {
    let large = std::fs::metadata(path).is_ok_and(|m| m.len() > LARGE_FILE);
    let read = if large {
        log.with_progress(&format!("reading {}", path.display()), 0, |_| {
            crate::io::read(path, options)
        })
    } else {
        crate::io::read(path, options)
    }?;
    for n in &read.notes {
        log.note(n.clone());
    }
    let mut read = read;
    if let Some(t) = &options.trajectory {
        super::trajectory::apply_given(&mut read.cloud, path, t, log)?;
    }
    Ok(read)
}

/// A text file, with its name in the error.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// A field as f32 values, if the cloud has it.
pub fn field_f32(cloud: &PointCloud, name: &str) -> Option<Vec<f32>> {
    use rayon::prelude::*;
    let f = cloud.field(name)?;
    // A copy where the column is f32 already; else converted in parallel
    // (value by value, through f64, was a tenth of a grid segment run).
    Some(match &f.data {
        crate::cloud::FieldData::F32(v) => v.clone(),
        data => (0..data.len())
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(|i| data.get_f64(i) as f32)
            .collect(),
    })
}

/// A calibration.toml, parsed, with its name in the error.
pub fn read_calibration(path: &Path) -> Result<CalibrationFile> {
    CalibrationFile::parse(&read_text(path)?).map_err(|e| Error::bad_input(path, e.to_string()))
}

/// Z_att = 1: k_d then still holds the range attenuation.
pub fn unit_attenuation() -> Attenuation {
    Attenuation::Polynomial {
        coefficients: vec![1.0],
    }
}

/// Z_att from a calibration.toml, or 1 (with a warning that k_d is
/// relative). Returns whether a calibration was given.
pub fn load_attenuation(path: Option<&Path>, log: &mut Log) -> Result<(Attenuation, bool)> {
    match path {
        Some(p) => {
            let file = read_calibration(p)?;
            file.attenuation
                .validate()
                .map_err(|e| Error::bad_input(p, e.to_string()))?;
            Ok((file.attenuation, true))
        }
        None => {
            log.warn("no --calibration: Z_att = 1, so k_d is relative (it still holds the range attenuation)");
            Ok((unit_attenuation(), false))
        }
    }
}

/// A materials.toml, parsed, with its name in the error.
pub fn read_materials(path: &Path) -> Result<MaterialsFile> {
    MaterialsFile::parse(&read_text(path)?).map_err(|e| Error::bad_input(path, e.to_string()))
}

/// The best entry of each material in a materials.toml, as signatures.
pub fn load_signatures(path: &Path, log: &mut Log) -> Result<(MaterialsFile, Vec<Signature>)> {
    let file = read_materials(path)?;
    let mut signatures = Vec::new();
    for e in file.materials.iter().filter(|e| e.best) {
        match Signature::from_entry(e) {
            Some(s) => signatures.push(s),
            None => log.warn(format!(
                "{}: material '{}' has an unknown model or a missing parameter ({}); left out",
                path.display(),
                e.name,
                e.model
            )),
        }
    }
    if signatures.is_empty() {
        return Err(Error::bad_input(
            path,
            "no usable [[material]] entry marked best",
        ));
    }
    Ok((file, signatures))
}

/// Parses "1,2,5" into ids.
pub fn parse_ids(s: &str) -> Result<Vec<i64>> {
    s.split(',')
        .map(|p| {
            p.trim().parse::<i64>().map_err(|_| {
                Error::Usage(format!(
                    "'{s}' is not a comma-separated list of integer ids"
                ))
            })
        })
        .collect()
}

/// The values of a field (or the intensity channel, by its name or its
/// source's) as f64.
pub fn values_of(cloud: &PointCloud, path: &Path, name: &str) -> Result<Vec<f64>> {
    if let Some(i) = cloud
        .intensity
        .as_ref()
        .filter(|i| i.source_name == name || name == "intensity")
    {
        return Ok(i.values.iter().map(|v| *v as f64).collect());
    }
    match cloud.field(name) {
        Some(f) => Ok(f.data.to_f64_vec()),
        None => Err(Error::bad_input(
            path,
            format!(
                "no field '{name}' (fields: {})",
                cloud.field_names().join(", ")
            ),
        )),
    }
}

/// Names the file in an error from a step that does not know it.
pub fn in_file<T, E: Into<Error>>(path: &Path, r: std::result::Result<T, E>) -> Result<T> {
    crate::error::ResultExt::context_with(r.map_err(Into::into), || path.display().to_string())
}
