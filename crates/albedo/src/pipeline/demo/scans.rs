//! The real-scan part of the demo: a terrestrial scan's relative k_d map,
//! and spinning frames self-calibrated (no targets), before and after.

use super::{intensity_of, percentile, shared_file, values, Report};
use crate::cloud::{names, FieldData, PointCloud};
use crate::error::Result;
use crate::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use crate::pipeline::inputs::{in_file, unit_attenuation};
use crate::pipeline::{json_number, Log};
use crate::reflectance::selfcal::{calibrate_scan, spearman, SelfCalOptions, SelfCalibration};
use crate::reflectance::{kd_map, KdOptions};
use crate::render::image::{Colormap, RenderOptions};
use crate::segment::{region_grow, RegionOptions};
use serde_json::{json, Value};
use std::path::Path;

/// A real scan's k_d map, self-calibrated (no targets came with it), and
/// its segments; Z_att = 1 (said so) only when self-calibration finds too
/// few surface patches.
pub fn kd_of_real_scan(report: &mut Report, path: &Path, log: &mut Log) -> Result<()> {
    log.step(&format!("a real scan, self-calibrated: {}", path.display()));
    let read = crate::io::read(path, &crate::io::ReadOptions::default())?;
    let mut rc = read.cloud;
    let (map, range, calibrated) = match calibrate_scan(&rc, None, &SelfCalOptions::default()) {
        Some((cal, g)) => {
            let options = KdOptions {
                angle_response: Some((cal.angle_deg.clone(), cal.angle_factor.clone())),
                ..Default::default()
            };
            let map = kd_map(
                &rc,
                &g.range,
                &g.incidence_deg,
                &cal.attenuation(),
                &options,
                &|_| {},
            );
            (map, g.range, true)
        }
        None => {
            log.warn(format!(
                "{}: too few surface patches to self-calibrate: k_d with Z_att = 1",
                path.display()
            ));
            let options = NormalOptions {
                orient: rc.origin.is_known(),
                ..Default::default()
            };
            let options = crate::pipeline::geometry::options_for_scan(&options, &rc, path);
            let normals = in_file(path, estimate_normals(&rc, &options, &|_| {}))?;
            let g = range_and_incidence(&rc, &normals);
            let map = kd_map(
                &rc,
                &g.range,
                &g.incidence_deg,
                &unit_attenuation(),
                &KdOptions::default(),
                &|_| {},
            );
            (map, g.range, false)
        }
    };
    let regions = region_grow(
        &rc,
        &map.kd,
        Some(&map.kd_stderr),
        None,
        &RegionOptions::default(),
    );
    let kdv: Vec<f64> = map.kd.iter().map(|v| *v as f64).collect();
    let (p05, p50, p95) = (
        percentile(&kdv, 0.05),
        percentile(&kdv, 0.5),
        percentile(&kdv, 0.95),
    );
    let name = path
        .file_name()
        .map_or("scan".into(), |s| s.to_string_lossy().into_owned());
    let ri = intensity_of(&rc, |n| vec![f64::NAN; n]);
    // A label-free check that range was removed: the rank correlation of
    // each value with range, over the points with a k_d.
    let with_range = |v: &[f64]| {
        let (a, b): (Vec<f64>, Vec<f64>) = (0..v.len())
            .filter(|&i| kdv[i].is_finite())
            .map(|i| (v[i], range[i] as f64))
            .unzip();
        spearman(&a, &b)
    };
    let (r_raw, r_kd) = (with_range(&ri), with_range(&kdv));
    let segv: Vec<f64> = regions.segment.iter().map(|&s| s as f64).collect();
    report.picture(
        (
            "real_intensity.png",
            &format!(
                "A real scan ({name}, {} points): raw intensity as a panorama.",
                rc.len()
            ),
        ),
        &rc,
        &ri,
        RenderOptions {
            colormap: Colormap::Gray,
            title: format!("{name}: raw intensity"),
            label: "intensity".into(),
            ..Default::default()
        },
    )?;
    let how = if calibrated {
        "self-calibrated from the scan itself (no targets came with it): Z(r) and g(θ) removed, k_d relative to one common scale"
    } else {
        "incidence removed, range not (too few surface patches to self-calibrate), so k_d still holds Z(r)"
    };
    report.picture(("real_kd.png", &format!("The same scan's k_d map, {how}; median {p50:.3}. Rank correlation with range: raw intensity {r_raw:.2}, k_d {r_kd:.2}. Grey: no k_d (grazing beam or no normal).")), &rc, &kdv, RenderOptions {
        range: Some((p05, p95)),
        title: format!("{name}: k_d ({})", if calibrated { "self-calibrated" } else { "Z_att = 1" }),
        label: "k_d (rel.)".into(),
        ..Default::default()
    })?;
    report.picture(("real_segments.png", "Its segments by region growing on k_d, with the default tolerance from the scan's own k_d noise."), &rc, &segv, RenderOptions {
        categorical: true,
        title: format!("{name}: {} segments by k_d", regions.count),
        ..Default::default()
    })?;
    rc.set_field(names::KD, FieldData::F32(map.kd));
    report.metric(
        "real",
        json!({"file": path.display().to_string(), "points": rc.len(), "with_kd": map.with_kd, "grazing": map.grazing,
               "kd_median": json_number(p50), "segments": regions.count, "calibrated": calibrated,
               "spearman_range_raw": json_number(r_raw), "spearman_range_kd": json_number(r_kd)}),
    );
    Ok(())
}

