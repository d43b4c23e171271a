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
    let ring = ring_ids(&cloud, &args.input_file);
    let response = if args.self_calibrate {
        Some(self_calibrate(
            &args,
            &cloud,
            &range,
            &incidence,
            ring.as_deref(),
        )?)
    } else {
        match &args.calibration {
            Some(p) => stored_response(p, ring.as_deref())?,
            None => None,
        }
    };
    let (attenuation, calibrated) = match &response {
        Some(r) => (r.attenuation.clone(), true),
        None => load_attenuation(args.calibration.as_deref())?,
    };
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
        angle_response: response.as_ref().and_then(|r| r.angle.clone()),
        gain: response.as_ref().and_then(|r| r.gain.clone()),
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
        "self_calibrated": args.self_calibrate,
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
    crate::output::write_cloud(&args.output_file, &cloud, &args.output)?;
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

/// A calibration to apply beyond Z_att: g(θ) and per-point gains.
struct Response {
    attenuation: albedo::reflectance::Attenuation,
    angle: Option<(Vec<f64>, Vec<f64>)>,
    gain: Option<Vec<f32>>,
}

/// Ring ids: the cloud's `ring` field, or (for KITTI's ringless `.bin`)
/// recovered from the point order.
fn ring_ids(cloud: &albedo::PointCloud, path: &std::path::Path) -> Option<Vec<u32>> {
    if let Some(f) = cloud.field(names::RING) {
        return Some(
            (0..f.data.len())
                .map(|i| f.data.get_f64(i) as u32)
                .collect(),
        );
    }
    let kitti = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("bin"));
    let r = kitti
        .then(|| albedo::geometry::rings::rings_from_order(cloud))
        .flatten()?;
    let count = r.iter().max().map_or(0, |m| m + 1);
    eprintln!(
        "note: {}: no ring field; {count} rings recovered from the point order",
        path.display()
    );
    Some(r)
}

fn gains_of(ring: Option<&[u32]>, gain: &[f64], n: usize) -> Option<Vec<f32>> {
    let ring = ring?;
    (!gain.is_empty()).then(|| {
        (0..n)
            .map(|i| gain.get(ring[i] as usize).copied().unwrap_or(1.0) as f32)
            .collect()
    })
}

