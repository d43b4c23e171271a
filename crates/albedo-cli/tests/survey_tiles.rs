//! `albedo reflectance tiles/*.laz --out-dir D`: LAS/LAZ tiles of one
//! survey are read as one cloud, with halos from the neighbouring files,
//! so their k_d is the k_d of the whole survey mapped at once; mapped
//! alone (`--no-halos`) they are not, which shows the test can fail.

mod common;
use common::{albedo, ok, read_back as read, shared, stderr};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Writes `source` as one LAZ (`whole.laz`) and as four LAZ tiles cut at
/// the median x and y (`tiles/a.laz` …), each in the source's order.
fn cut_into_tiles(source: &Path, dir: &Path) -> (PathBuf, Vec<PathBuf>) {
    let whole = dir.join("whole.laz");
    albedo::io::write(&whole, &read(source), &Default::default()).unwrap();
    // Cut what the LAZ holds (coordinates on its millimetre grid).
    let cloud = read(&whole);
    let median = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        s[s.len() / 2]
    };
    let (mx, my) = (median(&cloud.x), median(&cloud.y));
    std::fs::create_dir(dir.join("tiles")).unwrap();
    let tiles = ["a", "b", "c", "d"]
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let idx: Vec<usize> = (0..cloud.len())
                .filter(|&i| (cloud.x[i] >= mx) == (k % 2 == 1) && (cloud.y[i] >= my) == (k >= 2))
                .collect();
            let path = dir.join("tiles").join(format!("{name}.laz"));
            albedo::io::write(&path, &cloud.select(&idx), &Default::default()).unwrap();
            path
        })
        .collect();
    (whole, tiles)
}

