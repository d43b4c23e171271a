//! `albedo calibrate`: Z_att from scans of one target at several distances.

use crate::cli::CalibrateArgs;
use crate::output::{print_stdout, read_cloud, warn};
use albedo::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use albedo::io::atomic_write;
use albedo::reflectance::calibrate::{
    fit_all, fit_attenuation, CalibrationFile, DistanceSeries, Quality,
};
use anyhow::{bail, Context};
use serde_json::json;

pub fn run(args: CalibrateArgs) -> anyhow::Result<()> {
    if !(args.reflectance > 0.0 && args.reflectance <= 1.5) {
        bail!(
            "--reflectance {} must be the target's diffuse reflectance in (0, 1.5]",
            args.reflectance
        );
    }
    let mut series = Vec::new();
    for path in &args.files {
        let cloud = read_cloud(path, &args.input)?.cloud;
        let Some(intensity) = &cloud.intensity else {
            bail!("{}: has no intensity channel", path.display());
        };
        let options = NormalOptions {
            k: args.k,
            ..Default::default()
        };
        let normals = estimate_normals(&cloud, &options, &|_| {})
            .with_context(|| format!("{}", path.display()))?;
        let geometry = range_and_incidence(&cloud, &normals);
        let mut s = DistanceSeries::default();
        for i in 0..cloud.len() {
            let (r, theta) = (
                geometry.range[i] as f64,
                (geometry.incidence_deg[i] as f64).to_radians(),
            );
            let c = theta.cos();
            if r.is_finite() && c > 0.1 {
                s.range.push(r);
                s.z.push(intensity.values[i] as f64 / (args.reflectance * c));
            }
        }
        if s.range.is_empty() {
            warn(&format!(
                "{}: no point with a range and a normal; skipped",
                path.display()
            ));
        }
        series.push(s);
    }
    let (fits, errors) = fit_all(&series);
    for e in &errors {
        warn(&format!("not fitted: {e}"));
    }
    let chosen = match &args.model {
        Some(m) => fit_attenuation(m, &series).map_err(|e| anyhow::anyhow!("--model {m}: {e}"))?,
        None => match fits.first() {
            Some(f) => f.clone(),
            None => bail!("no attenuation model could be fitted"),
        },
    };
    let mut quality = Quality::of(&chosen);
    quality.reflectance = Some(args.reflectance);
    quality.files = args.files.iter().map(|p| p.display().to_string()).collect();
    let file = CalibrationFile {
        attenuation: chosen.attenuation.clone(),
        quality,
        candidates: fits.iter().map(Quality::of).collect(),
        angle: None,
        beams: None,
        self_calibration: None,
    };
    let text = file.to_toml();
    atomic_write(&args.output, |w| {
        std::io::Write::write_all(w, text.as_bytes())
    })?;
    // Fig. 4: Z against distance with every fitted model.
    let plot = crate::output::beside(&args.output, "attenuation");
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
            (f.attenuation.name().to_string(), pts)
        })
        .collect();
    albedo::render::plots::scatter_with_curves(
        &plot,
        "Intensity against distance (Z_att)",
        "range (m)",
        "I / (K cos θ)",
        &r,
        &z,
        &curves,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", plot.display()))?;
    eprintln!("plot: {}", plot.display());
    if args.json {
        let v = json!({
            "output": args.output.display().to_string(),
            "model": chosen.attenuation.name(),
            "rmse": chosen.rmse,
            "r2": chosen.r2,
            "aic": chosen.aic,
            "candidates": fits.iter().map(|f| json!({"model": f.attenuation.name(), "aic": f.aic, "rmse": f.rmse})).collect::<Vec<_>>(),
        });
        print_stdout(&(serde_json::to_string_pretty(&v)? + "\n"))?;
    } else {
        eprintln!(
            "Z_att: {} (RMSE {:.4}, R² {:.4}) -> {}",
            chosen.attenuation.name(),
            chosen.rmse,
            chosen.r2,
            args.output.display()
        );
        for f in &fits {
            eprintln!(
                "  {:<15} AIC {:>12.1}  RMSE {:.4}",
                f.attenuation.name(),
                f.aic,
                f.rmse
            );
        }
    }
    Ok(())
}
