//! The calibrate job: Z_att from scans of one target of known reflectance
//! at several distances (the paper's setup I, Fig. 4).

use super::geometry::range_incidence_of;
use super::inputs::read_cloud;
use super::{beside, write_text, Log};
use crate::error::{Error, Result};
use crate::io::ReadOptions;
use crate::reflectance::calibrate::{
    fit_all, fit_attenuation, AttenuationFit, CalibrationFile, DistanceSeries, Quality,
};
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
pub struct CalibrateJob {
    /// Scans of the target, one per distance.
    pub files: Vec<PathBuf>,
    pub read: ReadOptions,
    /// The target's diffuse reflectance K.
    pub reflectance: f64,
    /// Where to write calibration.toml.
    pub output: PathBuf,
    /// Keep this model instead of the best by AIC.
    pub model: Option<String>,
    /// Fixed neighbourhood size for the normals (None: adaptive).
    pub k: Option<usize>,
}

#[derive(Debug, Serialize)]
pub struct Candidate {
    pub model: String,
    pub aic: f64,
    pub rmse: f64,
}

/// The calibrate job's result (the CLI's `--json`).
#[derive(Debug, Serialize)]
pub struct CalibrateReport {
    pub output: String,
    pub model: String,
    pub rmse: f64,
    pub r2: f64,
    pub aic: f64,
    /// Every model fitted, best by AIC first.
    pub candidates: Vec<Candidate>,
    /// The plot of Z against range.
    #[serde(skip)]
    pub plot: PathBuf,
}

pub fn run(job: &CalibrateJob, log: &mut Log) -> Result<CalibrateReport> {
    if !(job.reflectance > 0.0 && job.reflectance <= 1.5) {
        return Err(Error::Usage(format!(
            "--reflectance {} must be the target's diffuse reflectance in (0, 1.5]",
            job.reflectance
        )));
    }
    super::check_output(&job.output)?;
    let mut series = Vec::new();
    for path in &job.files {
        series.push(distance_series(job, path, log)?);
    }
    let (fits, errors) = fit_all(&series);
    for e in &errors {
        log.warn(format!("not fitted: {e}"));
    }
    let chosen = match &job.model {
        Some(m) => {
            fit_attenuation(m, &series).map_err(|e| Error::Usage(format!("--model {m}: {e}")))?
        }
        None => match fits.first() {
            Some(f) => f.clone(),
            None => return Err(Error::Usage("no attenuation model could be fitted".into())),
        },
    };
    write_calibration(job, &chosen, &fits)?;
    let plot = beside(&job.output, "attenuation");
    plot_attenuation(&plot, &series, &fits, chosen.attenuation.name())?;
    Ok(CalibrateReport {
        output: job.output.display().to_string(),
        model: chosen.attenuation.name().to_string(),
        rmse: chosen.rmse,
        r2: chosen.r2,
        aic: chosen.aic,
        candidates: fits
            .iter()
            .map(|f| Candidate {
                model: f.attenuation.name().to_string(),
                aic: f.aic,
                rmse: f.rmse,
            })
            .collect(),
        plot,
    })
}

/// Z = I / (K cos θ) against range for one scan of the target.
fn distance_series(job: &CalibrateJob, path: &Path, log: &mut Log) -> Result<DistanceSeries> {
    let cloud = read_cloud(path, &job.read, log)?.cloud;
    let Some(intensity) = &cloud.intensity else {
        return Err(Error::bad_input(path, "has no intensity channel"));
    };
    let geometry = range_incidence_of(&cloud, path, job.k)?;
    let mut s = DistanceSeries::default();
    for ((&r, &t), &i) in geometry
        .range
        .iter()
        .zip(&geometry.incidence_deg)
        .zip(&intensity.values)
    {
        let (r, c) = (r as f64, (t as f64).to_radians().cos());
        if r.is_finite() && c > 0.1 {
            s.range.push(r);
            s.z.push(i as f64 / (job.reflectance * c));
        }
    }
    if s.range.is_empty() {
        log.warn(format!(
            "{}: no point with a range and a normal; skipped",
            path.display()
        ));
    }
    Ok(s)
}

fn write_calibration(
    job: &CalibrateJob,
    chosen: &AttenuationFit,
    fits: &[AttenuationFit],
) -> Result<()> {
    let mut quality = Quality::of(chosen);
    quality.reflectance = Some(job.reflectance);
    quality.files = job.files.iter().map(|p| p.display().to_string()).collect();
    let file = CalibrationFile {
        attenuation: chosen.attenuation.clone(),
        quality,
        candidates: fits.iter().map(Quality::of).collect(),
        angle: None,
        beams: None,
        scans: None,
        self_calibration: None,
    };
    write_text(&job.output, &file.to_toml())
}

/// Fig. 4: Z against distance with every fitted model, the kept one
/// (`chosen`, a model name) marked.
fn plot_attenuation(
    plot: &Path,
    series: &[DistanceSeries],
    fits: &[AttenuationFit],
    chosen: &str,
) -> Result<()> {
    let (r, z): (Vec<f64>, Vec<f64>) = series
        .iter()
        .flat_map(|s| s.range.iter().copied().zip(s.z.iter().copied()))
        .unzip();
    let (lo, hi) = r
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    let curves: Vec<(String, Vec<(f64, f64)>)> = fits
        .iter()
        .map(|f| {
            let pts = (0..=200)
                .map(|i| lo * 0.9 + (hi * 1.05 - lo * 0.9) * i as f64 / 200.0)
                .map(|x| (x, f.attenuation.evaluate(x)))
                .collect();
            let name = f.attenuation.name();
            if name == chosen {
                (format!("{name} (kept)"), pts)
            } else {
                (name.to_string(), pts)
            }
        })
        .collect();
    crate::render::plots::scatter_with_curves(
        plot,
        "Intensity against distance (Z_att)",
        "range (m)",
        "I / (K cos θ)",
        &r,
        &z,
        &curves,
    )
    .map_err(|e| Error::Usage(format!("{}: {e}", plot.display())))
}
