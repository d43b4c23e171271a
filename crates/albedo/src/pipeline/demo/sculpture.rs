//! The field part of the demo: the sculpture scene's k_d map, segments,
//! materials and ROC against the simulator's truth, its pictures, and the
//! same scene from a second position (the paper's Fig. 10–12).

use super::setup::Materials;
use super::{intensity_of, percentile, values, Report, GRAZING_DEG};
use crate::cloud::{names, FieldData, PointCloud};
use crate::error::{Error, Result};
use crate::eval::{roc, Roc};
use crate::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use crate::io::WriteOptions;
use crate::pipeline::roc::RocReport;
use crate::pipeline::{json_number, Log};
use crate::reflectance::calibrate::CalibrationFile;
use crate::reflectance::{kd_map, returns, Attenuation, KdMap, KdOptions, Signature};
use crate::render::image::{Colormap, RenderOptions};
use crate::render::report::Figure;
use crate::render::viewer::{viewer_html, ViewerOptions};
use crate::segment::{merge_and_label, region_grow, MaterialLabels, MergeLimits, RegionOptions};
use crate::simulate::presets::{PresetScan, SCULPTURE_LABEL};
use serde_json::{json, Value};

/// Largest relative RMS misfit for a segment to get a material.
const MAX_DISTANCE: f64 = 0.25;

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

/// The segments of region growing on a first k_d map (each point inverted
/// under the best-matching material), merged and labelled against the
/// signatures; returns (segments, labels, segments grown, tolerance).
fn segments_by_material(
    cloud: &PointCloud,
    first: &KdMap,
    (range, incidence): (&[f32], &[f32]),
    attenuation: &Attenuation,
    signatures: &[Signature],
) -> (Vec<i32>, MaterialLabels, usize, f64) {
    let regions = region_grow(
        cloud,
        &first.kd,
        Some(&first.kd_stderr),
        None,
        &RegionOptions::default(),
    );
    let (y, theta) = returns(cloud, range, incidence, attenuation, GRAZING_DEG);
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
        .map(|&s| {
            usize::try_from(s)
                .ok()
                .and_then(|s| remap.get(s).copied())
                .unwrap_or(s)
        })
        .collect();
    (segment, labels, regions.count, regions.tolerance)
}

fn material_of(labels: &MaterialLabels, s: i32) -> Option<usize> {
    usize::try_from(s)
        .ok()
        .and_then(|s| labels.material.get(s).copied().flatten())
}

/// Geometry, a first k_d map, segments by material, and the final k_d map
/// with each point inverted under its segment's material. Adds every
/// field to the cloud.
fn map_scene(
    cloud: &mut PointCloud,
    attenuation: &Attenuation,
    signatures: &[Signature],
) -> Result<Mapped> {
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
    let (segment, labels, grown, tolerance) = segments_by_material(
        cloud,
        &first,
        (&g.range, &g.incidence_deg),
        attenuation,
        signatures,
    );
    let assigned: Vec<u16> = segment
        .iter()
        .map(|&s| material_of(&labels, s).map_or(u16::MAX, |m| m as u16))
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
        .map(|&s| material_of(&labels, s).map_or(-1, |m| m as i32))
        .collect();
    cloud.set_field(names::MATERIAL, FieldData::I32(ids));
    Ok(Mapped {
        kd,
        segment,
        labels,
        grown,
        tolerance,
        incidence_deg: g.incidence_deg,
    })
}

fn roc_value(r: &Roc) -> Value {
    serde_json::to_value(RocReport::from(r)).unwrap_or_default()
}

/// k_d / true k_d on the diffuse surfaces (no specular term): the errors
/// below 60°, and (θ, ratio) at every angle for the plot.
struct DiffuseErrors {
    below_60: Vec<f64>,
    theta: Vec<f64>,
    ratio: Vec<f64>,
}

fn diffuse_errors(cloud: &PointCloud, kd: &[f64], incidence_deg: &[f32]) -> DiffuseErrors {
    let kd_true = values(cloud, "kd_true");
    let ks_true = values(cloud, "ks_true");
    let mut e = DiffuseErrors {
        below_60: Vec::new(),
        theta: Vec::new(),
        ratio: Vec::new(),
    };
    for (((&kd, &t), &kt), &st) in kd.iter().zip(incidence_deg).zip(&kd_true).zip(&ks_true) {
        let t = t as f64;
        if st == 0.0 && kt > 0.0 && kd.is_finite() {
            e.theta.push(t);
            e.ratio.push(kd / kt);
            if t < 60.0 {
                e.below_60.push((kd / kt - 1.0).abs());
            }
        }
    }
    e
}

/// The sculpture's median k_d (points labelled as the sculpture).
fn sculpture_median(cloud: &PointCloud, kd: &[f64]) -> f64 {
    let label = values(cloud, names::LABEL);
    let v: Vec<f64> = kd
        .iter()
        .zip(&label)
        .filter(|(_, &l)| l == SCULPTURE_LABEL as f64)
        .map(|(&k, _)| k)
        .collect();
    percentile(&v, 0.5)
}