/// The colour range of before/after panoramas: ln of the value over its
/// median, a factor e² either way.
const RELATIVE_RANGE: (f64, f64) = (-2.0, 2.0);

/// Self-calibration of raw-intensity spinning frames, when at hand.
pub fn self_calibrated_frames(report: &mut Report, log: &mut Log) -> Result<()> {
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
        if let Some(path) = shared_file(report.shared_roots, file) {
            log.step(&format!(
                "self-calibration of the {name} frame (no targets)"
            ));
            let m = self_calibrated_panorama(report, &path, (key, raw_png), name)?;
            report.metric(&format!("{key}_self_calibration"), m);
        }
    }
    Ok(())
}

/// k_d and signal / (Z(r) · ring gain) per point under one calibration.
struct Corrected {
    cal: SelfCalibration,
    kd: Vec<f64>,
    range_only: Vec<f64>,
    range: Vec<f32>,
}

fn corrected(
    oc: &PointCloud,
    ring: Option<&[u32]>,
    raw: &[f64],
    per_ring: bool,
) -> Option<Corrected> {
    if raw.len() != oc.len() {
        return None;
    }
    let options = SelfCalOptions {
        per_ring,
        ..Default::default()
    };
    let (cal, g) = calibrate_scan(oc, ring, &options)?;
    let att = cal.attenuation();
    let gain = |i: usize| {
        ring.and_then(|r| r.get(i))
            .and_then(|&r| cal.ring_gain.get(r as usize))
            .copied()
            .unwrap_or(1.0)
    };
    let range_only: Vec<f64> = (0..oc.len())
        .map(|i| raw[i] / (att.evaluate(g.range[i] as f64) * gain(i)))
        .collect();
    let kd: Vec<f64> = (0..oc.len())
        .map(|i| range_only[i] / cal.angle_response(g.incidence_deg[i] as f64))
        .collect();
    Some(Corrected {
        cal,
        kd,
        range_only,
        range: g.range,
    })
}

