//! The characterize job: every reflectance model fitted to scans of a
//! material at several angles (the paper's setup II, Fig. 5–9), or
//! materials files merged.

use super::inputs::{read_calibration, read_cloud, read_materials, unit_attenuation};
use super::{beside, geometry::range_incidence_of, write_text, Log};
use crate::error::{Error, Result};
use crate::io::ReadOptions;
use crate::reflectance::materials::{MaterialEntry, MaterialsFile};
use crate::reflectance::{fit_model, model_by_name, Attenuation, FitOptions, MODELS};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Incidence angles must span at least this much for a shape parameter.
const MIN_ANGLE_SPAN_DEG: f64 = 5.0;

#[derive(Clone, Debug)]
pub struct CharacterizeJob {
    /// Scans of the material at several angles.
    pub files: Vec<PathBuf>,
    /// One material for all files (None: one per file, named by its stem).
    pub name: Option<String>,
    pub calibration: Option<PathBuf>,
    /// Merge these materials files instead of fitting.
    pub merge: Vec<PathBuf>,
    pub output: PathBuf,
    pub huber: Option<f64>,
    pub k: Option<usize>,
    pub read: ReadOptions,
}

/// One material's fit (the CLI's `--json`).
#[derive(Debug, Serialize)]
pub struct MaterialSummary {
    pub name: String,
    pub points: usize,
    pub angle_span_deg: f64,
    pub models: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct CharacterizeReport {
    pub output: String,
    pub materials: Vec<MaterialSummary>,
    /// Every entry written (all models of all materials).
    #[serde(skip)]
    pub entries: MaterialsFile,
    /// True when files were merged rather than fitted.
    #[serde(skip)]
    pub merged: bool,
}

pub fn run(job: &CharacterizeJob, log: &mut Log) -> Result<CharacterizeReport> {
    super::check_output(&job.output)?;
    if !job.merge.is_empty() {
        return merge(job);
    }
    if job.files.is_empty() {
        return Err(Error::Usage(
            "give the scans to characterize (or --merge A.toml B.toml)".into(),
        ));
    }
    let attenuation = match &job.calibration {
        Some(p) => read_calibration(p)?.attenuation,
        None => {
            log.warn("no --calibration: Z_att = 1, so k_d absorbs the range attenuation");
            unit_attenuation()
        }
    };
    let mut out = MaterialsFile::default();
    let mut materials = Vec::new();
    for (name, files) in groups(job) {
        let (theta, value) = returns_of(job, &files, &attenuation, log)?;
        if theta.is_empty() {
            return Err(Error::Usage(format!(
                "{name}: no point with a range, a normal and an intensity to fit (too few points, or no sensor origin)"
            )));
        }
        let span_deg = angle_span_deg(&theta);
        let fitted = fit_every_model(job, &name, &theta, &value, span_deg, log)?;
        let plot = beside(
            &job.output,
            &format!("{}_angle", name.replace([' ', '/'], "_")),
        );
        plot_angle_response(&plot, &name, &theta, &value, &fitted)?;
        materials.push(MaterialSummary {
            name: name.clone(),
            points: theta.len(),
            angle_span_deg: span_deg,
            models: fitted.iter().map(|e| e.model.clone()).collect(),
        });
        out.merge(MaterialsFile { materials: fitted });
    }
    write_text(&job.output, &out.to_toml())?;
    write_bars(&out, &job.output)?;
    Ok(CharacterizeReport {
        output: job.output.display().to_string(),
        materials,
        entries: out,
        merged: false,
    })
}

fn merge(job: &CharacterizeJob) -> Result<CharacterizeReport> {
    let mut all = MaterialsFile::default();
    for path in &job.merge {
        all.merge(read_materials(path)?);
    }
    write_text(&job.output, &all.to_toml())?;
    write_bars(&all, &job.output)?;
    Ok(CharacterizeReport {
        output: job.output.display().to_string(),
        materials: Vec::new(),
        entries: all,
        merged: true,
    })
}

/// Groups of files: one material for all, or one per file.
fn groups(job: &CharacterizeJob) -> Vec<(String, Vec<PathBuf>)> {
    match &job.name {
        Some(n) => vec![(n.clone(), job.files.clone())],
        None => job
            .files
            .iter()
            .map(|p| {
                (
                    p.file_stem()
                        .map_or("material".into(), |s| s.to_string_lossy().into_owned()),
                    vec![p.clone()],
                )
            })
            .collect(),
    }
}

/// (θ in radians, I / Z_att) of every point of the files with a geometry.
fn returns_of(
    job: &CharacterizeJob,
    files: &[PathBuf],
    attenuation: &Attenuation,
    log: &mut Log,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let (mut theta, mut value) = (Vec::new(), Vec::new());
    for path in files {
        let cloud = read_cloud(path, &job.read, log)?.cloud;
        let Some(intensity) = &cloud.intensity else {
            return Err(Error::bad_input(path, "has no intensity channel"));
        };
        let g = range_incidence_of(&cloud, path, job.k)?;
        for ((&r, &t), &i) in g.range.iter().zip(&g.incidence_deg).zip(&intensity.values) {
            let (r, t) = (r as f64, (t as f64).to_radians());
            let z = attenuation.evaluate(r);
            if r.is_finite() && t.is_finite() && z > 0.0 {
                theta.push(t);
                value.push(i as f64 / z);
            }
        }
    }
    Ok((theta, value))
}

fn angle_span_deg(theta: &[f64]) -> f64 {
    let span = theta.iter().fold(f64::NEG_INFINITY, |a, &t| a.max(t))
        - theta.iter().fold(f64::INFINITY, |a, &t| a.min(t));
    span.to_degrees()
}

/// Every model whose parameters the data pin down.
fn fit_every_model(
    job: &CharacterizeJob,
    name: &str,
    theta: &[f64],
    value: &[f64],
    span_deg: f64,
    log: &mut Log,
) -> Result<Vec<MaterialEntry>> {
    let mut fitted = Vec::new();
    for model in MODELS {
        let span_ok = span_deg.is_finite() && span_deg >= MIN_ANGLE_SPAN_DEG;
        if model.parameter_count() > 1 && !span_ok {
            log.warn(format!(
                "{name}: {} not fitted: the incidence angles span only {span_deg:.1}° (need {MIN_ANGLE_SPAN_DEG}° to determine its shape)",
                model.name()
            ));
            continue;
        }
        let options = FitOptions {
            huber_k: job.huber,
            ..Default::default()
        };
        match fit_model(model, theta, value, &options) {
            Ok(fit) => {
                // A parameter the data do not pin down is reported, not written.
                let loose = model
                    .parameter_names()
                    .iter()
                    .zip(fit.params.iter().zip(&fit.stderr))
                    .find(|(_, (p, s))| !s.is_finite() || **s > p.abs().max(1e-6));
                if let Some((p, (v, s))) = loose {
                    log.warn(format!(
                        "{name}: {} not kept: {p} = {v:.4} ± {s:.4} is not determined by the data",
                        model.name()
                    ));
                    continue;
                }
                fitted.push(MaterialEntry::from_fit(name, &fit));
            }
            Err(e) => log.warn(format!("{name}: {e}")),
        }
    }
    if fitted.is_empty() {
        return Err(Error::Usage(format!("{name}: no model could be fitted")));
    }
    Ok(fitted)
}

/// A parameter of a materials.toml entry by its name.
fn parameter(e: &MaterialEntry, name: &str) -> f64 {
    match name {
        "kd" => e.kd,
        "ks" => e.ks.unwrap_or(0.0),
        "n" => e.n.unwrap_or(1.0),
        "m" => e.m.unwrap_or(1.0),
        "B" => e.b.unwrap_or(1.0),
        "sigma" => e.sigma.unwrap_or(0.0),
        _ => f64::NAN,
    }
}

/// Fig. 5, 6, 9: intensity against view angle with every kept model.
fn plot_angle_response(
    plot: &Path,
    name: &str,
    theta: &[f64],
    value: &[f64],
    fitted: &[MaterialEntry],
) -> Result<()> {
    let deg: Vec<f64> = theta.iter().map(|t| t.to_degrees()).collect();
    let hi = theta.iter().fold(0.0f64, |a, &t| a.max(t));
    let curves: Vec<(String, Vec<(f64, f64)>)> = fitted
        .iter()
        .filter_map(|e| {
            let model = model_by_name(&e.model)?;
            let p: Vec<f64> = model
                .parameter_names()
                .iter()
                .map(|n| parameter(e, n))
                .collect();
            let pts = (0..=200)
                .map(|i| hi * i as f64 / 200.0)
                .map(|t| (t.to_degrees(), model.evaluate(&p, t)))
                .collect();
            Some((e.model.clone(), pts))
        })
        .collect();
    crate::render::plots::scatter_with_curves(
        plot,
        &format!("{name}: intensity against view angle"),
        "view angle θ (°)",
        "I / Z_att",
        &deg,
        value,
        &curves,
    )
    .map_err(|e| Error::Usage(format!("{}: {e}", plot.display())))
}

/// Fig. 7 and 8: k_d (best model) and k_BP (Blinn–Phong) per material.
fn write_bars(out: &MaterialsFile, output: &Path) -> Result<()> {
    let kd: Vec<(String, f64, f64)> = out
        .materials
        .iter()
        .filter(|e| e.best)
        .map(|e| (e.name.clone(), e.kd, e.kd_stderr))
        .collect();
    let plot = beside(output, "kd");
    crate::render::plots::bars(
        &plot,
        "Diffuse reflection coefficient k_d (best model)",
        "k_d",
        &kd,
    )
    .map_err(|e| Error::Usage(format!("{}: {e}", plot.display())))?;
    let kbp: Vec<(String, f64, f64)> = out
        .materials
        .iter()
        .filter(|e| e.model == "blinn-phong")
        .map(|e| {
            (
                e.name.clone(),
                e.ks.unwrap_or(f64::NAN),
                e.ks_stderr.unwrap_or(f64::NAN),
            )
        })
        .collect();
    if kbp.is_empty() {
        return Ok(());
    }
    let plot = beside(output, "kbp");
    crate::render::plots::bars(
        &plot,
        "Specular coefficient k_BP (Blinn-Phong)",
        "k_BP",
        &kbp,
    )
    .map_err(|e| Error::Usage(format!("{}: {e}", plot.display())))
}
