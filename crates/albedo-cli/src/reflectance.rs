//! `albedo reflectance`: the per-point k_d map.

use crate::cli::ReflectanceArgs;
use crate::output::{print_json, with_terminal};
use albedo::pipeline::reflectance::{self, CalibrationSource, ReflectanceJob};
use albedo::pipeline::selfcal::SelfCalibrateOptions;

fn job_of(args: &ReflectanceArgs) -> ReflectanceJob {
    let calibration = match (&args.calibration, args.self_calibrate) {
        (_, true) => CalibrationSource::SelfCalibrate(SelfCalibrateOptions {
            per_ring: args.per_ring,
            no_per_ring: args.no_per_ring,
            write_calibration: args.write_calibration.clone(),
        }),
        (Some(p), false) => CalibrationSource::File(p.clone()),
        (None, false) => CalibrationSource::None,
    };
    ReflectanceJob {
        input: args.input_file.clone(),
        output: args.output_file.clone(),
        read: args.input.read_options(),
        write: args.output.write_options(),
        calibration,
        materials: args.materials.clone(),
        material_field: args.material_field.clone(),
        k: args.k,
        k_normals: args.k_normals,
        model: args.model.clone(),
        shape: args.shape,
        grazing_limit_deg: args.grazing_limit,
        bilateral: !args.no_bilateral,
    }
}

pub fn run(args: ReflectanceArgs) -> anyhow::Result<()> {
    let job = job_of(&args);
    let r = with_terminal(|log| reflectance::run(&job, log))?;
    let s = &r.summary;
    if args.json {
        return print_json(s);
    }
    eprintln!(
        "{}: kd for {} of {} points (median {:.4}, 5–95 % {:.4}–{:.4}{}), ks for {}; wrote {}",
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
        s.output
    );
    Ok(())
}
