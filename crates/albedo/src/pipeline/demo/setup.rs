//! The laboratory part of the demo: Z_att from a grey target at six
//! distances (setup I) and every material at six angles (setup II).

use super::{simulate_series, Report};
use crate::error::{Error, Result};
use crate::pipeline::calibrate::{self, CalibrateJob};
use crate::pipeline::characterize::{self, CharacterizeJob};
use crate::pipeline::inputs::{load_signatures, read_calibration};
use crate::pipeline::{json_number, Level, Log, Quiet};
use crate::reflectance::calibrate::CalibrationFile;
use crate::reflectance::Signature;
use crate::simulate::presets::preset;
use crate::simulate::scene_file::ScannerSpec;
use serde_json::{json, Value};
use std::path::PathBuf;

/// The material of the sculpture in the `sculpture` preset.
pub const SCULPTURE_MATERIAL: &str = "bronze";

/// The grey target's diffuse reflectance.
const GREY_KD: f64 = 0.25;

/// The characterized materials.
pub struct Materials {
    pub signatures: Vec<Signature>,
    /// The sculpture's material among them.
    pub bronze: usize,
    /// Entries of materials.toml (every kept model of every material).
    pub entries: usize,
}

/// Setup I with the sculpture's sensor: Z_att from a grey target, the
/// model BIC prefers kept. Returns the calibration.
pub fn calibrate_attenuation(
    report: &mut Report,
    sensor: &ScannerSpec,
    log: &mut Log,
) -> Result<CalibrationFile> {
    log.step("setup I: a grey foam target (k_d 0.25) at 1.6–20 m, for Z_att");
    let dir = report.dir;
    let setup1 = simulate_series(
        preset("setup1").unwrap_or_default(),
        sensor,
        &dir.join("scans/setup1"),
    )?;
    let calibration = dir.join("calibration.toml");
    let mut job = CalibrateJob {
        files: setup1
            .iter()
            .filter(|p| p.to_string_lossy().contains("grey_foam"))
            .cloned()
            .collect(),
        read: Default::default(),
        reflectance: GREY_KD,
        output: calibration.clone(),
        model: None,
        k: None,
    };
    calibrate::run(&job, log)?;
    // AIC (calibrate's rule) favours the table, exact at its six knots; but
    // a table says nothing between knots (linear interpolation there is off
    // by a few per cent on a curved Z_att). BIC charges each knot, so the
    // demo keeps the model BIC prefers.
    let first = read_calibration(&calibration)?;
    let by_bic = first
        .candidates
        .iter()
        .min_by(|a, b| a.bic.total_cmp(&b.bic))
        .map(|q| q.model.clone());
    if let Some(m) = by_bic.filter(|m| *m != first.quality.model) {
        log.info(format!(
            "demo: keeping {m}, the best by BIC, instead of {} (the best by AIC)",
            first.quality.model
        ));
        job.model = Some(m);
        calibrate::run(&job, log)?;
    }
    report.figure("calibration_attenuation.png", "Z_att against range: the grey target's I / (K cos θ) at six distances (dark points, drawn over the curves), with every fitted attenuation model; the one kept is drawn heavier and marked (kept): the demo keeps the one BIC prefers (AIC, which `albedo calibrate` uses alone, prefers the table, exact at its six knots but blind between them) (the paper's Fig. 4).");
    let cal = read_calibration(&calibration)?;
    report.metric(
        "calibration",
        json!({"model": cal.attenuation.name(), "rmse": json_number(cal.quality.rmse), "r2": json_number(cal.quality.r2)}),
    );
    Ok(cal)
}

/// The material names of a series' scans (`NAME_ANGLE`), in order.
fn material_names(series: &[crate::simulate::presets::PresetScan]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for s in series {
        let name = s
            .name
            .rsplit_once('_')
            .map_or(s.name.clone(), |(m, _)| m.to_string());
        if !names.contains(&name) {
            names.push(name);
        }
    }
    names
}