/// Share of the tiles' points whose kd equals (relative 1e-4) the kd of
/// the same point (by its coordinates) in `whole`.
fn identical_to_whole(whole: &albedo::PointCloud, outputs: &[PathBuf]) -> f64 {
    let key = |c: &albedo::PointCloud, i: usize| {
        [c.x[i], c.y[i], c.z[i]].map(|v| (v * 1000.0).round() as i64)
    };
    let at: HashMap<[i64; 3], usize> = (0..whole.len()).map(|i| (key(whole, i), i)).collect();
    let kd_whole = whole.field("kd").unwrap().data.to_f64_vec();
    let (mut same, mut total) = (0usize, 0usize);
    for out in outputs {
        let c = read(out);
        let kd = c.field("kd").unwrap().data.to_f64_vec();
        for (i, v) in kd.iter().enumerate() {
            let w = kd_whole[at[&key(&c, i)]];
            total += 1;
            same += usize::from(
                (v.is_nan() && w.is_nan()) || (v - w).abs() <= 1e-4 * w.abs().max(1e-3),
            );
        }
    }
    same as f64 / total as f64
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Maps `source` whole and as four tiles (with halos, in tiles of at most
/// `tile_points`, and alone): the shares identical to the whole.
fn whole_against_tiles(source: &Path, tile_points: &str) -> (f64, f64) {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let (whole, tiles) = cut_into_tiles(source, dir);
    ok(&["reflectance", s(&whole), s(&dir.join("whole_kd.laz"))]);
    let whole_kd = read(&dir.join("whole_kd.laz"));
    for out in ["halos", "alone"] {
        std::fs::create_dir(dir.join(out)).unwrap();
    }
    let (halos_dir, alone_dir) = (dir.join("halos"), dir.join("alone"));
    let mut args: Vec<&str> = vec!["reflectance"];
    args.extend(tiles.iter().map(|t| s(t)));
    args.extend(["--out-dir", s(&halos_dir), "--json"]);
    let o = Command::new(env!("CARGO_BIN_EXE_albedo"))
        .args(&args)
        .env("ALBEDO_TILE_POINTS", tile_points)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("tiles of one survey"), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let inputs = report["inputs"].as_array().unwrap();
    assert_eq!(inputs.len(), 4, "{report}");
    assert!(inputs[0]["tiles"].as_u64().unwrap() >= 4, "{report}");
    let outputs = |sub: &str| -> Vec<PathBuf> {
        ["a", "b", "c", "d"]
            .iter()
            .map(|n| dir.join(sub).join(format!("{n}.laz")))
            .collect()
    };
    for (tile, out) in tiles.iter().zip(outputs("halos")) {
        let (a, b) = (read(tile), read(&out));
        assert_eq!(a.x, b.x, "{}: the input's order kept", out.display());
        for f in &a.fields {
            assert!(b.field(&f.name).is_some(), "{} kept", f.name);
        }
    }
    args.truncate(args.len() - 3);
    args.extend(["--out-dir", s(&alone_dir), "--no-halos"]);
    ok(&args);
    (
        identical_to_whole(&whole_kd, &outputs("halos")),
        identical_to_whole(&whole_kd, &outputs("alone")),
    )
}

#[test]
fn tiles_of_a_simulated_survey_map_as_the_whole_does() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("scene.ply");
    ok(&["simulate", "--preset", "sculpture", s(&scene)]);
    let (halos, alone) = whole_against_tiles(&scene, "20000");
    eprintln!(
        "sculpture scene in four files: kd identical to the whole's on {:.4} % with halos, {:.4} % mapped alone",
        100.0 * halos,
        100.0 * alone
    );
    assert!(halos >= 0.9999, "{halos}");
    assert!(
        alone < 0.99,
        "mapped alone, the tiles' edges should differ: {alone}"
    );
}

#[test]
fn tiles_of_a_real_scan_map_as_the_whole_does() {
    let Some(pump) = shared("e57_pumpA/pumpAVisualReferenceImage.e57") else {
        return;
    };
    let (halos, alone) = whole_against_tiles(&pump, "40000");
    eprintln!(
        "pump room in four files: kd identical to the whole's on {:.4} % with halos, {:.4} % mapped alone",
        100.0 * halos,
        100.0 * alone
    );
    assert!(halos >= 0.999, "{halos}");
    assert!(alone < halos, "{alone}");
}

#[test]
fn a_missing_tile_is_refused_and_nothing_is_written() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let scene = dir.join("scene.ply");
    ok(&["simulate", "--preset", "sculpture", s(&scene)]);
    let (_, tiles) = cut_into_tiles(&scene, dir);
    std::fs::create_dir(dir.join("out")).unwrap();
    let (missing, out) = (dir.join("tiles/e.laz"), dir.join("out"));
    let mut args: Vec<&str> = vec!["reflectance"];
    args.extend(tiles.iter().map(|t| s(t)));
    args.extend([s(&missing), "--out-dir", s(&out)]);
    let o = albedo(&args);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("e.laz"), "{}", stderr(&o));
    assert_eq!(std::fs::read_dir(dir.join("out")).unwrap().count(), 0);
}

#[test]
fn tiles_of_a_survey_self_calibrate_together() {
    let Some(pump) = shared("e57_pumpA/pumpAVisualReferenceImage.e57") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let (_, tiles) = cut_into_tiles(&pump, dir);
    let out = dir.join("out");
    std::fs::create_dir(&out).unwrap();
    let mut args: Vec<&str> = vec!["reflectance"];
    args.extend(tiles.iter().map(|t| s(t)));
    args.extend(["--out-dir", s(&out), "--self-calibrate", "--json"]);
    let o = Command::new(env!("CARGO_BIN_EXE_albedo"))
        .args(&args)
        .env("ALBEDO_TILE_POINTS", "40000")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["joint"], true, "{report}");
    assert_eq!(report["calibrations"].as_array().unwrap().len(), 1);
    assert!(out.join("calibration.toml").is_file());
    for input in report["inputs"].as_array().unwrap() {
        assert_eq!(input["self_calibrated"], true, "{input}");
        assert!(input["with_kd"].as_u64().unwrap() > 0, "{input}");
    }
}
