//! Pieces shared by the commands that chain stages: the geometry stage when
//! its fields are missing, and loading calibration and material files.

use crate::output::warn;
use albedo::cloud::names;
use albedo::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use albedo::reflectance::calibrate::CalibrationFile;
use albedo::reflectance::materials::MaterialsFile;
use albedo::reflectance::{Attenuation, Signature};
use albedo::{FieldData, PointCloud};
use anyhow::Context;
use std::path::Path;

/// Clouds above this size get a progress bar.
pub const PROGRESS_POINTS: usize = 1_000_000;

/// A progress bar for `n` points when n is large (hidden when not a terminal).
pub fn progress_bar(n: usize, what: &str) -> Option<indicatif::ProgressBar> {
    (n > PROGRESS_POINTS).then(|| {
        let bar = indicatif::ProgressBar::new(n as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(&format!(
                "{what} {{bar:40}} {{pos}}/{{len}} points ({{per_sec}}, {{eta}})"
            ))
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    })
}

/// A field as f32 values, if the cloud has it.
pub fn field_f32(cloud: &PointCloud, name: &str) -> Option<Vec<f32>> {
    let f = cloud.field(name)?;
    Some(
        (0..f.data.len())
            .map(|i| f.data.get_f64(i) as f32)
            .collect(),
    )
}

/// `range` and `incidence_deg` per point: the cloud's own fields when it has
/// both, else the geometry stage is run and its fields added to the cloud.
/// Returns (range, incidence_deg, whether the stage ran).
pub fn ensure_geometry(
    cloud: &mut PointCloud,
    path: &Path,
    k: Option<usize>,
) -> anyhow::Result<(Vec<f32>, Vec<f32>, bool)> {
    if let (Some(r), Some(t)) = (
        field_f32(cloud, names::RANGE),
        field_f32(cloud, names::INCIDENCE_DEG),
    ) {
        return Ok((r, t, false));
    }
    let bar = progress_bar(cloud.len(), "normals");
    let progress = |d: usize| {
        if let Some(b) = &bar {
            b.inc(d as u64)
        }
    };
    let normals = estimate_normals(
        cloud,
        &NormalOptions {
            k,
            ..Default::default()
        },
        &progress,
    )
    .with_context(|| format!("{}", path.display()))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if normals.degenerate > 0 {
        warn(&format!(
            "{}: {} points have a degenerate neighbourhood: no normal, no k_d",
            path.display(),
            normals.degenerate
        ));
    }
    let g = range_and_incidence(cloud, &normals);
    set_geometry_fields(cloud, normals, g.range.clone(), g.incidence_deg.clone());
    Ok((g.range, g.incidence_deg, true))
}

/// Adds the geometry stage's fields: `nx ny nz curvature planarity range incidence_deg`.
pub fn set_geometry_fields(
    cloud: &mut PointCloud,
    normals: albedo::geometry::Normals,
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

fn read_text(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))
}

/// Z_att from a calibration.toml, or 1 (with a warning that k_d is relative).
pub fn load_attenuation(path: Option<&Path>) -> anyhow::Result<(Attenuation, bool)> {
    match path {
        Some(p) => {
            let file = CalibrationFile::parse(&read_text(p)?)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            file.attenuation
                .validate()
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            Ok((file.attenuation, true))
        }
        None => {
            warn("no --calibration: Z_att = 1, so k_d is relative (it still holds the range attenuation)");
            Ok((
                Attenuation::Polynomial {
                    coefficients: vec![1.0],
                },
                false,
            ))
        }
    }
}

/// The best entry of each material in a materials.toml, as signatures.
pub fn load_signatures(path: &Path) -> anyhow::Result<(MaterialsFile, Vec<Signature>)> {
    let file = MaterialsFile::parse(&read_text(path)?)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let mut signatures = Vec::new();
    for e in file.materials.iter().filter(|e| e.best) {
        match Signature::from_entry(e) {
            Some(s) => signatures.push(s),
            None => warn(&format!(
                "{}: material '{}' has an unknown model or a missing parameter ({}); left out",
                path.display(),
                e.name,
                e.model
            )),
        }
    }
    if signatures.is_empty() {
        anyhow::bail!(
            "{}: no usable [[material]] entry marked best",
            path.display()
        );
    }
    Ok((file, signatures))
}

/// Parses "1,2,5" into ids.
pub fn parse_ids(s: &str) -> Result<Vec<i64>, String> {
    s.split(',')
        .map(|p| {
            p.trim()
                .parse::<i64>()
                .map_err(|_| format!("'{s}' is not a comma-separated list of integer ids"))
        })
        .collect()
}