/// Setup II: every material at six angles, every model fitted, merged
/// into materials.toml; the signatures and their k_d against the truth.
pub fn characterize_materials(
    report: &mut Report,
    sensor: &ScannerSpec,
    log: &mut Log,
) -> Result<Materials> {
    log.step("setup II: 11 materials at 0–45°, five reflectance models each");
    let dir = report.dir;
    let mut series = preset("setup2").unwrap_or_default();
    series.extend(preset("setup2-outdoor").unwrap_or_default());
    let names = material_names(&series);
    let setup2 = simulate_series(series, sensor, &dir.join("scans/setup2"))?;
    let mdir = dir.join("materials");
    std::fs::create_dir_all(&mdir).map_err(|e| Error::io(&mdir, e))?;
    let mut per_material = Vec::new();
    // The fits the data do not pin down are expected here (Oren–Nayar on
    // smooth metals, a specular term on foliage): said once, listed in
    // metrics.json.
    let mut fits_log = Log::new(&Quiet);
    for name in &names {
        let files: Vec<PathBuf> = setup2
            .iter()
            .filter(|p| {
                p.file_stem()
                    .and_then(|s| s.to_str())
                    .and_then(|s| s.rsplit_once('_'))
                    .is_some_and(|(m, _)| m == name)
            })
            .cloned()
            .collect();
        let output = mdir.join(format!("{name}.toml"));
        characterize::run(
            &CharacterizeJob {
                files,
                name: Some(name.replace('_', " ")),
                calibration: Some(dir.join("calibration.toml")),
                merge: Vec::new(),
                output: output.clone(),
                huber: None,
                k: None,
                read: Default::default(),
            },
            &mut fits_log,
        )?;
        per_material.push(output);
    }
    let not_kept: Vec<String> = fits_log
        .into_messages()
        .into_iter()
        .filter(|m| m.level == Level::Warning)
        .map(|m| m.text)
        .collect();
    log.info(format!(
        "setup II: {} (material, model) fits not kept, as expected: the data do not pin their parameters down (metrics.json: models_not_kept)",
        not_kept.len()
    ));
    report.metric("models_not_kept", json!(not_kept));
    let materials_path = dir.join("materials.toml");
    characterize::run(
        &CharacterizeJob {
            files: Vec::new(),
            name: None,
            calibration: None,
            merge: per_material,
            output: materials_path.clone(),
            huber: None,
            k: None,
            read: Default::default(),
        },
        log,
    )?;
    for (file, caption) in [
        ("materials/aluminium_aluminium_angle.png", "Aluminium: I / Z_att against view angle with every model; the Blinn–Phong lobe near 0° (the paper's Fig. 5)."),
        ("materials/black_foam_black_foam_angle.png", "Black foam: low and flat, Lambertian (the paper's Fig. 6)."),
        ("materials/bronze_bronze_angle.png", "Bronze (the sculpture's material): a weaker, wider lobe (the paper's Fig. 9)."),
        ("materials_kd.png", "The k_d of each material (best model), with standard errors (the paper's Fig. 7)."),
        ("materials_kbp.png", "The specular coefficient k_BP (Blinn–Phong) of each material (the paper's Fig. 8)."),
    ] {
        report.figure(file, caption);
    }
    let (mfile, signatures) = load_signatures(&materials_path, log)?;
    report.metric("materials", kd_against_truth(&signatures));
    let Some(bronze) = signatures.iter().position(|s| s.name == SCULPTURE_MATERIAL) else {
        return Err(Error::bad_input(
            &materials_path,
            format!("no {SCULPTURE_MATERIAL} entry"),
        ));
    };
    Ok(Materials {
        signatures,
        bronze,
        entries: mfile.materials.len(),
    })
}

/// Each characterized k_d beside the simulator's.
fn kd_against_truth(signatures: &[Signature]) -> Value {
    let table: Vec<Value> = signatures
        .iter()
        .map(|s| {
            let truth = crate::simulate::presets::materials()
                .into_iter()
                .chain(crate::simulate::presets::outdoor_materials())
                .find(|m| m.name == s.name);
            json!({
                "material": s.name, "model": s.basis.model.name(),
                "kd": json_number(s.kd), "kd_true": truth.map_or(Value::Null, |t| json_number(t.kd)),
            })
        })
        .collect();
    json!(table)
}
