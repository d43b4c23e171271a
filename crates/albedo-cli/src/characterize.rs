//! `albedo characterize`: material parameters from scans at several angles.

use crate::cli::CharacterizeArgs;
use crate::output::{print_stdout, read_cloud, warn};
use albedo::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use albedo::io::atomic_write;
use albedo::reflectance::calibrate::CalibrationFile;
use albedo::reflectance::materials::{MaterialEntry, MaterialsFile};
use albedo::reflectance::{fit_model, Attenuation, FitOptions, MODELS};
use anyhow::{bail, Context};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Incidence angles must span at least this much for a shape parameter.
const MIN_ANGLE_SPAN_DEG: f64 = 5.0;

fn read_text(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))
}

pub fn run(args: CharacterizeArgs) -> anyhow::Result<()> {
    if !args.merge.is_empty() {
        let mut all = MaterialsFile::default();
        for path in &args.merge {
            let f = MaterialsFile::parse(&read_text(path)?)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            all.merge(f);
        }
        let text = all.to_toml();
        atomic_write(&args.output, |w| {
            std::io::Write::write_all(w, text.as_bytes())
        })?;
        eprintln!(
            "merged {} entries into {}",
            all.materials.len(),
            args.output.display()
        );
        return Ok(());
    }
    if args.files.is_empty() {
        bail!("give the scans to characterize (or --merge A.toml B.toml)");
    }
    let attenuation = match &args.calibration {
        Some(p) => {
            CalibrationFile::parse(&read_text(p)?)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
                .attenuation
        }
        None => {
            warn("no --calibration: Z_att = 1, so k_d absorbs the range attenuation");
            Attenuation::Polynomial {
                coefficients: vec![1.0],
            }
        }
    };
    // Groups of files: one material for all, or one per file.
    let groups: Vec<(String, Vec<PathBuf>)> = match &args.name {
        Some(n) => vec![(n.clone(), args.files.clone())],
        None => args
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
    };
    let mut out = MaterialsFile::default();
    let mut summary = Vec::new();
    for (name, files) in &groups {
        let (mut theta, mut value) = (Vec::new(), Vec::new());
        for path in files {
            let cloud = read_cloud(path, &args.input)?.cloud;
            let Some(intensity) = &cloud.intensity else {
                bail!("{}: has no intensity channel", path.display());
            };
            let normals = estimate_normals(
                &cloud,
                &NormalOptions {
                    k: args.k,
                    ..Default::default()
                },
                &|_| {},
            )
            .with_context(|| format!("{}", path.display()))?;
            let g = range_and_incidence(&cloud, &normals);
            for i in 0..cloud.len() {
                let (r, t) = (g.range[i] as f64, (g.incidence_deg[i] as f64).to_radians());
                let z = attenuation.evaluate(r);
                if r.is_finite() && t.is_finite() && z > 0.0 {
                    theta.push(t);
                    value.push(intensity.values[i] as f64 / z);
                }
            }
        }
        let span = theta.iter().fold(f64::NEG_INFINITY, |a, &t| a.max(t))
            - theta.iter().fold(f64::INFINITY, |a, &t| a.min(t));
        let span_deg = span.to_degrees();
        let mut fitted = Vec::new();
        for model in MODELS {
            let span_ok = span_deg.is_finite() && span_deg >= MIN_ANGLE_SPAN_DEG;
            if model.parameter_count() > 1 && !span_ok {
                warn(&format!(
                    "{name}: {} not fitted: the incidence angles span only {span_deg:.1}° (need {MIN_ANGLE_SPAN_DEG}° to determine its shape)",
                    model.name()
                ));
                continue;
            }
            let options = FitOptions {
                huber_k: args.huber,
                ..Default::default()
            };
            match fit_model(model, &theta, &value, &options) {
                Ok(fit) => {
                    // A parameter the data do not pin down is reported, not written.
                    let loose = model
                        .parameter_names()
                        .iter()
                        .zip(fit.params.iter().zip(&fit.stderr))
                        .find(|(_, (p, s))| !s.is_finite() || **s > p.abs().max(1e-6));
                    if let Some((p, (v, s))) = loose {
                        warn(&format!("{name}: {} not kept: {p} = {v:.4} ± {s:.4} is not determined by the data", model.name()));
                        continue;
                    }
                    fitted.push(MaterialEntry::from_fit(name, &fit));
                }
                Err(e) => warn(&format!("{name}: {e}")),
            }
        }
        if fitted.is_empty() {
            bail!("{name}: no model could be fitted");
        }
        summary.push(json!({"name": name, "points": theta.len(), "angle_span_deg": span_deg, "models": fitted.iter().map(|e| e.model.clone()).collect::<Vec<_>>()}));
        out.merge(MaterialsFile { materials: fitted });
    }
    let text = out.to_toml();
    atomic_write(&args.output, |w| {
        std::io::Write::write_all(w, text.as_bytes())
    })?;
    if args.json {
        print_stdout(
            &(serde_json::to_string_pretty(
                &json!({"output": args.output.display().to_string(), "materials": summary}),
            )? + "\n"),
        )?;
    } else {
        for e in out.materials.iter().filter(|e| e.best) {
            eprintln!(
                "{}: best {} (kd {:.4} ± {:.4}, RMSE {:.4})",
                e.name, e.model, e.kd, e.kd_stderr, e.rmse
            );
        }
        eprintln!(
            "wrote {} entries to {}",
            out.materials.len(),
            args.output.display()
        );
    }
    Ok(())
}
