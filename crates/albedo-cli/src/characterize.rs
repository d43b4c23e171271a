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
        write_bars(&all, &args.output)?;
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
        // Fig. 5, 6, 9: intensity against view angle with every kept model.
        let plot = crate::output::beside(
            &args.output,
            &format!("{}_angle", name.replace([' ', '/'], "_")),
        );
        let deg: Vec<f64> = theta.iter().map(|t| t.to_degrees()).collect();
        let hi = theta.iter().fold(0.0f64, |a, &t| a.max(t));
        let curves: Vec<(String, Vec<(f64, f64)>)> = fitted
            .iter()
            .filter_map(|e| {
                let model = albedo::reflectance::model_by_name(&e.model)?;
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
        albedo::render::plots::scatter_with_curves(
            &plot,
            &format!("{name}: intensity against view angle"),
            "view angle θ (°)",
            "I / Z_att",
            &deg,
            &value,
            &curves,
        )
        .map_err(|e| anyhow::anyhow!("{}: {e}", plot.display()))?;
        summary.push(json!({"name": name, "points": theta.len(), "angle_span_deg": span_deg, "models": fitted.iter().map(|e| e.model.clone()).collect::<Vec<_>>()}));
        out.merge(MaterialsFile { materials: fitted });
    }
    let text = out.to_toml();
    atomic_write(&args.output, |w| {
        std::io::Write::write_all(w, text.as_bytes())
    })?;
    write_bars(&out, &args.output)?;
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

/// Fig. 7 and 8: k_d (best model) and k_BP (Blinn–Phong) per material.
fn write_bars(out: &MaterialsFile, output: &Path) -> anyhow::Result<()> {
    let kd: Vec<(String, f64, f64)> = out
        .materials
        .iter()
        .filter(|e| e.best)
        .map(|e| (e.name.clone(), e.kd, e.kd_stderr))
        .collect();
    let plot = crate::output::beside(output, "kd");
    albedo::render::plots::bars(
        &plot,
        "Diffuse reflection coefficient k_d (best model)",
        "k_d",
        &kd,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", plot.display()))?;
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
    if !kbp.is_empty() {
        let plot = crate::output::beside(output, "kbp");
        albedo::render::plots::bars(
            &plot,
            "Specular coefficient k_BP (Blinn-Phong)",
            "k_BP",
            &kbp,
        )
        .map_err(|e| anyhow::anyhow!("{}: {e}", plot.display()))?;
    }
    Ok(())
}
