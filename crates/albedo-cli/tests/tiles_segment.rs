//! `albedo segment --max-memory`: the neighbour graph found in tiles with
//! halos grows the in-memory run's segments, point for point, in the
//! input's order with all its fields; what it cannot do is refused with
//! exit 2 and nothing written.

mod common;
use common::{albedo, ok, read_back as read, shared, stderr, tiled};
use std::path::{Path, PathBuf};

/// The pump room's k_d map as LAZ (in memory), in `dir`.
fn pump_kd(dir: &Path) -> Option<PathBuf> {
    let pump = shared("e57_pumpA/pumpAVisualReferenceImage.e57")?;
    let kd = dir.join("kd.laz");
    ok(&[
        "reflectance",
        pump.to_str().unwrap(),
        kd.to_str().unwrap(),
        "--self-calibrate",
    ]);
    Some(kd)
}

fn json(o: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).expect("--json")
}

/// `segment` in memory and in tiles of 40,000 points with `extra`: the
/// outputs are the same points in the same order with the same fields, the
/// same `segment` everywhere, the same table and the same counts.
fn same_in_tiles(dir: &Path, kd: &Path, extra: &[&str]) -> serde_json::Value {
    let (mem, tile) = (dir.join("mem.laz"), dir.join("tiles.laz"));
    let (mem_t, tile_t) = (dir.join("mem.csv"), dir.join("tiles.csv"));
    let run = |out: &Path, table: &Path, budget: bool| {
        let mut args = vec![
            "segment",
            kd.to_str().unwrap(),
            out.to_str().unwrap(),
            "--segments",
            table.to_str().unwrap(),
            "--json",
        ];
        args.extend(extra);
        if budget {
            args.extend(["--max-memory", "1GiB"]);
            tiled(&args, "40000")
        } else {
            ok(&args)
        }
    };
    let a = json(&run(&mem, &mem_t, false));
    let b = json(&run(&tile, &tile_t, true));
    let region = extra.contains(&"region");
    if region {
        assert!(b["tiles"].as_u64().unwrap() >= 4, "{b}");
        // A neighbourhood past the halo is one that might have missed a
        // nearer point beyond it (a tile with more than 1 in 10⁴ is redone).
        let past = b["points_past_halo"].as_u64().unwrap();
        assert!(past * 10_000 <= b["points"].as_u64().unwrap(), "{b}");
    }
    for key in [
        "merged",
        "points",
        "segments",
        "unassigned",
        "attached",
        "tolerance",
        "inside",
        "lo",
        "hi",
    ] {
        assert_eq!(a[key], b[key], "{key}: {a} vs {b}");
    }
    let (u, v) = (read(&mem), read(&tile));
    assert_eq!(u.x, v.x, "point order kept");
    let names = |c: &albedo::PointCloud| c.field_names().join(",");
    assert_eq!(names(&u), names(&v), "every field kept, in the same order");
    let seg = |c: &albedo::PointCloud| c.field("segment").unwrap().data.to_f64_vec();
    let (s, t) = (seg(&u), seg(&v));
    let differ = s.iter().zip(&t).filter(|(p, q)| p != q).count();
    assert_eq!(
        differ,
        0,
        "{differ} of {} points in another segment",
        s.len()
    );
    if region {
        let table = |p: &Path| std::fs::read_to_string(p).unwrap();
        assert_eq!(table(&mem_t), table(&tile_t), "the segment table");
    }
    eprintln!(
        "{extra:?}: {} segments, the same in {} tiles",
        b["segments"], b["tiles"]
    );
    b
}

#[test]
fn region_growing_in_tiles_grows_the_in_memory_segments() {
    let dir = tempfile::tempdir().unwrap();
    let Some(kd) = pump_kd(dir.path()) else {
        return;
    };
    let b = same_in_tiles(dir.path(), &kd, &["--method", "region", "--no-merge"]);
    assert!(b["segments"].as_u64().unwrap() > 50, "{b}");
    same_in_tiles(
        dir.path(),
        &kd,
        &[
            "--method",
            "region",
            "--normal-angle",
            "30",
            "--k",
            "6",
            "--no-merge",
        ],
    );
    // The default merges by model where the k_d map's incidence is there.
    let merged = same_in_tiles(dir.path(), &kd, &["--method", "region"]);
    assert!(merged["merged"].as_u64().unwrap() > 0, "{merged}");
    same_in_tiles(
        dir.path(),
        &kd,
        &["--method", "threshold", "--lo", "0.2", "--hi", "0.5"],
    );
}

#[test]
fn what_a_tiled_segment_run_cannot_do_is_refused_and_nothing_is_written() {
    let Some(pump) = shared("e57_pumpA/pumpAVisualReferenceImage.e57") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let kd = dir.path().join("kd.laz");
    // A LAZ with a grid (from the E57) and k_d, but no kd_stderr needed.
    ok(&["reflectance", pump.to_str().unwrap(), kd.to_str().unwrap()]);
    let out = dir.path().join("o.laz");
    let (k, o) = (kd.to_str().unwrap(), out.to_str().unwrap());
    for (extra, says) in [
        (vec!["--method", "materials"], "materials"),
        (vec!["--method", "region", "--neighbours", "grid"], "grid"),
        (
            vec!["--method", "region", "--max-memory", "100MiB"],
            "at least",
        ),
    ] {
        let mut args = vec!["segment", k, o];
        args.extend(&extra);
        if !extra.contains(&"--max-memory") {
            args.extend(["--max-memory", "1GiB"]);
        }
        let r = albedo(&args);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {}", stderr(&r));
        assert!(stderr(&r).contains(says), "{args:?}: {}", stderr(&r));
        assert!(!out.exists(), "{args:?} wrote its output");
    }
    // A cloud without kd: named, exit 2, nothing left beside the output.
    let pump_laz = dir.path().join("pump.laz");
    ok(&[
        "convert",
        pump.to_str().unwrap(),
        pump_laz.to_str().unwrap(),
    ]);
    let r = albedo(&[
        "segment",
        pump_laz.to_str().unwrap(),
        o,
        "--method",
        "region",
        "--max-memory",
        "1GiB",
    ]);
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    assert!(
        stderr(&r).contains("pump.laz") && stderr(&r).contains("no kd"),
        "{}",
        stderr(&r)
    );
    let left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        left.iter().all(|n| n == "kd.laz" || n == "pump.laz"),
        "{left:?}"
    );
}
