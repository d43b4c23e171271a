//! `albedo segment --method region` on a simulated scene: the merge by
//! fitted reflectance models (no material library), the segment table's
//! models, the best-segment IoU against a truth field, and clean failures.

use std::path::Path;

mod common;
use common::{albedo, ok};

/// The sculpture preset mapped with its true attenuation; returns the k_d cloud.
fn sculpture_kd(dir: &Path) -> String {
    let s = |p: &str| dir.join(p).display().to_string();
    ok(&["simulate", "--preset", "sculpture", &s("scene.ply")]);
    std::fs::write(
        dir.join("cal.toml"),
        "[attenuation]\nmodel = \"inverse-square\"\na = 40.0\nnear = 20.0\n",
    )
    .unwrap();
    ok(&[
        "reflectance",
        &s("scene.ply"),
        &s("kd.ply"),
        "--calibration",
        &s("cal.toml"),
    ]);
    s("kd.ply")
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&ok(args).stdout).expect("json")
}

#[test]
fn merging_by_fitted_models_reports_each_segments_model() {
    let d = tempfile::tempdir().unwrap();
    let kd = sculpture_kd(d.path());
    let s = |p: &str| d.path().join(p).display().to_string();
    let base = ["segment", &kd, &s("plain.ply"), "--method", "region"];
    let truth = ["--truth", "label", "--positive", "3", "--json"];
    let plain = json(&[&base[..], &truth[..]].concat());
    let merged_out = s("merged.ply");
    let mut merged_args = vec!["segment", &kd, &merged_out, "--method", "region"];
    merged_args.extend(truth);
    let table = s("segments.json");
    merged_args.extend(["--merge-by-model", "--segments", &table]);
    let merged = json(&merged_args);
    let count = |v: &serde_json::Value| v["segments"].as_u64().unwrap();
    eprintln!(
        "sculpture: {} segments, best IoU {:.3}; merged by model: {} merges, {} segments, best IoU {:.3}",
        count(&plain),
        plain["best_segment"]["iou"],
        merged["merged"],
        count(&merged),
        merged["best_segment"]["iou"]
    );
    let merges = merged["merged"].as_u64().unwrap();
    assert!(
        merges > 0 && count(&merged) + merges == count(&plain),
        "{merged}"
    );
    let iou = |v: &serde_json::Value| v["best_segment"]["iou"].as_f64().unwrap();
    assert!(iou(&plain) > 0.0 && iou(&plain) <= 1.0);
    assert!(
        iou(&merged) >= iou(&plain) - 1e-9,
        "merging only joins segments"
    );
    assert_eq!(
        plain["best_segment"]["positives"],
        merged["best_segment"]["positives"]
    );
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&table).unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len() as u64, count(&merged));
    let m = &rows[0]["model"];
    assert!(
        m["kd"].as_f64().unwrap() > 0.0 && m["kd_stderr"].as_f64().unwrap() > 0.0,
        "{m}"
    );
    assert!(
        m["rms"].as_f64().unwrap() >= 0.0 && m["samples"].as_u64().unwrap() > 0,
        "{m}"
    );
}

#[test]
fn merging_without_incidence_or_into_a_missing_folder_fails_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("kd.csv");
    std::fs::write(&input, "x,y,z,intensity,kd\n0,0,0,0.5,0.3\n1,0,0,0.5,0.3\n").unwrap();
    let out = d.path().join("out").join("s.ply");
    std::fs::create_dir(d.path().join("out")).unwrap();
    let i = input.to_str().unwrap();
    let o = albedo(&[
        "segment",
        i,
        out.to_str().unwrap(),
        "--method",
        "region",
        "--merge-by-model",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("incidence_deg") && err.contains("kd.csv"),
        "{err}"
    );
    let table = d.path().join("missing").join("t.csv");
    let o = albedo(&[
        "segment",
        i,
        out.to_str().unwrap(),
        "--method",
        "region",
        "--segments",
        table.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing"));
    assert_eq!(
        std::fs::read_dir(d.path().join("out")).unwrap().count(),
        0,
        "nothing written"
    );
}