/// Maps the sculpture scene, scores it against the truth, draws it, and
/// maps it again from a second position.
pub fn map_and_evaluate(
    report: &mut Report,
    sculpture: &PresetScan,
    calibration: &CalibrationFile,
    materials: &Materials,
    log: &mut Log,
) -> Result<()> {
    log.step("the sculpture scene: normals, k_d map, region growing, material labels");
    let loaded = sculpture
        .scene
        .load()
        .map_err(|e| Error::Usage(format!("sculpture: {e}")))?;
    let mut cloud =
        crate::simulate::scan(&loaded.scene, &loaded.scanner, &loaded.receiver, 1).cloud;
    let attenuation = &calibration.attenuation;
    let signatures = &materials.signatures;
    let mapped = map_scene(&mut cloud, attenuation, signatures)?;
    let truth = values(&cloud, names::LABEL);
    let class: Vec<Option<bool>> = truth
        .iter()
        .map(|&t| t.is_finite().then_some(t == SCULPTURE_LABEL as f64))
        .collect();
    let score: Vec<f64> = mapped
        .segment
        .iter()
        .map(|&s| {
            usize::try_from(s).map_or(f64::NAN, |s| mapped.labels.margin(s, materials.bronze))
        })
        .collect();
    cloud.set_field(
        "match_bronze",
        FieldData::F32(score.iter().map(|v| *v as f32).collect()),
    );
    let Some(r) = roc(&score, &class) else {
        return Err(Error::Usage(
            "the sculpture scene has no sculpture points".into(),
        ));
    };
    crate::pipeline::roc::plot(
        &report.dir.join("sculpture_roc.png"),
        &r,
        "sculpture: bronze segment margin",
    )?;
    let count = mapped.labels.material.len();
    let (best_segment, best_iou) = crate::eval::best_region(&mapped.segment, &class, count);
    let kd_values: Vec<f64> = mapped.kd.kd.iter().map(|v| *v as f64).collect();
    let kd_only = roc(&kd_values, &class);
    let errors = diffuse_errors(&cloud, &kd_values, &mapped.incidence_deg);
    let kd_median = percentile(&errors.below_60, 0.5);
    let kd_p90 = percentile(&errors.below_60, 0.9);
    crate::render::plots::scatter_with_curves(
        &report.dir.join("sculpture_kd_error.png"),
        "Diffuse surfaces: estimated k_d / true k_d against incidence",
        "incidence θ (°)",
        "k_d / k_d,true",
        &errors.theta,
        &errors.ratio,
        &[("exact".into(), vec![(0.0, 1.0), (GRAZING_DEG, 1.0)])],
    )
    .map_err(|e| Error::Usage(format!("sculpture_kd_error.png: {e}")))?;
    let mut m = roc_value(&r);
    m["points"] = json!(cloud.len());
    m["with_kd"] = json!(mapped.kd.with_kd);
    m["grazing"] = json!(mapped.kd.grazing);
    m["segments_grown"] = json!(mapped.grown);
    m["segments"] = json!(count);
    m["region_tolerance"] = json_number(mapped.tolerance);
    m["region_iou"] = json_number(best_iou);
    m["region_segment"] = json!(best_segment);
    m["region_material"] = json!(mapped
        .labels
        .material
        .get(best_segment)
        .copied()
        .flatten()
        .and_then(|m| signatures.get(m))
        .map(|s| s.name.clone()));
    m["score"] =
        json!("match_bronze: the segment's misfit margin for bronze over the next best material");
    report.metric("sculpture", m);
    if let Some(k) = &kd_only {
        report.metric("sculpture_kd_only", roc_value(k));
    }
    report.metric(
        "diffuse_kd_error",
        json!({"median": json_number(kd_median), "p90": json_number(kd_p90), "points": errors.below_60.len(), "max_incidence_deg": 60.0}),
    );
    let bronze_median = sculpture_median(&cloud, &kd_values);
    crate::io::write(
        report.dir.join("sculpture.ply"),
        &cloud,
        &WriteOptions::default(),
    )?;
    embed_viewer(report, &cloud, log)?;
    log.step("pictures of the sculpture scene");
    draw_sculpture(report, &cloud, &kd_values, &mapped, signatures)?;
    report.figure("sculpture_roc.png", &format!("ROC of the bronze margin against the truth: AUC {:.4}; the markers are Youden's J and the paper's rule.", r.auc));
    report.figure("sculpture_kd_error.png", &format!("k_d / true k_d on the diffuse surfaces: median error {:.2} %, 90th percentile {:.2} % below 60°.", 100.0 * kd_median, 100.0 * kd_p90));
    second_position(
        report,
        sculpture,
        attenuation,
        signatures,
        bronze_median,
        log,
    )
}