/// The 0, 5, 95 and 100 % quantiles of the ring gains.
fn gain_quantiles(gains: &[f64]) -> [f64; 4] {
    let mut g = gains.to_vec();
    g.sort_by(f64::total_cmp);
    let q = |p: f64| {
        g.get(((g.len().max(1) - 1) as f64 * p).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    [q(0.0), q(0.05), q(0.95), q(1.0)]
}

/// One spinning frame self-calibrated without and with ring gains: its raw
/// intensity and k_d as panoramas, the stripes between beams (median
/// |Δ ln| of neighbouring beams on one surface) and, where the sensor
/// reports a calibrated `reflectivity`, the Spearman correlations with it.
fn self_calibrated_panorama(
    report: &mut Report,
    path: &Path,
    (key, raw_png): (&str, &str),
    name: &str,
) -> Result<Value> {
    let oc = crate::io::read(path, &crate::io::ReadOptions::default())?.cloud;
    let ring: Option<Vec<u32>> = oc.field(names::RING).map(|f| {
        (0..f.data.len())
            .map(|i| f.data.get_f64(i) as u32)
            .collect()
    });
    let raw = intensity_of(&oc, |_| Vec::new());
    let (Some(plain), Some(c)) = (
        corrected(&oc, ring.as_deref(), &raw, false),
        corrected(&oc, ring.as_deref(), &raw, true),
    ) else {
        return Ok(json!({"calibrated": false}));
    };
    let stripes = |v: &[f64]| {
        oc.grid
            .as_ref()
            .and_then(|g| crate::eval::stripe_contrast(g, v, &plain.range, 0.03))
            .map_or(Value::Null, json_number)
    };
    let [g0, g05, g95, g100] = gain_quantiles(&c.cal.ring_gain);
    let mut m = json!({
        "file": path.display().to_string(),
        "patches": c.cal.patches,
        "rings": c.cal.ring_gain.len(),
        "ring_gain_min": json_number(g0),
        "ring_gain_max": json_number(g100),
        "ring_gain_p05": json_number(g05),
        "ring_gain_p95": json_number(g95),
        "stripes_raw": stripes(&raw),
        "stripes_kd_without_ring_gains": stripes(&plain.kd),
        "stripes_kd": stripes(&c.kd),
    });
    let num = |key: &str| {
        m[key]
            .as_f64()
            .map_or("–".to_string(), |v| format!("{v:.3}"))
    };
    let mut caption = format!(
        "The same frame after self-calibration: Z(r), g(θ) and {} ring gains (5–95 % {g05:.2}–{g95:.2}) from the scene alone, on the same colour range as the raw frame. Stripes between neighbouring beams (median |Δ ln| on one surface): raw {}, k_d without ring gains {}, with them {}.",
        c.cal.ring_gain.len(),
        num("stripes_raw"),
        num("stripes_kd_without_ring_gains"),
        num("stripes_kd")
    );
    if oc.field("reflectivity").is_some() {
        caption += &spearman_with_reflectivity(&oc, &raw, &plain, &c, &mut m);
    }
    // Before and after on one colour range: each relative to its own median.
    let log_of = |v: &[f64]| {
        let m = percentile(v, 0.5).ln();
        v.iter().map(|x| x.ln() - m).collect::<Vec<f64>>()
    };
    report.picture((raw_png, &format!("A {name} frame's raw intensity (log, relative to its median), as a panorama of the scan grid: range, angle and beam-to-beam gain all in it.")), &oc, &log_of(&raw), RenderOptions {
        colormap: Colormap::Turbo,
        title: format!("{name}: log raw intensity (before)"),
        label: "ln (I / median)".into(),
        range: Some(RELATIVE_RANGE),
        width: 1600,
        ..Default::default()
    })?;
    report.picture(
        (&format!("{key}_kd.png"), &caption),
        &oc,
        &log_of(&c.kd),
        RenderOptions {
            colormap: Colormap::Turbo,
            title: format!("{name}: log k_d, self-calibrated (after)"),
            label: "ln (k_d / median)".into(),
            range: Some(RELATIVE_RANGE),
            width: 1600,
            ..Default::default()
        },
    )?;
    Ok(m)
}

/// Spearman correlations with the sensor's calibrated reflectivity, where
/// it reports one and albedo a k_d: added to `m`, returned as a caption.
fn spearman_with_reflectivity(
    oc: &PointCloud,
    raw: &[f64],
    plain: &Corrected,
    c: &Corrected,
    m: &mut Value,
) -> String {
    let refl = values(oc, "reflectivity");
    let sp = |v: &[f64]| {
        let (a, b): (Vec<f64>, Vec<f64>) = (0..v.len())
            .filter(|&i| refl[i] > 0.0 && c.kd[i].is_finite())
            .map(|i| (v[i], refl[i]))
            .unzip();
        spearman(&a, &b)
    };
    let (s_raw, s_kd, s_range, s_plain) = (sp(raw), sp(&c.kd), sp(&c.range_only), sp(&plain.kd));
    m["spearman_raw"] = json_number(s_raw);
    m["spearman_range_only"] = json_number(s_range);
    m["spearman_kd"] = json_number(s_kd);
    m["spearman_kd_without_ring_gains"] = json_number(s_plain);
    format!(" Spearman with the sensor's calibrated reflectivity: raw {s_raw:.3}, signal/Z(r) {s_range:.3}, k_d {s_kd:.3} (without ring gains {s_plain:.3}).")
}
