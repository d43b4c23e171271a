//! `albedo demo`: the whole job on an embedded example, as the paper runs
//! it: calibrate Z_att on targets at several distances (setup I, Fig. 4),
//! characterize every material at several angles (setup II, Fig. 5–9), map
//! k_d over an outdoor sculpture scene (Fig. 10–12), segment it, label the
//! segments against the material signatures and evaluate with ROC. Then the
//! same k_d map for a real scan, when one is at hand.

use crate::cli::{CalibrateArgs, CharacterizeArgs, DemoArgs, InputArgs};
use crate::output::{json_number, print_stdout};
use crate::roc::roc_json;
use albedo::cloud::names;
use albedo::eval::roc;
use albedo::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use albedo::io::{atomic_write, WriteOptions};
use albedo::reflectance::calibrate::CalibrationFile;
use albedo::reflectance::{kd_map, returns, Attenuation, KdMap, KdOptions, Signature};
use albedo::render::image::{render_png, Colormap, RenderOptions};
use albedo::segment::{merge_and_label, region_grow, MaterialLabels, MergeLimits, RegionOptions};
use albedo::simulate::presets::{preset, PresetScan, SCULPTURE_LABEL};
use albedo::simulate::scene_file::ScannerSpec;
use albedo::{FieldData, PointCloud};
use anyhow::{bail, Context};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The material of the sculpture in the `sculpture` preset.
const SCULPTURE_MATERIAL: &str = "bronze";
/// Largest relative RMS misfit for a segment to get a material.
const MAX_DISTANCE: f64 = 0.25;
/// The incidence limit of the k_d map.
const GRAZING_DEG: f64 = 80.0;

/// A figure of the report: file name (relative to the report) and caption.
struct Figure {
    file: String,
    caption: String,
}

struct Progress {
    start: Instant,
    step: usize,
}

impl Progress {
    fn stage(&mut self, what: &str) {
        self.step += 1;
        eprintln!(
            "[{:>5.1} s] {}. {what}",
            self.start.elapsed().as_secs_f64(),
            self.step
        );
    }
}

fn input_args() -> InputArgs {
    InputArgs {
        format: None,
        intensity_field: None,
        origin: None,
    }
}

/// Simulates each scan of a series with `receiver`'s sensor into `dir`.
fn simulate_series(
    scans: Vec<PresetScan>,
    receiver: &ScannerSpec,
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    let mut out = Vec::new();
    for mut s in scans {
        s.scene.scanner = s.scene.scanner.with_receiver_of(receiver);
        let loaded = s
            .scene
            .load()
            .map_err(|e| anyhow::anyhow!("preset {}: {e}", s.name))?;
        let sim = albedo::simulate::scan(&loaded.scene, &loaded.scanner, &loaded.receiver, 1);
        let path = dir.join(format!("{}.ply", s.name));
        albedo::io::write(&path, &sim.cloud, &WriteOptions::default())?;
        out.push(path);
    }
    Ok(out)
}

/// The k_d map of a scene with known materials, its segments and their labels.
struct Mapped {
    kd: KdMap,
    segment: Vec<i32>,
    labels: MaterialLabels,
    /// Segments before merging, and the tolerance of region growing.
    grown: usize,
    tolerance: f64,
    incidence_deg: Vec<f32>,
}

