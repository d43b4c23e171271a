//! `albedo reflectance`: the per-point k_d map.

use crate::cli::ReflectanceArgs;
use crate::output::{json_number, print_stdout, read_cloud, warn};
use crate::stages::{ensure_geometry, load_attenuation, load_signatures, progress_bar};
use albedo::cloud::names;
use albedo::reflectance::{kd_map, model_by_name, Basis, KdOptions, MODELS};
use albedo::FieldData;
use anyhow::bail;
use serde_json::json;

pub fn run(args: ReflectanceArgs) -> anyhow::Result<()> {
    let read = read_cloud(&args.input_file, &args.input)?;
    let mut cloud = read.cloud;
    if cloud.intensity.is_none() {
        bail!(
            "{}: has no intensity channel (fields: {}); name one with --intensity-field",
            args.input_file.display(),
            cloud.field_names().join(", ")
        );
    }
    let (range, incidence, ran) = ensure_geometry(&mut cloud, &args.input_file, args.k_normals)?;
    let (attenuation, calibrated) = load_attenuation(args.calibration.as_deref())?;
    let Some(model) = model_by_name(&args.model) else {
        bail!(
            "--model {}: unknown (one of {})",
            args.model,
            MODELS
                .iter()
                .map(|m| m.name())
                .collect::<Vec<_>>()
                .join(", ")
        );
    };
    let signatures = match &args.materials {
        Some(p) => load_signatures(p)?.1,
        None => Vec::new(),
    };
    // The shape parameter: --shape, else the materials' median for this
    // model, else the model's usual value.
    let shape: Vec<f64> = match args.shape {
        Some(v) => vec![v],
        None => {
            let mut v: Vec<f64> = signatures
                .iter()
                .filter(|s| s.basis.model.name() == model.name())
                .filter_map(|s| s.basis.params.last().copied())
                .collect();
            v.sort_by(f64::total_cmp);
            match (v.get(v.len() / 2), model.name()) {
                (Some(&m), _) => vec![m],
                (None, "blinn-phong") => vec![20.0],
                (None, "gaussian") => vec![0.2],
                (None, "beckmann") => vec![0.2],
                (None, "oren-nayar") => vec![0.3],
                (None, _) => vec![],
            }
        }
    };
    let assigned = match &args.material_field {
        Some(name) => {
            let Some(f) = cloud.field(name) else {
                bail!(
                    "{}: no field '{name}' for --material-field (fields: {})",
                    args.input_file.display(),
                    cloud.field_names().join(", ")
                );
            };
            let ids: Vec<u16> = (0..f.data.len())
                .map(|i| {
                    let v = f.data.get_f64(i);
                    if v >= 0.0 && (v as usize) < signatures.len() {
                        v as u16
                    } else {
                        u16::MAX
                    }
                })
                .collect();
            Some(ids)
        }
        None => None,
    };
    let options = KdOptions {
        assigned,
        k: args.k,
        grazing_limit_deg: args.grazing_limit,
        basis: Basis::new(model, &shape),
        signatures: signatures.clone(),
        bilateral: !args.no_bilateral,
        ..Default::default()
    };
    let n = cloud.len();
    let bar = progress_bar(n, "k_d");
    let progress = |d: usize| {
        if let Some(b) = &bar {
            b.inc(d as u64)
        }
    };
    let map = kd_map(
        &cloud,
        &range,
        &incidence,
        &attenuation,
        &options,
        &progress,
    );
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if map.grazing > 0 {
        warn(&format!(
            "{}: {} points are seen above {}° incidence (grazing): their kd is NaN",
            args.input_file.display(),
            map.grazing,
            args.grazing_limit
        ));
    }
    if map.no_geometry > 0 {
        warn(&format!(
            "{}: {} points have no range, normal or intensity: their kd is NaN",
            args.input_file.display(),
            map.no_geometry
        ));
    }
    let mut sorted: Vec<f32> = map.kd.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f32::total_cmp);
    let pct = |q: f64| {
        sorted
            .get(((sorted.len().max(1) - 1) as f64 * q) as usize)
            .map_or(f64::NAN, |v| *v as f64)
    };
    let summary = json!({
        "input": args.input_file.display().to_string(),
        "output": args.output_file.display().to_string(),
        "points": n,
        "with_kd": map.with_kd,
        "with_ks": map.with_ks,
        "grazing": map.grazing,
        "no_geometry": map.no_geometry,
        "geometry_computed": ran,
        "calibrated": calibrated,
        "model": model.name(),
        "shape": shape,
        "materials": signatures.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "relative_noise": json_number(map.relative_noise),
        "kd_p05": json_number(pct(0.05)),
        "kd_median": json_number(pct(0.5)),
        "kd_p95": json_number(pct(0.95)),
    });
    cloud.set_field(names::KD, FieldData::F32(map.kd));
    cloud.set_field(names::KD_STDERR, FieldData::F32(map.kd_stderr));
    cloud.set_field(names::KS, FieldData::F32(map.ks));
    if !signatures.is_empty() {
        // Which material's model each point was inverted under.
        let ids: Vec<i32> = map
            .signature
            .iter()
            .map(|&s| {
                if (s as usize) < signatures.len() {
                    s as i32
                } else {
                    -1
                }
            })
            .collect();
        cloud.set_field("kd_material", FieldData::I32(ids));
    }
    let lost = albedo::io::write(&args.output_file, &cloud, &args.output.write_options())?;
    for l in &lost {
        warn(&format!(
            "{}: the target cannot hold {l}",
            args.output_file.display()
        ));
    }
    if args.json {
        print_stdout(&(serde_json::to_string_pretty(&summary)? + "\n"))?;
    } else {
        eprintln!(
            "{}: kd for {} of {n} points (median {:.4}, 5–95 % {:.4}–{:.4}{}), ks for {}; wrote {}",
            args.input_file.display(),
            map.with_kd,
            pct(0.5),
            pct(0.05),
            pct(0.95),
            if calibrated {
                ""
            } else {
                ", relative: Z_att = 1"
            },
            map.with_ks,
            args.output_file.display()
        );
    }
    Ok(())
}
