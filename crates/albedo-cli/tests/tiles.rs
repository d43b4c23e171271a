//! `albedo normals|reflectance --max-memory`: tiles with halos give the
//! normals and k_d of the in-memory run, in the input's order with all its
//! fields, and refuse what they cannot do with exit 2 and nothing written.

mod common;
use common::{albedo, ok, read_back as read, shared, stderr, tiled};

fn field(c: &albedo::PointCloud, name: &str) -> Vec<f64> {
    c.field(name).expect(name).data.to_f64_vec()
}

/// Share of points whose normal and incidence agree within 1e-4 (relative).
fn identical_share(a: &albedo::PointCloud, b: &albedo::PointCloud) -> f64 {
    share_of(a, b, &["nx", "ny", "nz", "incidence_deg"])
}

/// Share of points whose `fields` all agree within 1e-4 (relative).
fn share_of(a: &albedo::PointCloud, b: &albedo::PointCloud, fields: &[&str]) -> f64 {
    let same =
        |u: f64, v: f64| (u.is_nan() && v.is_nan()) || (u - v).abs() <= 1e-4 * u.abs().max(1e-3);
    let cols: Vec<(Vec<f64>, Vec<f64>)> =
        fields.iter().map(|f| (field(a, f), field(b, f))).collect();
    let n = a.len();
    let agree = (0..n)
        .filter(|&i| cols.iter().all(|(u, v)| same(u[i], v[i])))
        .count();
    agree as f64 / n as f64
}

/// `command` on the pump room in memory and in tiles of 40,000 points:
/// both outputs (same order, same fields) and the number of tiles.
fn pump_in_memory_and_tiled(
    command: &str,
    dir: &std::path::Path,
) -> Option<(albedo::PointCloud, albedo::PointCloud, u64)> {
    let pump = shared("e57_pumpA/pumpAVisualReferenceImage.e57")?;
    let (mem, tile) = (dir.join("mem.laz"), dir.join("tiles.laz"));
    let p = pump.to_str().unwrap();
    ok(&[command, p, mem.to_str().unwrap()]);
    let args = [
        command,
        p,
        tile.to_str().unwrap(),
        "--max-memory",
        "1GiB",
        "--json",
    ];
    let o = tiled(&args, "40000");
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let tiles = report["tiles"].as_u64().unwrap();
    assert!(tiles >= 4, "{report}");
    let (a, b) = (read(&mem), read(&tile));
    assert_eq!(a.x, b.x, "point order kept");
    let names =
        |c: &albedo::PointCloud| c.fields.iter().map(|f| f.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "every field kept, in the same order");
    Some((a, b, tiles))
}

#[test]
fn tiled_normals_equal_the_in_memory_run() {
    let dir = tempfile::tempdir().unwrap();
    let Some((a, b, tiles)) = pump_in_memory_and_tiled("normals", dir.path()) else {
        return;
    };
    let share = identical_share(&a, &b);
    eprintln!(
        "pump room, {tiles} tiles: normals identical on {:.4} % of points",
        100.0 * share
    );
    assert!(share >= 0.999, "{share}");
}

#[test]
fn tiled_airborne_normals_follow_a_given_trajectory() {
    let Some(autzen) = shared("las_als/autzen_trim.laz") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let track = dir.path().join("track.csv");
    let (mem, tile) = (dir.path().join("mem.laz"), dir.path().join("tiles.laz"));
    let a = autzen.to_str().unwrap();
    let t = track.to_str().unwrap();
    ok(&["normals", a, mem.to_str().unwrap(), "--write-trajectory", t]);
    ok(&["normals", a, mem.to_str().unwrap(), "--trajectory", t]);
    tiled(
        &[
            "normals",
            a,
            tile.to_str().unwrap(),
            "--trajectory",
            t,
            "--max-memory",
            "1GiB",
        ],
        "30000",
    );
    let share = identical_share(&read(&mem), &read(&tile));
    eprintln!(
        "autzen_trim, tiles of 30,000: normals identical on {:.4} % of points",
        100.0 * share
    );
    assert!(share >= 0.999, "{share}");
}

#[test]
fn tiled_kd_equals_the_in_memory_kd() {
    let dir = tempfile::tempdir().unwrap();
    let Some((a, b, tiles)) = pump_in_memory_and_tiled("reflectance", dir.path()) else {
        return;
    };
    let share = share_of(&a, &b, &["kd", "kd_stderr", "ks"]);
    eprintln!(
        "pump room, {tiles} tiles: kd, kd_stderr, ks identical on {:.4} % of points",
        100.0 * share
    );
    assert!(share >= 0.999, "{share}");
}

/// Median |Δ ln kd| between two clouds of the same points, in order.
fn median_log_difference(a: &albedo::PointCloud, b: &albedo::PointCloud) -> f64 {
    let (u, v) = (field(a, "kd"), field(b, "kd"));
    let mut d: Vec<f64> = u
        .iter()
        .zip(&v)
        .filter(|(x, y)| **x > 0.0 && **y > 0.0)
        .map(|(x, y)| (x.ln() - y.ln()).abs())
        .collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

#[test]
fn a_self_calibration_in_tiles_pools_every_tiles_patches() {
    let Some(pump) = shared("e57_pumpA/pumpAVisualReferenceImage.e57") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (mem, tile) = (dir.path().join("mem.laz"), dir.path().join("tiles.laz"));
    let p = pump.to_str().unwrap();
    ok(&["reflectance", p, mem.to_str().unwrap(), "--self-calibrate"]);
    let args = [
        "reflectance",
        p,
        tile.to_str().unwrap(),
        "--self-calibrate",
        "--max-memory",
        "1GiB",
        "--json",
    ];
    let o = tiled(&args, "40000");
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(report["tiles"].as_u64().unwrap() >= 4, "{report}");
    assert_eq!(report["self_calibrated"], true, "{report}");
    assert!(
        stderr(&o).contains("self-calibrated over"),
        "{}",
        stderr(&o)
    );
    assert!(dir.path().join("tiles_calibration.toml").is_file());
    let (a, b) = (read(&mem), read(&tile));
    assert_eq!(a.x, b.x, "point order kept");
    // Patches are cut at the tiles' edges, so the response is close to the
    // in-memory one, not identical.
    let d = median_log_difference(&a, &b);
    eprintln!("pump room self-calibrated in tiles: median |Δ ln kd| against in memory {d:.4}");
    assert!(d < 0.02, "{d}");
}

#[test]
fn what_tiles_cannot_do_is_refused_and_nothing_is_written() {
    let Some(autzen) = shared("las_als/autzen_trim.laz") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let a = autzen.to_str().unwrap();
    for (out, extra, says) in [
        ("o.laz", vec!["--max-memory", "10MiB"], "at least"),
        ("o.ply", vec!["--max-memory", "1GiB"], "LAS or LAZ"),
        ("o.laz", vec!["--max-memory", "lots"], "not a size"),
        ("o.laz", vec!["--max-memory", "1GiB"], "origin"),
    ] {
        let path = dir.path().join(out);
        let mut args = vec!["normals", a, path.to_str().unwrap()];
        args.extend(extra);
        let o = albedo(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
        assert!(!path.exists(), "{args:?} wrote {out}");
        let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert!(leftovers.is_empty(), "{args:?} left files behind");
    }
}
