//! `albedo compare`: the same simulated scene scanned from two positions,
//! mapped with the true calibration, agrees better in k_d than in raw
//! intensity; the JSON keys; groups inside one file; clean failures.

use std::path::Path;
use std::process::{Command, Output};

fn albedo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_albedo"))
        .args(args)
        .output()
        .expect("run albedo")
}

fn ok(args: &[&str]) -> Output {
    let o = albedo(args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The sculpture preset from its own position and from a second one, each
/// mapped with the simulator's attenuation; returns the two k_d clouds.
fn two_positions(dir: &Path) -> (String, String) {
    let s = |p: &str| dir.join(p).display().to_string();
    ok(&[
        "simulate",
        "--preset",
        "sculpture",
        &s("s1.ply"),
        "--write-scene",
        &s("scene.toml"),
    ]);
    let scene = std::fs::read_to_string(dir.join("scene.toml")).unwrap();
    let mut lines: Vec<String> = scene.lines().map(String::from).collect();
    let pos = lines
        .iter()
        .position(|l| l.starts_with("position"))
        .unwrap();
    lines[pos] = "position = [4.0, -4.0, 1.6]".into();
    let rot = lines
        .iter()
        .position(|l| l.starts_with("rotation_deg"))
        .unwrap();
    lines[rot] = "rotation_deg = [0.0, 0.0, 45.0]".into();
    std::fs::write(dir.join("scene2.toml"), lines.join("\n")).unwrap();
    ok(&["simulate", &s("scene2.toml"), &s("s2.ply"), "--seed", "2"]);
    std::fs::write(
        dir.join("cal.toml"),
        "[attenuation]\nmodel = \"inverse-square\"\na = 40.0\nnear = 20.0\n",
    )
    .unwrap();
    for n in ["s1", "s2"] {
        ok(&[
            "reflectance",
            &s(&format!("{n}.ply")),
            &s(&format!("{n}_kd.ply")),
            "--calibration",
            &s("cal.toml"),
            "--k-normals",
            "20",
        ]);
    }
    (s("s1_kd.ply"), s("s2_kd.ply"))
}

#[test]
fn two_positions_agree_better_in_kd_than_in_raw_intensity() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = two_positions(d.path());
    let plot = d.path().join("ba.png");
    let o = ok(&[
        "compare",
        &a,
        &b,
        "--control",
        "smooth",
        "--plot",
        plot.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["field"], "kd");
    assert_eq!(v["control"], "smooth:20");
    let p = &v["pairs"][0];
    for key in [
        "a",
        "b",
        "matched",
        "radius",
        "normals_checked",
        "field",
        "intensity",
        "control",
        "group_field",
        "groups",
    ] {
        assert!(p.get(key).is_some(), "no key {key}: {p}");
    }
    for key in [
        "pairs",
        "median_abs_log_diff",
        "p90_abs_log_diff",
        "median_log_diff",
        "iqr_log",
        "median_over_iqr",
    ] {
        assert!(p["field"].get(key).is_some(), "no field.{key}: {p}");
    }
    assert!(p["matched"].as_u64().unwrap() > 10_000, "{p}");
    assert_eq!(p["normals_checked"], true);
    assert_eq!(p["group_field"], "label");
    let kd = p["field"]["median_abs_log_diff"].as_f64().unwrap();
    let raw = p["intensity"]["median_abs_log_diff"].as_f64().unwrap();
    let smooth = p["control"]["median_abs_log_diff"].as_f64().unwrap();
    eprintln!("two positions, true calibration: median |Δ ln| k_d {kd:.3}, raw {raw:.3}, smoothed {smooth:.3}");
    assert!(
        kd < 0.8 * raw && kd < 0.8 * smooth,
        "k_d {kd}, raw {raw}, smoothed {smooth}"
    );
    assert!(std::fs::metadata(&plot).unwrap().len() > 10_000);
    // Text output names both and the raw line.
    let o = ok(&["compare", &a, &b]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("s1_kd vs s2_kd") && text.contains("raw intensity"),
        "{text}"
    );
}

#[test]
fn groups_inside_one_file_and_clean_failures() {
    let d = tempfile::tempdir().unwrap();
    // Two interleaved "strips" of one plane, told apart by a field.
    let mut text = String::from("x,y,z,intensity,kd,strip\n");
    for i in 0..40 {
        for j in 0..40 {
            let strip = (i + j) % 2;
            let kd = if strip == 0 { 0.3 } else { 0.33 };
            text += &format!(
                "{},{},0,{},{kd},{strip}\n",
                i as f64 * 0.05,
                j as f64 * 0.05,
                0.2 + 0.1 * strip as f64
            );
        }
    }
    let f = d.path().join("strips.csv");
    std::fs::write(&f, text).unwrap();
    let f = f.to_str().unwrap();
    let o = ok(&["compare", f, "--by", "strip", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["pairs"].as_array().unwrap().len(), 1);
    assert_eq!(v["pairs"][0]["a"], "strips:strip=0");
    let kd = v["pairs"][0]["field"]["median_abs_log_diff"]
        .as_f64()
        .unwrap();
    assert!((kd - (0.33f64 / 0.3).ln()).abs() < 1e-4, "{v}");
    for (args, says) in [
        (vec!["compare", f], "two clouds"),
        (vec!["compare", f, "--by", "nope"], "no field 'nope'"),
        (vec!["compare", f, f, "--field", "ks"], "no field 'ks'"),
        (
            vec!["compare", f, "--by", "strip", "--control", "blur"],
            "smooth",
        ),
    ] {
        let o = albedo(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}