/// Geometry, a first k_d map (each point inverted under the best-matching
/// material), region growing on it, merging and labelling against the
/// signatures, and the final k_d map with each point inverted under its
/// segment's material. Adds every field to the cloud.
fn map_scene(
    cloud: &mut PointCloud,
    attenuation: &Attenuation,
    signatures: &[Signature],
) -> anyhow::Result<Mapped> {
    let normals = estimate_normals(cloud, &NormalOptions::default(), &|_| {})?;
    let g = range_and_incidence(cloud, &normals);
    let options = KdOptions {
        grazing_limit_deg: GRAZING_DEG,
        signatures: signatures.to_vec(),
        ..Default::default()
    };
    let first = kd_map(
        cloud,
        &g.range,
        &g.incidence_deg,
        attenuation,
        &options,
        &|_| {},
    );
    let regions = region_grow(
        cloud,
        &first.kd,
        Some(&first.kd_stderr),
        None,
        &RegionOptions::default(),
    );
    let (y, theta) = returns(cloud, &g.range, &g.incidence_deg, attenuation, GRAZING_DEG);
    let (remap, labels) = merge_and_label(
        &regions.segment,
        &y,
        &theta,
        regions.count,
        &regions.adjacency,
        signatures,
        MergeLimits {
            max_distance: MAX_DISTANCE,
            min_edges: 3,
        },
    );
    let segment: Vec<i32> = regions
        .segment
        .iter()
        .map(|&s| usize::try_from(s).map_or(s, |s| remap[s]))
        .collect();
    let material_of = |s: i32| {
        usize::try_from(s)
            .ok()
            .and_then(|s| labels.material.get(s).copied().flatten())
    };
    let assigned: Vec<u16> = segment
        .iter()
        .map(|&s| material_of(s).map_or(u16::MAX, |m| m as u16))
        .collect();
    let kd = kd_map(
        cloud,
        &g.range,
        &g.incidence_deg,
        attenuation,
        &KdOptions {
            assigned: Some(assigned),
            ..options
        },
        &|_| {},
    );
    for (name, values) in [
        (names::NX, normals.nx),
        (names::NY, normals.ny),
        (names::NZ, normals.nz),
        (names::CURVATURE, normals.curvature),
        (names::RANGE, g.range),
        (names::INCIDENCE_DEG, g.incidence_deg.clone()),
        (names::KD, kd.kd.clone()),
        (names::KD_STDERR, kd.kd_stderr.clone()),
        (names::KS, kd.ks.clone()),
    ] {
        cloud.set_field(name, FieldData::F32(values));
    }
    cloud.set_field(names::SEGMENT, FieldData::I32(segment.clone()));
    // The simulator's own material ids are the truth; keep them apart.
    if let Some(truth) = cloud.take_field(names::MATERIAL) {
        cloud.set_field("material_in", truth.data);
    }
    let ids: Vec<i32> = segment
        .iter()
        .map(|&s| material_of(s).map_or(-1, |m| m as i32))
        .collect();
    cloud.set_field(names::MATERIAL, FieldData::I32(ids));
    Ok(Mapped {
        kd,
        segment,
        labels,
        grown: regions.count,
        tolerance: regions.tolerance,
        incidence_deg: g.incidence_deg,
    })
}

fn values(cloud: &PointCloud, name: &str) -> Vec<f64> {
    cloud
        .field(name)
        .map(|f| f.data.to_f64_vec())
        .unwrap_or_else(|| vec![f64::NAN; cloud.len()])
}