/// The sculpture scene as an interactive 3D page (k_d, segments,
/// materials and every other field), embedded in the report; left out with
/// a note where this build has no viewer.
fn embed_viewer(report: &mut Report, cloud: &PointCloud, log: &mut Log) -> Result<()> {
    let options = ViewerOptions {
        title: "The sculpture scene: k_d map, segments and materials".into(),
        field: crate::cloud::names::KD.into(),
        id_fields: crate::pipeline::render::ID_FIELDS
            .iter()
            .map(|s| s.to_string())
            .chain(["kd_material".to_string()])
            .collect(),
    };
    match viewer_html(cloud, &options) {
        Ok(page) => {
            super::write_text(&report.dir.join("sculpture_view.html"), &page.html)?;
            report.views.push(Figure {
                file: "sculpture_view.html".into(),
                caption: "The sculpture scene in 3D (drag to orbit, wheel to zoom, click a point for its fields): choose kd, segment, material or label above the view.".into(),
            });
        }
        Err(e) => log.note(format!("the 3D view is left out of the report: {e}")),
    }
    Ok(())
}

fn kd_picture(title: &str) -> RenderOptions {
    RenderOptions {
        range: Some((0.0, 1.0)),
        title: title.into(),
        label: "k_d".into(),
        ..Default::default()
    }
}

/// Fig. 10, 11 and the segments and materials of the sculpture scene.
fn draw_sculpture(
    report: &mut Report,
    cloud: &PointCloud,
    kd_values: &[f64],
    mapped: &Mapped,
    signatures: &[Signature],
) -> Result<()> {
    let intensity = intensity_of(cloud, |_| Vec::new());
    report.picture(("sculpture_intensity.png", "The scene as the scanner reports it: intensity falls with range and angle, so the sculpture does not stand out (the paper's Fig. 10)."), cloud, &intensity, RenderOptions {
        colormap: Colormap::Gray,
        title: "Sculpture scene: raw intensity (what the scanner reports)".into(),
        label: "intensity".into(),
        ..Default::default()
    })?;
    report.picture(("sculpture_kd.png", "The k_d map: range and angle removed, each point inverted under its segment's material. Grey: no k_d, the beam grazes the surface (incidence > 80°) (the paper's Fig. 11)."), cloud, kd_values, kd_picture("Sculpture scene: k_d (red 1, blue 0)"))?;
    let seg: Vec<f64> = mapped.segment.iter().map(|&s| s as f64).collect();
    let count = mapped.labels.material.len();
    report.picture(("sculpture_segments.png", "Segments: region growing over the neighbour graph with the tolerance taken from the k_d noise, then touching segments that one material explains as well are merged."), cloud, &seg, RenderOptions {
        categorical: true,
        title: format!("Sculpture scene: {count} segments (region growing on k_d, merged by material)"),
        ..Default::default()
    })?;
    let mat = values(cloud, names::MATERIAL);
    report.picture(("sculpture_materials.png", "Each segment labelled with the material whose whole intensity–angle curve fits it best (grey: unknown or none)."), cloud, &mat, RenderOptions {
        categorical: true,
        legend: signatures.iter().enumerate().map(|(k, s)| (k as i64, s.name.clone())).collect(),
        title: "Sculpture scene: material of each segment".into(),
        ..Default::default()
    })
}

/// The same scene from a second position (the paper's Fig. 12).
fn second_position(
    report: &mut Report,
    sculpture: &PresetScan,
    attenuation: &Attenuation,
    signatures: &[Signature],
    bronze_median: f64,
    log: &mut Log,
) -> Result<()> {
    log.step("the sculpture from a second position");
    let mut second = sculpture.scene.clone();
    second.scanner.position = [4.0, -4.0, 1.6];
    second.scanner.rotation_deg = [0.0, 0.0, 45.0];
    let loaded = second
        .load()
        .map_err(|e| Error::Usage(format!("sculpture (second position): {e}")))?;
    let mut cloud =
        crate::simulate::scan(&loaded.scene, &loaded.scanner, &loaded.receiver, 2).cloud;
    let mapped = map_scene(&mut cloud, attenuation, signatures)?;
    let kd: Vec<f64> = mapped.kd.kd.iter().map(|v| *v as f64).collect();
    let median = sculpture_median(&cloud, &kd);
    report.picture(("sculpture_kd_second.png", &format!("The k_d map of a second scan from another position: the sculpture's median k_d is {median:.3} here and {bronze_median:.3} in the first scan (the paper's Fig. 12).")), &cloud, &kd, kd_picture("Sculpture scene from a second position: k_d"))?;
    report.metric(
        "second_position",
        json!({"points": cloud.len(), "sculpture_kd_median": json_number(median), "first_sculpture_kd_median": json_number(bronze_median)}),
    );
    Ok(())
}
