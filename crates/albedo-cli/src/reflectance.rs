//! `albedo reflectance`: the per-point k_d map.

use crate::cli::ReflectanceArgs;
use crate::output::{print_json, with_terminal};
use albedo::io::ReadOptions;
use albedo::pipeline::reflectance::{self, CalibrationSource, ReflectanceJob, ReflectanceSummary};
use albedo::pipeline::selfcal::SelfCalibrateOptions;
use albedo::pipeline::survey::{self, SurveyJob};
use std::path::{Path, PathBuf};

fn job_of(args: &ReflectanceArgs, input: PathBuf, output: PathBuf) -> ReflectanceJob {
    let calibration = match (&args.calibration, args.self_calibrate) {
        (_, true) => CalibrationSource::SelfCalibrate(SelfCalibrateOptions {
            per_ring: args.per_ring,
            no_per_ring: args.no_per_ring,
            write_calibration: args.write_calibration.clone(),
            range_smoothness: args.range_smoothness,
        }),
        (Some(p), false) => CalibrationSource::File(p.clone()),
        (None, false) => CalibrationSource::None,
    };
    ReflectanceJob {
        input,
        output,
        read: ReadOptions {
            write_trajectory: args.trajectory.write_trajectory.clone(),
            ..args.input.read_options()
        },
        write: args.output.write_options(),
        calibration,
        materials: args.materials.clone(),
        material_field: args.material_field.clone(),
        k: args.k,
        k_normals: args.k_normals,
        jet: crate::cli::jet_mode(args.jet, args.no_jet),
        model: args
            .model
            .clone()
            .unwrap_or_else(|| reflectance::DEFAULT_MODEL.into()),
        shape: args.shape,
        grazing_limit_deg: args.grazing_limit,
        bilateral: !args.no_bilateral,
        max_memory: args.max_memory,
        curves: None,
    }
}

pub fn run(args: ReflectanceArgs) -> anyhow::Result<()> {
    if let Some(dir) = &args.out_dir {
        return run_survey(&args, dir, None);
    }
    let [input, output] = &args.paths[..] else {
        return Err(albedo::Error::Usage(format!(
            "reflectance takes IN OUT ({} paths given); for several inputs give --out-dir DIR",
            args.paths.len()
        ))
        .into());
    };
    if args.by.is_some() {
        return run_survey(&args, Path::new(""), Some(output));
    }
    let job = job_of(&args, input.clone(), output.clone());
    let r = with_terminal(|log| reflectance::run(&job, log))?;
    if args.json {
        return print_json(&r.summary);
    }
    print_summary(&r.summary);
    Ok(())
}

/// Several inputs into one folder (or one input split `--by` a field into
/// `output`), calibrated together with --self-calibrate.
fn run_survey(args: &ReflectanceArgs, dir: &Path, output: Option<&PathBuf>) -> anyhow::Result<()> {
    let inputs = match output {
        Some(_) => args.paths.iter().take(1).cloned().collect(),
        None => args.paths.clone(),
    };
    let job = SurveyJob {
        inputs,
        out_dir: dir.to_path_buf(),
        origins: args.origins.clone(),
        job: job_of(args, PathBuf::new(), PathBuf::new()),
        by: args.by.clone(),
        output: output.cloned(),
        no_halos: args.no_halos,
        model_named: args.model.is_some(),
    };
    let r = with_terminal(|log| survey::run(&job, log))?;
    if args.json {
        return print_json(&r);
    }
    for s in &r.inputs {
        print_summary(s);
    }
    Ok(())
}

fn print_summary(s: &ReflectanceSummary) {
    eprintln!(
        "{}: kd for {} of {} points (median {:.4}, 5–95 % {:.4}–{:.4}{}), ks for {}; sensor positions: {}; wrote {}",
        s.input,
        s.with_kd,
        s.points,
        s.kd_median,
        s.kd_p05,
        s.kd_p95,
        if s.calibrated {
            ""
        } else {
            ", relative: Z_att = 1"
        },
        s.with_ks,
        s.sensor_position,
        s.output
    );
}