/// `[angle]` and `[beams]` of a calibration.toml, when it has them.
fn stored_response(
    path: &std::path::Path,
    ring: Option<&[u32]>,
) -> anyhow::Result<Option<Response>> {
    let text =
        std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let file = albedo::reflectance::calibrate::CalibrationFile::parse(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if file.angle.is_none() && file.beams.is_none() {
        return Ok(None);
    }
    let n = ring.map_or(0, |r| r.len());
    Ok(Some(Response {
        attenuation: file.attenuation,
        angle: file.angle.map(|a| (a.degrees, a.factor)),
        gain: file.beams.and_then(|b| gains_of(ring, &b.gain, n)),
    }))
}

fn self_calibrate(
    args: &ReflectanceArgs,
    cloud: &albedo::PointCloud,
    range: &[f32],
    incidence: &[f32],
    ring: Option<&[u32]>,
) -> anyhow::Result<Response> {
    use albedo::reflectance::calibrate::{
        AngleResponse, BeamGains, CalibrationFile, SelfCalibrationReport,
    };
    use albedo::reflectance::selfcal::{self_calibrate, SelfCalOptions};
    let normal = |name: &str| crate::stages::field_f32(cloud, name);
    let (Some(nx), Some(ny), Some(nz)) = (normal(names::NX), normal(names::NY), normal(names::NZ))
    else {
        bail!(
            "{}: --self-calibrate needs normals (nx ny nz)",
            args.input_file.display()
        );
    };
    // Ring gains where the cloud carries a ring field (the sensor's own
    // beams); for rings recovered from the point order only when asked.
    let has_ring_field = cloud.field(names::RING).is_some();
    let per_ring = !args.no_per_ring && (args.per_ring || has_ring_field);
    let options = SelfCalOptions {
        per_ring,
        ..Default::default()
    };
    let Some(cal) = self_calibrate(cloud, [&nx, &ny, &nz], range, incidence, ring, &options) else {
        bail!(
            "{}: too few points in surface patches to self-calibrate",
            args.input_file.display()
        );
    };
    if cal.range_held_flat {
        warn(&format!(
            "self-calibration: the ranges span only {:.1}–{:.1} m: Z_att held at 1 (range and what lies there cannot be told apart over so little)",
            cal.range.first().copied().unwrap_or(f64::NAN),
            cal.range.last().copied().unwrap_or(f64::NAN)
        ));
    } else if !cal.unpinned_ranges.is_empty() {
        warn(&format!(
            "self-calibration: Z_att is not pinned down near {} m (too few points there)",
            cal.unpinned_ranges
                .iter()
                .map(|r| format!("{r:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let tied: Vec<String> = cal
        .unpinned_angles
        .iter()
        .map(|(a, why)| format!("{a:.0}° ({why})"))
        .collect();
    if !tied.is_empty() {
        warn(&format!(
            "self-calibration: g(θ) is not pinned down apart from Z at {}",
            tied.join(", ")
        ));
    }
    let out = args.write_calibration.clone().unwrap_or_else(|| {
        let stem = args
            .output_file
            .file_stem()
            .map_or("albedo".into(), |s| s.to_string_lossy().into_owned());
        args.output_file
            .with_file_name(format!("{stem}_calibration.toml"))
    });
    let file = CalibrationFile {
        attenuation: cal.attenuation(),
        quality: albedo::reflectance::calibrate::Quality {
            model: "table".into(),
            points: cal.points_used,
            ..Default::default()
        },
        candidates: Vec::new(),
        angle: Some(AngleResponse {
            degrees: cal.angle_deg.clone(),
            factor: cal.angle_factor.clone(),
        }),
        beams: (!cal.ring_gain.is_empty()).then(|| BeamGains {
            gain: cal.ring_gain.clone(),
        }),
        self_calibration: Some(SelfCalibrationReport {
            patches: cal.patches,
            points: cal.points_used,
            reference_range: cal.reference_range,
            residual_sigma: cal.residual_sigma,
            unpinned_ranges: cal.unpinned_ranges.clone(),
            unpinned_angles: cal.unpinned_angles.iter().map(|a| a.0).collect(),
        }),
    };
    let text = file.to_toml();
    albedo::io::atomic_write(&out, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    // The fitted curves, beside the calibration.
    let curve = |xs: &[f64], ys: &[f64]| -> Vec<(f64, f64)> {
        xs.iter().copied().zip(ys.iter().copied()).collect()
    };
    let plot_z = crate::output::beside(&out, "range");
    albedo::render::plots::scatter_with_curves(
        &plot_z,
        "Self-calibrated Z_att(r)",
        "range (m)",
        "Z_att (1 at the median range)",
        &cal.range,
        &cal.range_factor,
        &[("Z_att".into(), curve(&cal.range, &cal.range_factor))],
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", plot_z.display()))?;
    let plot_g = crate::output::beside(&out, "angle");
    let cos: Vec<(f64, f64)> = (0..=85)
        .map(|d| (d as f64, (d as f64).to_radians().cos()))
        .collect();
    albedo::render::plots::scatter_with_curves(
        &plot_g,
        "Self-calibrated angle response g(θ)",
        "incidence θ (°)",
        "g (1 at 0°)",
        &cal.angle_deg,
        &cal.angle_factor,
        &[
            ("g".into(), curve(&cal.angle_deg, &cal.angle_factor)),
            ("cos θ (Lambert)".into(), cos),
        ],
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", plot_g.display()))?;
    eprintln!(
        "self-calibration: {} patches, {} points, residual σ {:.3} (log); wrote {} and its plots",
        cal.patches,
        cal.points_used,
        cal.residual_sigma,
        out.display()
    );
    Ok(Response {
        attenuation: cal.attenuation(),
        angle: Some((cal.angle_deg.clone(), cal.angle_factor.clone())),
        gain: gains_of(ring, &cal.ring_gain, cloud.len()),
    })
}
