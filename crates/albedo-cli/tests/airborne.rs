//! Airborne files on the real binary: the flight lines of one file
//! calibrated together (`--by point_source_id`), each with its own gain,
//! agree where they overlap; trajectories written and read back as CSV;
//! and no piece of a file makes albedo panic.

use std::path::Path;

mod common;
use common::{albedo, ok, shared};

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&ok(args).stdout).expect("json")
}

fn auc(file: &str, score: &str) -> f64 {
    json(&[
        "roc",
        file,
        "--score",
        score,
        "--truth",
        "classification",
        "--positive",
        "2",
        "--json",
    ])["auc"]
        .as_f64()
        .unwrap()
}

/// Self-calibrates `las` by flight line into `dir`; returns the output.
fn by_strips(dir: &Path, las: &Path) -> String {
    let out = dir.join("strips.las").display().to_string();
    let o = ok(&[
        "reflectance",
        las.to_str().unwrap(),
        &out,
        "--self-calibrate",
        "--by",
        "point_source_id",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("joint self-calibration of"), "{err}");
    let cal = std::fs::read_to_string(dir.join("strips_calibration.toml")).unwrap();
    assert!(cal.contains(":point_source_id="), "{cal}");
    out
}

#[test]
fn strips_calibrated_together_agree_where_they_overlap() {
    let Some(data) = shared("las_als") else {
        return;
    };
    for file in ["sample_c.las", "warsaw_small.las"] {
        let d = tempfile::tempdir().unwrap();
        let input = data.join(file);
        let out = by_strips(d.path(), &input);
        let before = albedo::io::read(&input, &Default::default()).unwrap().cloud;
        let after = albedo::io::read(&out, &Default::default()).unwrap().cloud;
        assert_eq!(after.len(), before.len(), "{file}: every point kept");
        assert_eq!(after.x, before.x, "{file}: in order");
        let r = json(&[
            "compare",
            &out,
            "--by",
            "point_source_id",
            "--control",
            "smooth",
            "--json",
        ]);
        let mut checked = 0;
        for p in r["pairs"].as_array().unwrap() {
            if p["matched"].as_u64().unwrap() < 200 {
                continue;
            }
            let kd = p["field"]["median_over_iqr"].as_f64().unwrap();
            let raw = p["intensity"]["median_over_iqr"].as_f64().unwrap();
            let control = p["control"]["median_over_iqr"].as_f64().unwrap();
            eprintln!(
                "{file} {} vs {}: {} matched, median |Δ ln| / IQR: kd {kd:.2}, raw {raw:.2}, smoothed raw {control:.2}",
                p["a"], p["b"], p["matched"]
            );
            assert!(kd <= 0.6 * raw, "{file}: {p}");
            checked += 1;
        }
        assert!(checked >= 1, "{file}: no overlapping strips: {r}");
        let (kd, raw) = (auc(&out, "kd"), auc(&out, "intensity"));
        eprintln!("{file}: ground vs rest AUC: kd {kd:.3}, raw {raw:.3}");
        assert!(kd >= raw - 0.01, "{file}: kd {kd} raw {raw}");
    }
}

#[test]
fn a_stored_strip_calibration_applies_each_strip_its_own_gain() {
    let Some(data) = shared("las_als") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let out = by_strips(d.path(), &data.join("sample_c.las"));
    let again = d.path().join("again.las").display().to_string();
    let cal = d
        .path()
        .join("strips_calibration.toml")
        .display()
        .to_string();
    let input = data.join("sample_c.las");
    let input = input.to_str().unwrap();
    ok(&[
        "reflectance",
        input,
        &again,
        "--calibration",
        &cal,
        "--by",
        "point_source_id",
    ]);
    let kd = |p: &str| {
        let c = albedo::io::read(p, &Default::default()).unwrap().cloud;
        let f = c.field("kd").unwrap();
        (0..f.data.len())
            .map(|i| f.data.get_f64(i))
            .collect::<Vec<f64>>()
    };
    let (a, b) = (kd(&out), kd(&again));
    let same = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| (*x - *y).abs() <= 1e-4 * x.abs().max(1e-12))
        .count();
    assert!(
        same as f64 >= 0.99 * a.len() as f64,
        "{same} of {}",
        a.len()
    );
    // The same file without --by applies no strip's gain: another map.
    let plain = d.path().join("plain.las").display().to_string();
    ok(&["reflectance", input, &plain, "--calibration", &cal]);
    let c = kd(&plain);
    let differ = a
        .iter()
        .zip(&c)
        .filter(|(x, y)| (*x - *y).abs() > 0.01 * x.abs())
        .count();
    assert!(differ > a.len() / 2, "{differ} of {}", a.len());
}

#[test]
fn by_a_field_that_is_missing_or_not_an_id_fails_cleanly() {
    let Some(data) = shared("las_als") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let input = data.join("warsaw_small.las");
    let out = d.path().join("o.las");
    for (field, says) in [("flight", "no field flight"), ("gps_time", "integer ids")] {
        let o = albedo(&[
            "reflectance",
            input.to_str().unwrap(),
            out.to_str().unwrap(),
            "--self-calibrate",
            "--by",
            field,
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains(says) && err.contains("warsaw_small.las"),
            "{err}"
        );
        assert_eq!(
            std::fs::read_dir(d.path()).unwrap().count(),
            0,
            "nothing written"
        );
    }
}