fn percentile(v: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[allow(clippy::too_many_arguments)]
fn picture(
    dir: &Path,
    figures: &mut Vec<Figure>,
    file: &str,
    cloud: &PointCloud,
    values: &[f64],
    options: RenderOptions,
    caption: &str,
) -> anyhow::Result<()> {
    render_png(&dir.join(file), cloud, values, &options)?;
    figures.push(Figure {
        file: file.into(),
        caption: caption.into(),
    });
    Ok(())
}

/// The E57 pump room from ../shared/data, looked for beside the working
/// directory and beside the source tree.
fn default_real_scan() -> Option<PathBuf> {
    shared_file("e57_pumpA/pumpAVisualReferenceImage.e57")
}

/// A file of ../shared/data (or ALBEDO_SHARED_DATA), if present.
fn shared_file(rel: &str) -> Option<PathBuf> {
    let rel = Path::new(rel);
    let mut roots: Vec<PathBuf> = std::env::var_os("ALBEDO_SHARED_DATA")
        .map(PathBuf::from)
        .into_iter()
        .collect();
    roots.push(PathBuf::from("../shared/data"));
    roots.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    roots.into_iter().map(|r| r.join(rel)).find(|p| p.is_file())
}

pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let mut progress = Progress {
        start: Instant::now(),
        step: 0,
    };
    let dir = &args.out;
    std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    let mut figures: Vec<Figure> = Vec::new();
    let mut metrics = serde_json::Map::new();

    // 1. Setup I with the sculpture's sensor: Z_att from a grey target.
    let sculpture = preset("sculpture").and_then(|mut v| v.pop());
    let Some(sculpture) = sculpture else {
        bail!("the sculpture preset is missing");
    };
    let sensor = sculpture.scene.scanner.clone();
    progress.stage("setup I: a grey foam target (k_d 0.25) at 1.6–20 m, for Z_att");
    let setup1 = simulate_series(
        preset("setup1").unwrap_or_default(),
        &sensor,
        &dir.join("scans/setup1"),
    )?;
    let calibration = dir.join("calibration.toml");
    let grey: Vec<PathBuf> = setup1
        .iter()
        .filter(|p| p.to_string_lossy().contains("grey_foam"))
        .cloned()
        .collect();
    let calibrate = |model: Option<String>| {
        crate::calibrate::run(CalibrateArgs {
            files: grey.clone(),
            reflectance: 0.25,
            output: calibration.clone(),
            model,
            k: None,
            input: input_args(),
            json: false,
        })
    };
    calibrate(None)?;
    // AIC (calibrate's rule) favours the table, exact at its six knots; but
    // a table says nothing between knots (linear interpolation there is off
    // by a few per cent on a curved Z_att). BIC charges each knot, so the
    // demo keeps the model BIC prefers.
    let first = CalibrationFile::parse(&std::fs::read_to_string(&calibration)?)
        .map_err(|e| anyhow::anyhow!("{}: {e}", calibration.display()))?;
    let by_bic = first
        .candidates
        .iter()
        .min_by(|a, b| a.bic.total_cmp(&b.bic))
        .map(|q| q.model.clone());
    if let Some(m) = by_bic.filter(|m| *m != first.quality.model) {
        eprintln!(
            "demo: keeping {m}, the best by BIC, instead of {} (the best by AIC)",
            first.quality.model
        );
        calibrate(Some(m))?;
    }
    figures.push(Figure {
        file: "calibration_attenuation.png".into(),
        caption: "Fig. 4 — Z_att against range: the grey target's I / (K cos θ) at six distances, with every fitted attenuation model (calibration.toml keeps the best by AIC).".into(),
    });
    let cal = CalibrationFile::parse(&std::fs::read_to_string(&calibration)?)
        .map_err(|e| anyhow::anyhow!("{}: {e}", calibration.display()))?;
    metrics.insert(
        "calibration".into(),
        json!({"model": cal.attenuation.name(), "rmse": json_number(cal.quality.rmse), "r2": json_number(cal.quality.r2)}),
    );

    // 2. Setup II: every material at six angles, every model fitted.
    progress.stage("setup II: 11 materials at 0–45°, five reflectance models each");
    let mut series = preset("setup2").unwrap_or_default();
    series.extend(preset("setup2-outdoor").unwrap_or_default());
    let mut material_names: Vec<String> = Vec::new();
    for s in &series {
        let name = s
            .name
            .rsplit_once('_')
            .map_or(s.name.clone(), |(m, _)| m.to_string());
        if !material_names.contains(&name) {
            material_names.push(name);
        }
    }
    let setup2 = simulate_series(series, &sensor, &dir.join("scans/setup2"))?;
    std::fs::create_dir_all(dir.join("materials"))?;
    let mut per_material = Vec::new();
    for name in &material_names {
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
        let output = dir.join("materials").join(format!("{name}.toml"));
        crate::characterize::run(CharacterizeArgs {
            files,
            name: Some(name.replace('_', " ")),
            calibration: Some(calibration.clone()),
            merge: Vec::new(),
            output: output.clone(),
            huber: None,
            k: None,
            input: input_args(),
            json: false,
        })?;
        per_material.push(output);
    }
    let materials_path = dir.join("materials.toml");
    crate::characterize::run(CharacterizeArgs {
        files: Vec::new(),
        name: None,
        calibration: None,
        merge: per_material,
        output: materials_path.clone(),
        huber: None,
        k: None,
        input: input_args(),
        json: false,
    })?;
    for (file, caption) in [
        ("materials/aluminium_aluminium_angle.png", "Fig. 5 — aluminium: I / Z_att against view angle with every model; the Blinn–Phong lobe near 0°."),
        ("materials/black_foam_black_foam_angle.png", "Fig. 6 — black foam: low and flat, Lambertian."),
        ("materials/bronze_bronze_angle.png", "Fig. 9 — bronze (the sculpture's material): a weaker, wider lobe."),
        ("materials_kd.png", "Fig. 7 — k_d of each material (best model), with standard errors."),
        ("materials_kbp.png", "Fig. 8 — k_BP (Blinn–Phong specular coefficient) of each material."),
    ] {
        figures.push(Figure {
            file: file.into(),
            caption: caption.into(),
        });
    }
    let (mfile, signatures) = crate::stages::load_signatures(&materials_path)?;
    let mut kd_table = Vec::new();
    for s in &signatures {
        let truth = albedo::simulate::presets::materials()
            .into_iter()
            .chain(albedo::simulate::presets::outdoor_materials())
            .find(|m| m.name == s.name);
        kd_table.push(json!({
            "material": s.name, "model": s.basis.model.name(),
            "kd": json_number(s.kd), "kd_true": truth.map_or(Value::Null, |t| json_number(t.kd)),
        }));
    }
    metrics.insert("materials".into(), json!(kd_table));
    let Some(bronze) = signatures.iter().position(|s| s.name == SCULPTURE_MATERIAL) else {
        bail!(
            "{}: no {SCULPTURE_MATERIAL} entry",
            materials_path.display()
        );
    };

    // 3. The sculpture scene: k_d map, segments, materials, ROC.
    progress.stage("the sculpture scene: normals, k_d map, region growing, material labels");
    let loaded = sculpture
        .scene
        .load()
        .map_err(|e| anyhow::anyhow!("sculpture: {e}"))?;
    let sim = albedo::simulate::scan(&loaded.scene, &loaded.scanner, &loaded.receiver, 1);
    let mut cloud = sim.cloud;
    let attenuation = cal.attenuation.clone();
    let mapped = map_scene(&mut cloud, &attenuation, &signatures)?;
    let truth = values(&cloud, names::LABEL);
    let class: Vec<Option<bool>> = truth
        .iter()
        .map(|&t| t.is_finite().then_some(t == SCULPTURE_LABEL as f64))
        .collect();
    let score: Vec<f64> = mapped
        .segment
        .iter()
        .map(|&s| usize::try_from(s).map_or(f64::NAN, |s| mapped.labels.margin(s, bronze)))
        .collect();
    cloud.set_field(
        "match_bronze",
        FieldData::F32(score.iter().map(|v| *v as f32).collect()),
    );
    let Some(r) = roc(&score, &class) else {
        bail!("the sculpture scene has no sculpture points");
    };
    crate::roc::plot(
        &dir.join("sculpture_roc.png"),
        &r,
        "sculpture: bronze segment margin",
    )?;
    // The best single region against the sculpture.
    let count = mapped.labels.material.len();
    let mut inter = vec![0usize; count];
    let mut size = vec![0usize; count];
    let positives = class.iter().filter(|c| **c == Some(true)).count();
    for (i, &s) in mapped.segment.iter().enumerate() {
        if let Ok(s) = usize::try_from(s) {
            size[s] += 1;
            if class[i] == Some(true) {
                inter[s] += 1;
            }
        }
    }
    let (best_segment, best_iou) = (0..count)
        .map(|s| {
            (
                s,
                inter[s] as f64 / (size[s] + positives - inter[s]).max(1) as f64,
            )
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, f64::NAN));
    let kd_values: Vec<f64> = mapped.kd.kd.iter().map(|v| *v as f64).collect();
    let kd_only = roc(&kd_values, &class);
    // k_d error on the diffuse surfaces (no specular term) below 60°.
    let kd_true = values(&cloud, "kd_true");
    let ks_true = values(&cloud, "ks_true");
    let mut errors = Vec::new();
    let (mut err_theta, mut err_ratio) = (Vec::new(), Vec::new());
    for i in 0..cloud.len() {
        let (kd, t) = (kd_values[i], mapped.incidence_deg[i] as f64);
        if ks_true[i] == 0.0 && kd_true[i] > 0.0 && kd.is_finite() {
            err_theta.push(t);
            err_ratio.push(kd / kd_true[i]);
            if t < 60.0 {
                errors.push((kd / kd_true[i] - 1.0).abs());
            }
        }
    }
    let diffuse_points = errors.len();
    let kd_median = percentile(&errors, 0.5);
    let kd_p90 = percentile(&errors, 0.9);
    albedo::render::plots::scatter_with_curves(
        &dir.join("sculpture_kd_error.png"),
        "Diffuse surfaces: estimated k_d / true k_d against incidence",
        "incidence θ (°)",
        "k_d / k_d,true",
        &err_theta,
        &err_ratio,
        &[("exact".into(), vec![(0.0, 1.0), (GRAZING_DEG, 1.0)])],
    )
    .map_err(|e| anyhow::anyhow!("sculpture_kd_error.png: {e}"))?;
    let mut sculpture_metrics = roc_json(&r);
    sculpture_metrics["points"] = json!(cloud.len());
    sculpture_metrics["with_kd"] = json!(mapped.kd.with_kd);
    sculpture_metrics["grazing"] = json!(mapped.kd.grazing);
    sculpture_metrics["segments_grown"] = json!(mapped.grown);
    sculpture_metrics["segments"] = json!(count);
    sculpture_metrics["region_tolerance"] = json_number(mapped.tolerance);
    sculpture_metrics["region_iou"] = json_number(best_iou);
    sculpture_metrics["region_segment"] = json!(best_segment);
    sculpture_metrics["region_material"] =
        json!(mapped.labels.material[best_segment].map(|m| signatures[m].name.clone()));
    sculpture_metrics["score"] =
        json!("match_bronze: the segment's misfit margin for bronze over the next best material");
    metrics.insert("sculpture".into(), sculpture_metrics);
    if let Some(k) = &kd_only {
        metrics.insert("sculpture_kd_only".into(), roc_json(k));
    }
    metrics.insert(
        "diffuse_kd_error".into(),
        json!({"median": json_number(kd_median), "p90": json_number(kd_p90), "points": diffuse_points, "max_incidence_deg": 60.0}),
    );
    let bronze_kd: Vec<f64> = (0..cloud.len())
        .filter(|&i| class[i] == Some(true))
        .map(|i| kd_values[i])
        .collect();
    let bronze_median = percentile(&bronze_kd, 0.5);
    albedo::io::write(dir.join("sculpture.ply"), &cloud, &WriteOptions::default())?;

    progress.stage("pictures of the sculpture scene");
    let intensity: Vec<f64> = cloud
        .intensity
        .as_ref()
        .map(|i| i.values.iter().map(|v| *v as f64).collect())
        .unwrap_or_default();
    let jet01 = |title: &str| RenderOptions {
        range: Some((0.0, 1.0)),
        title: title.into(),
        label: "k_d".into(),
        ..Default::default()
    };
    picture(dir, &mut figures, "sculpture_intensity.png", &cloud, &intensity, RenderOptions {
        colormap: Colormap::Gray,
        title: "Sculpture scene: raw intensity (what the scanner reports)".into(),
        label: "intensity".into(),
        ..Default::default()
    }, "Fig. 10 — the scene as the scanner reports it: intensity falls with range and angle, so the sculpture does not stand out.")?;
    picture(dir, &mut figures, "sculpture_kd.png", &cloud, &kd_values, jet01("Sculpture scene: k_d (red 1, blue 0)"),
        "Fig. 11 — the k_d map: range and angle removed, each point inverted under its segment's material. Grey: grazing incidence (> 80°).")?;
    let seg: Vec<f64> = mapped.segment.iter().map(|&s| s as f64).collect();
    picture(dir, &mut figures, "sculpture_segments.png", &cloud, &seg, RenderOptions {
        categorical: true,
        title: format!("Sculpture scene: {count} segments (region growing on k_d, merged by material)"),
        ..Default::default()
    }, "Segments: region growing over the neighbour graph with the tolerance taken from the k_d noise, then touching segments that one material explains as well are merged.")?;
    let mat: Vec<f64> = values(&cloud, names::MATERIAL);
    picture(dir, &mut figures, "sculpture_materials.png", &cloud, &mat, RenderOptions {
        categorical: true,
        legend: signatures.iter().enumerate().map(|(k, s)| (k as i64, s.name.clone())).collect(),
        title: "Sculpture scene: material of each segment".into(),
        ..Default::default()
    }, "Each segment labelled with the material whose whole intensity–angle curve fits it best (grey: unknown or none).")?;
    figures.push(Figure {
        file: "sculpture_roc.png".into(),
        caption: format!("ROC of the bronze margin against the truth: AUC {:.4}; the markers are Youden's J and the paper's rule.", r.auc),
    });
    figures.push(Figure {
        file: "sculpture_kd_error.png".into(),
        caption: format!("k_d / true k_d on the diffuse surfaces: median error {:.2} %, 90th percentile {:.2} % below 60°.", 100.0 * kd_median, 100.0 * kd_p90),
    });

    // 4. The same scene from a second position (the paper's Fig. 12).
    progress.stage("the sculpture from a second position");
    let mut second = sculpture.scene.clone();
    second.scanner.position = [4.0, -4.0, 1.6];
    second.scanner.rotation_deg = [0.0, 0.0, 45.0];
    let loaded2 = second
        .load()
        .map_err(|e| anyhow::anyhow!("sculpture (second position): {e}"))?;
    let mut cloud2 =
        albedo::simulate::scan(&loaded2.scene, &loaded2.scanner, &loaded2.receiver, 2).cloud;
    let mapped2 = map_scene(&mut cloud2, &attenuation, &signatures)?;
    let kd2: Vec<f64> = mapped2.kd.kd.iter().map(|v| *v as f64).collect();
    let label2 = values(&cloud2, names::LABEL);
    let bronze_kd2: Vec<f64> = (0..cloud2.len())
        .filter(|&i| label2[i] == SCULPTURE_LABEL as f64)
        .map(|i| kd2[i])
        .collect();
    let bronze_median2 = percentile(&bronze_kd2, 0.5);
    picture(dir, &mut figures, "sculpture_kd_second.png", &cloud2, &kd2, jet01("Sculpture scene from a second position: k_d"),
        &format!("Fig. 12 — the k_d map of a second scan from another position: the sculpture's median k_d is {bronze_median2:.3} here and {bronze_median:.3} in the first scan."))?;
    metrics.insert(
        "second_position".into(),
        json!({"points": cloud2.len(), "sculpture_kd_median": json_number(bronze_median2), "first_sculpture_kd_median": json_number(bronze_median)}),
    );

    // 5. A real scan, when one is at hand.
    let real = args.real.clone().or_else(default_real_scan);
    match real {
        Some(path) => {
            progress.stage(&format!("a real scan: {}", path.display()));
            let read = albedo::io::read(&path, &albedo::io::ReadOptions::default())?;
            let mut rc = read.cloud;
            let normals = estimate_normals(&rc, &NormalOptions { orient: rc.origin.is_known(), ..Default::default() }, &|_| {})
                .with_context(|| format!("{}", path.display()))?;
            let g = range_and_incidence(&rc, &normals);
            let unit = Attenuation::Polynomial { coefficients: vec![1.0] };
            let map = kd_map(&rc, &g.range, &g.incidence_deg, &unit, &KdOptions::default(), &|_| {});
            let regions = region_grow(&rc, &map.kd, Some(&map.kd_stderr), None, &RegionOptions::default());
            let kd_sorted: Vec<f64> = map.kd.iter().map(|v| *v as f64).collect();
            let (p05, p50, p95) = (
                percentile(&kd_sorted, 0.05),
                percentile(&kd_sorted, 0.5),
                percentile(&kd_sorted, 0.95),
            );
            let name = path.file_name().map_or("scan".into(), |s| s.to_string_lossy().into_owned());
            let ri: Vec<f64> = rc.intensity.as_ref().map(|i| i.values.iter().map(|v| *v as f64).collect()).unwrap_or_else(|| vec![f64::NAN; rc.len()]);
            let kdv: Vec<f64> = map.kd.iter().map(|v| *v as f64).collect();
            let segv: Vec<f64> = regions.segment.iter().map(|&s| s as f64).collect();
            picture(dir, &mut figures, "real_intensity.png", &rc, &ri, RenderOptions {
                colormap: Colormap::Gray,
                title: format!("{name}: raw intensity"),
                label: "intensity".into(),
                ..Default::default()
            }, &format!("A real scan ({name}, {} points): raw intensity as a panorama.", rc.len()))?;
            picture(dir, &mut figures, "real_kd.png", &rc, &kdv, RenderOptions {
                range: Some((p05, p95)),
                title: format!("{name}: relative k_d (no calibration: Z_att = 1)"),
                label: "k_d (rel.)".into(),
                ..Default::default()
            }, &format!("The same scan's k_d map: incidence removed, range not (no calibration targets came with it), so k_d is relative; median {p50:.3}."))?;
            picture(dir, &mut figures, "real_segments.png", &rc, &segv, RenderOptions {
                categorical: true,
                title: format!("{name}: {} segments by k_d", regions.count),
                ..Default::default()
            }, "Its segments by region growing on k_d, with the default tolerance from the scan's own k_d noise.")?;
            rc.set_field(names::KD, FieldData::F32(map.kd.clone()));
            metrics.insert(
                "real".into(),
                json!({"file": path.display().to_string(), "points": rc.len(), "with_kd": map.with_kd, "grazing": map.grazing,
                       "kd_median": json_number(p50), "segments": regions.count, "calibrated": false}),
            );
        }
        None => eprintln!("no real scan at hand (../shared/data not found, no --real): the real-scan part is skipped"),
    }

    // 6. Self-calibration of raw-intensity spinning frames, when at hand.
    // (file, metrics key and picture prefix, name, the raw picture's name)
    for (file, key, name, raw_png) in [
        (
            "ouster/OS-2-128-U1_v2.3.0_1024x10_frame0.pcd",
            "ouster",
            "Ouster OS2-128",
            "ouster_signal.png",
        ),
        (
            "pcd_128ring/000000.pcd",
            "ring128",
            "128-beam PCD",
            "ring128_raw.png",
        ),
    ] {
        if let Some(path) = shared_file(file) {
            progress.stage(&format!(
                "self-calibration of the {name} frame (no targets)"
            ));
            let m = self_calibrated_panorama(dir, &mut figures, &path, (key, raw_png), name)?;
            metrics.insert(format!("{key}_self_calibration"), m);
        }
    }

    // 7. The report.
    progress.stage("report");
    let elapsed = progress.start.elapsed().as_secs_f64();
    metrics.insert("seconds".into(), json_number(elapsed));
    let metrics = Value::Object(metrics);
    let text = serde_json::to_string_pretty(&metrics)? + "\n";
    atomic_write(&dir.join("metrics.json"), |w| {
        std::io::Write::write_all(w, text.as_bytes())
    })?;
    let html = index_html(&metrics, &figures, &mfile.materials.len());
    atomic_write(&dir.join("index.html"), |w| {
        std::io::Write::write_all(w, html.as_bytes())
    })?;
    let s = &metrics["sculpture"];
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let mut table = String::new();
    table += &format!(
        "albedo demo: {} figures, metrics.json and index.html in {} ({elapsed:.1} s)\n\n",
        figures.len(),
        dir.display()
    );
    table += "  measure                                   value     target\n";
    table += &format!(
        "  sculpture accuracy (Youden)              {:>7.2} %   >= 95 %\n",
        100.0 * num(&s["accuracy"])
    );
    table += &format!(
        "  sculpture sensitivity (Youden)           {:>7.2} %   >= 95 %\n",
        100.0 * num(&s["sensitivity"])
    );
    table += &format!(
        "  sculpture specificity (Youden)           {:>7.2} %\n",
        100.0 * num(&s["specificity"])
    );
    table += &format!(
        "  sculpture AUC                            {:>9.4}\n",
        num(&s["auc"])
    );
    table += &format!(
        "  paper rule accuracy / sensitivity        {:>5.1} / {:.1} %   (paper: 69.8 / 94.6 %)\n",
        100.0 * num(&s["paper_rule"]["accuracy"]),
        100.0 * num(&s["paper_rule"]["sensitivity"])
    );
    table += &format!(
        "  best region IoU with the sculpture       {:>9.4}   >= 0.9\n",
        best_iou
    );
    table += &format!(
        "  k_d alone: AUC                           {:>9.4}\n",
        kd_only.as_ref().map_or(f64::NAN, |k| k.auc)
    );
    table += &format!(
        "  diffuse k_d error < 60°: median          {:>7.2} %   <= 2 %\n",
        100.0 * kd_median
    );
    table += &format!(
        "  diffuse k_d error < 60°: 90th pct        {:>7.2} %   <= 6 %\n",
        100.0 * kd_p90
    );
    table += &format!(
        "  sculpture k_d, positions 1 / 2           {:.3} / {:.3}   (true {:.2})\n",
        bronze_median, bronze_median2, signatures[bronze].kd
    );
    if let Some(r) = metrics.get("real") {
        table += &format!(
            "  real scan: k_d for {} of {} points, {} segments\n",
            r["with_kd"], r["points"], r["segments"]
        );
    }
    print_stdout(&table)?;
    if args.json {
        print_stdout(&text)?;
    }
    Ok(())
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn index_html(metrics: &Value, figures: &[Figure], materials: &usize) -> String {
    let s = &metrics["sculpture"];
    let row = |name: &str, v: &Value| {
        format!(
            "<tr><td>{}</td><td>{}</td></tr>\n",
            escape(name),
            escape(&v.to_string())
        )
    };
    let mut rows = String::new();
    for key in [
        "auc",
        "accuracy",
        "sensitivity",
        "specificity",
        "precision",
        "f1",
        "iou",
        "tp",
        "fp",
        "tn",
        "fn",
        "region_iou",
    ] {
        rows += &row(&format!("sculpture {key}"), &s[key]);
    }
    rows += &row("paper rule accuracy", &s["paper_rule"]["accuracy"]);
    rows += &row("paper rule sensitivity", &s["paper_rule"]["sensitivity"]);
    rows += &row(
        "diffuse k_d error median (< 60°)",
        &metrics["diffuse_kd_error"]["median"],
    );
    rows += &row(
        "diffuse k_d error p90 (< 60°)",
        &metrics["diffuse_kd_error"]["p90"],
    );
    rows += &row("k_d alone AUC", &metrics["sculpture_kd_only"]["auc"]);
    rows += &row("seconds", &metrics["seconds"]);
    let mut figs = String::new();
    for f in figures {
        figs += &format!(
            "<figure><a href=\"{0}\"><img src=\"{0}\" alt=\"{1}\"></a><figcaption>{1}</figcaption></figure>\n",
            escape(&f.file),
            escape(&f.caption)
        );
    }
    format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>albedo demo</title>\n<style>\
body{{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}}\
figure{{margin:1.5em 0}}img{{max-width:100%;border:1px solid #ccc}}figcaption{{font-size:0.95em;color:#444}}\
table{{border-collapse:collapse}}td{{border:1px solid #ccc;padding:0.2em 0.6em}}</style></head><body>\n\
<h1>albedo demo: material reflectance from LiDAR intensity</h1>\n\
<p>Simulated after Tatoglu &amp; Pochiraju: Z_att calibrated on a grey target at six distances, {materials} (material, model) fits \
from scans at six angles, then the k_d map of an outdoor sculpture scene, its segments, their materials and an ROC evaluation \
against the simulator's truth. All numbers are in <a href=\"metrics.json\">metrics.json</a>.</p>\n\
<table>\n{rows}</table>\n{figs}</body></html>\n"
    )
}

/// One spinning frame self-calibrated without and with ring gains: its raw
/// intensity and k_d as panoramas, the stripes between beams (median
/// |Δ ln| of neighbouring beams on one surface) and, where the sensor
/// reports a calibrated `reflectivity`, the Spearman correlations with it.
fn self_calibrated_panorama(
    dir: &Path,
    figures: &mut Vec<Figure>,
    path: &Path,
    (key, raw_png): (&str, &str),
    name: &str,
) -> anyhow::Result<Value> {
    use albedo::reflectance::selfcal::{calibrate_scan, spearman, SelfCalOptions};
    let oc = albedo::io::read(path, &albedo::io::ReadOptions::default())?.cloud;
    let ring: Option<Vec<u32>> = oc.field(names::RING).map(|f| {
        (0..f.data.len())
            .map(|i| f.data.get_f64(i) as u32)
            .collect()
    });
    let iv = oc
        .intensity
        .as_ref()
        .map(|i| i.values.clone())
        .unwrap_or_default();
    let raw: Vec<f64> = iv.iter().map(|&v| v as f64).collect();
    // k_d and signal / Z(r) per point under one calibration.
    let fit = |per_ring: bool| -> Option<(_, Vec<f64>, Vec<f64>, Vec<f32>)> {
        let options = SelfCalOptions {
            per_ring,
            ..Default::default()
        };
        let (cal, g) = calibrate_scan(&oc, ring.as_deref(), &options)?;
        let att = cal.attenuation();
        let gain = |i: usize| {
            ring.as_ref()
                .and_then(|r| cal.ring_gain.get(r[i] as usize))
                .copied()
                .unwrap_or(1.0)
        };
        let range_only: Vec<f64> = (0..oc.len())
            .map(|i| raw[i] / (att.evaluate(g.range[i] as f64) * gain(i)))
            .collect();
        let kd: Vec<f64> = (0..oc.len())
            .map(|i| range_only[i] / cal.angle_response(g.incidence_deg[i] as f64))
            .collect();
        Some((cal, kd, range_only, g.range))
    };
    let (Some((_, kd_plain, _, range)), Some((cal, kd, range_only, _))) = (fit(false), fit(true))
    else {
        return Ok(json!({"calibrated": false}));
    };
    let stripes = |v: &[f64]| {
        oc.grid
            .as_ref()
            .and_then(|g| albedo::eval::stripe_contrast(g, v, &range, 0.03))
            .map_or(Value::Null, json_number)
    };
    let mut gains = cal.ring_gain.clone();
    gains.sort_by(f64::total_cmp);
    let q = |p: f64| {
        gains
            .get(((gains.len().max(1) - 1) as f64 * p).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let mut m = json!({
        "file": path.display().to_string(),
        "patches": cal.patches,
        "rings": gains.len(),
        "ring_gain_min": json_number(q(0.0)),
        "ring_gain_max": json_number(q(1.0)),
        "ring_gain_p05": json_number(q(0.05)),
        "ring_gain_p95": json_number(q(0.95)),
        "stripes_raw": stripes(&raw),
        "stripes_kd_without_ring_gains": stripes(&kd_plain),
        "stripes_kd": stripes(&kd),
    });
    let mut caption = format!(
        "The same frame after self-calibration: Z(r), g(θ) and {} ring gains (5–95 % {:.2}–{:.2}) from the scene alone. Stripes between neighbouring beams (median |Δ ln| on one surface): raw {}, k_d without ring gains {}, with them {}.",
        gains.len(),
        q(0.05),
        q(0.95),
        m["stripes_raw"],
        m["stripes_kd_without_ring_gains"],
        m["stripes_kd"]
    );
    if oc.field("reflectivity").is_some() {
        let refl = values(&oc, "reflectivity");
        // Compared where the sensor reports a reflectivity and albedo a k_d.
        let sp = |v: &[f64]| {
            let (a, b): (Vec<f64>, Vec<f64>) = (0..v.len())
                .filter(|&i| refl[i] > 0.0 && kd[i].is_finite())
                .map(|i| (v[i], refl[i]))
                .unzip();
            spearman(&a, &b)
        };
        let (s_raw, s_kd, s_range, s_plain) = (sp(&raw), sp(&kd), sp(&range_only), sp(&kd_plain));
        caption += &format!(" Spearman with the sensor's calibrated reflectivity: raw {s_raw:.3}, signal/Z(r) {s_range:.3}, k_d {s_kd:.3} (without ring gains {s_plain:.3}).");
        m["spearman_raw"] = json_number(s_raw);
        m["spearman_range_only"] = json_number(s_range);
        m["spearman_kd"] = json_number(s_kd);
        m["spearman_kd_without_ring_gains"] = json_number(s_plain);
    }
    let log = |v: &[f64]| v.iter().map(|x| x.ln()).collect::<Vec<f64>>();
    picture(dir, figures, raw_png, &oc, &log(&raw), RenderOptions {
        colormap: Colormap::Turbo,
        title: format!("{name}: log raw intensity (before)"),
        label: "ln intensity".into(),
        width: 1600,
        ..Default::default()
    }, &format!("A {name} frame's raw intensity (log), as a panorama of the scan grid: range, angle and beam-to-beam gain all in it."))?;
    picture(
        dir,
        figures,
        &format!("{key}_kd.png"),
        &oc,
        &log(&kd),
        RenderOptions {
            colormap: Colormap::Turbo,
            title: format!("{name}: log k_d, self-calibrated (after)"),
            label: "ln k_d".into(),
            width: 1600,
            ..Default::default()
        },
        &caption,
    )?;
    Ok(m)
}
