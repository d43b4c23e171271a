//! `albedo segment --method region` on a simulated scene: the merge by
//! fitted reflectance models (no material library), the segment table's
//! models, the best-segment IoU against a truth field, and clean failures.

use std::path::Path;

mod common;
use common::{albedo, field_of, ok};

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
    let base = [
        "segment",
        &kd,
        &s("plain.ply"),
        "--method",
        "region",
        "--no-merge",
    ];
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
    // The merge is the default where the input has incidence_deg (every
    // k_d map does): the same segments as with the flag; `merged` is in the
    // JSON only where the merge ran.
    assert!(plain.get("merged").is_none(), "{plain}");
    let default_out = s("default.ply");
    let default = json(
        &[
            &["segment", &kd, &default_out, "--method", "region"][..],
            &truth[..],
        ]
        .concat(),
    );
    assert_eq!(default["merged"], merged["merged"]);
    assert_eq!(
        std::fs::read(&default_out).unwrap(),
        std::fs::read(&merged_out).unwrap()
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
    // Without the flag, a k_d field from elsewhere still segments: the
    // grown regions, with a note that they were not merged.
    let grown = d.path().join("grown.ply");
    let o = albedo(&["segment", i, grown.to_str().unwrap(), "--method", "region"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("not merged") && grown.exists(), "{err}");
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

/// Issue 15's bad inputs: no kd field, one point, a segment table that
/// cannot be written (a folder in its place), and a grid graph asked of a
/// cloud with no grid: exit 2, the file named, nothing written.
#[test]
fn no_kd_one_point_and_an_unwritable_table_fail_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let no_kd = write("no_kd.csv", "x,y,z,intensity\n0,0,0,0.5\n1,0,0,0.4\n");
    let one = write("one.csv", "x,y,z,intensity,kd\n0,0,0,0.5,0.3\n");
    let three = write(
        "three.csv",
        "x,y,z,intensity,kd\n0,0,0,0.5,0.3\n1,0,0,0.5,0.3\n0,1,0,0.5,0.3\n",
    );
    let out_dir = d.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    let a_folder = out_dir.join("table.csv");
    std::fs::create_dir(&a_folder).unwrap();
    let out = out_dir.join("s.ply").display().to_string();
    let region = |input: &str, extra: &[&str]| {
        let o = albedo(&[&["segment", input, &out, "--method", "region"][..], extra].concat());
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (code, err) = region(&no_kd, &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("no_kd.csv") && err.contains("no kd field"),
        "{err}"
    );
    let (code, err) = region(&one, &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("one.csv") && err.contains("only one point"),
        "{err}"
    );
    let (code, err) = region(&three, &["--neighbours", "grid"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("three.csv") && err.contains("no row × column grid"),
        "{err}"
    );
    // A grid whose header dimensions dwarf its points: refused, not a
    // table of 10^19 cells.
    let sparse = write(
        "sparse.ply",
        "ply\nformat ascii 1.0\ncomment albedo_grid 4000000000 4000000000\nelement vertex 3\n\
         property float x\nproperty float y\nproperty float z\nproperty float intensity\n\
         property float kd\nproperty uint row\nproperty uint column\nend_header\n\
         1 0 0 0.5 0.3 0 0\n1 0.01 0 0.5 0.3 0 1\n1 0 0.01 0.5 0.3 1 0\n",
    );
    let (code, err) = region(&sparse, &["--neighbours", "grid"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("sparse.ply") && err.contains("too sparse"),
        "{err}"
    );
    let o = albedo(&[
        "normals",
        &sparse,
        &out,
        "--neighbours",
        "grid",
        "--origin",
        "0,0,0",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("too sparse"), "{err}");
    let table = a_folder.display().to_string();
    let (code, err) = region(&three, &["--segments", &table]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("table.csv") && err.contains("it is a folder"),
        "{err}"
    );
    let left: Vec<_> = std::fs::read_dir(&out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        left,
        vec![std::ffi::OsString::from("table.csv")],
        "nothing written"
    );
}

/// Median of |k_d / k_d,true − 1| over the bronze (label 3) seen at
/// incidence in [lo, hi) degrees.
fn bronze_kd_error(kd_file: &str, (lo, hi): (f64, f64)) -> f64 {
    let (kd, truth, label, inc) = (
        field_of(kd_file, "kd"),
        field_of(kd_file, "kd_true"),
        field_of(kd_file, "label"),
        field_of(kd_file, "incidence_deg"),
    );
    let mut e: Vec<f64> = (0..kd.len())
        .filter(|&i| label[i] == 3.0 && kd[i].is_finite() && inc[i] >= lo && inc[i] < hi)
        .map(|i| (kd[i] / truth[i] - 1.0).abs())
        .collect();
    assert!(e.len() > 100, "{} bronze points at {lo}–{hi}°", e.len());
    e.sort_by(f64::total_cmp);
    e[e.len() / 2]
}

#[test]
fn the_scene_s_own_curves_take_the_lobe_out_of_a_glossy_statue() {
    // A glossy bronze (k_d 0.30, k_s 0.45, n = 35) on a stone plinth of
    // k_d 0.36: the default map (n = 20, k_s only where twenty points span
    // the angles) leaves the highlight in k_d; --model auto fits the
    // statue's own curve from its segments and inverts under it.
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/scenes/statue.toml"
    );
    ok(&["simulate", scene, &s("statue.ply")]);
    let cal = s("statue.true_calibration.toml");
    let map = |model: &str, out: &str| {
        let args = ["reflectance", &s("statue.ply"), &s(out)];
        ok(&[&args[..], &["--calibration", &cal, "--model", model]].concat());
        s(out)
    };
    let (default, auto) = (map("blinn-phong", "default.ply"), map("auto", "auto.ply"));
    let near = (0.0, 15.0);
    let (e_default, e_auto) = (
        bronze_kd_error(&default, near),
        bronze_kd_error(&auto, near),
    );
    let e_side = bronze_kd_error(&auto, (30.0, 70.0));
    eprintln!("bronze |kd/true − 1| at 0–15°: default {e_default:.3}, auto {e_auto:.3}; auto at 30–70° {e_side:.3}");
    assert!(e_default > 0.3, "the default leaves the lobe: {e_default}");
    assert!(e_auto < 0.03 && e_side < 0.03, "{e_auto} {e_side}");
    let iou = |kd: &str, merge: &[&str]| {
        let args = ["segment", kd, &s("seg.ply"), "--method", "region"];
        let truth = ["--truth", "label", "--positive", "3", "--json"];
        json(&[&args[..], merge, &truth[..]].concat())["best_segment"]["iou"]
            .as_f64()
            .unwrap()
    };
    let merge = ["--merge-by-model"];
    let grown = ["--no-merge"];
    let (grown_default, grown_auto) = (iou(&default, &grown), iou(&auto, &grown));
    let merged_auto = iou(&auto, &merge);
    eprintln!(
        "statue best IoU: region default {grown_default:.3}, auto {grown_auto:.3}; merged by model, auto {merged_auto:.3}"
    );
    // With the lobe out of k_d, region growing alone keeps far more of the
    // statue together; merging by model then makes it one.
    assert!(
        grown_auto > grown_default + 0.2,
        "{grown_auto} vs {grown_default}"
    );
    assert!(merged_auto >= 0.9, "{merged_auto}");
}

/// A scene of `examples/scenes` simulated and mapped with its true
/// attenuation (default normals and model); returns the k_d cloud.
fn scene_kd(dir: &Path, name: &str) -> String {
    let s = |p: &str| dir.join(p).display().to_string();
    let scene = format!(
        "{}/../../examples/scenes/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    ok(&["simulate", &scene, &s(&format!("{name}.ply"))]);
    let cal = s(&format!("{name}.true_calibration.toml"));
    let (scan, kd) = (s(&format!("{name}.ply")), s("kd.ply"));
    ok(&["reflectance", &scan, &kd, "--calibration", &cal]);
    kd
}

/// The best single segment's IoU with `label` after `segment --method
/// region` (and `extra` flags).
fn best_iou(kd: &str, out: &str, label: &str, extra: &[&str]) -> f64 {
    let args = ["segment", kd, out, "--method", "region"];
    let truth = ["--truth", "label", "--positive", label, "--json"];
    json(&[&args[..], extra, &truth[..]].concat())["best_segment"]["iou"]
        .as_f64()
        .unwrap()
}

#[test]
fn parts_of_one_statue_within_a_calibration_s_error_merge_and_its_plinth_stays() {
    // Default normals and model: the statue's parts differ by a few per
    // cent (its far side's normals err by a degree or two), which the
    // information criterion alone, counting thousands of samples, reads as
    // different materials (best IoU 0.779 before the 3 % rule); the stone
    // plinth of k_d 0.36 beside the bronze of 0.30 must stay apart.
    let d = tempfile::tempdir().unwrap();
    let kd = scene_kd(d.path(), "statue");
    let out = d.path().join("seg.ply").display().to_string();
    let iou = |label: &str| best_iou(&kd, &out, label, &["--merge-by-model"]);
    let (bronze, plinth) = (iou("3"), iou("2"));
    eprintln!("statue, default normals, merged: bronze {bronze:.3}, plinth {plinth:.3}");
    assert!(bronze >= 0.9, "{bronze}");
    assert!(plinth >= 0.9, "{plinth}");
}

#[test]
fn a_near_statue_whose_limbs_and_creases_mislead_the_normals_is_one_segment() {
    // statue_near.toml: a broad strong lobe (n = 12) 6 m away. The flank's
    // limb points (beam at 80–84°, normals read ~63°) and the creases where
    // the shoulders meet the column bend the parts' own fits; they give no
    // sample to the merge (CREASE_PLANARITY), so the highlight side and the
    // flank merge (best IoU 0.595 while they counted), and the stone plinth
    // of nearby k_d (0.38 against 0.42) stays apart.
    let d = tempfile::tempdir().unwrap();
    let kd = scene_kd(d.path(), "statue_near");
    let out = d.path().join("seg.ply").display().to_string();
    let (bronze, plinth) = (best_iou(&kd, &out, "3", &[]), best_iou(&kd, &out, "2", &[]));
    eprintln!("near statue, defaults: bronze {bronze:.3}, plinth {plinth:.3}");
    assert!(bronze >= 0.95, "{bronze}");
    assert!(plinth >= 0.85, "{plinth}");
    // The report says how many points the merge left out: 9 % here (the
    // foliage is no plane either), well under a quarter.
    let args = ["segment", &kd, &out, "--method", "region"];
    let v = json(&[&args[..], &["--json"]].concat());
    let (creases, points) = (v["merge_crease_points"].as_u64(), v["points"].as_u64());
    assert!(
        matches!((creases, points), (Some(c), Some(n)) if c > 0 && c * 4 < n),
        "{v}"
    );
    let plain = json(&[&args[..], &["--no-merge", "--json"]].concat());
    assert!(plain.get("merge_crease_points").is_none(), "{plain}");
}

#[test]
fn the_scene_s_own_curves_refuse_a_library_and_tiles() {
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    std::fs::write(s("in.csv"), "x,y,z,intensity\n0,0,0,1\n1,0,0,1\n").unwrap();
    std::fs::write(s("m.toml"), "").unwrap();
    for extra in [
        &["--materials", &s("m.toml")][..],
        &["--max-memory", "1GiB"][..],
    ] {
        let args = [
            "reflectance",
            &s("in.csv"),
            &s("out.ply"),
            "--model",
            "auto",
        ];
        let o = albedo(&[&args[..], extra].concat());
        assert_eq!(
            o.status.code(),
            Some(2),
            "{extra:?}: {}",
            common::stderr(&o)
        );
        assert!(!d.path().join("out.ply").exists());
    }
}

/// A floor of k_d 0.3 whose far rows, seen above the grazing limit, carry
/// another k_d (as a band filled from neighbours of another surface
/// would): they grow no segment of their own and join the floor's.
#[test]
fn points_past_the_grazing_limit_grow_no_segment_and_join_their_neighbours() {
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    let mut csv = String::from("x,y,z,incidence_deg,kd\n");
    for row in 0..20 {
        for col in 0..60 {
            let (inc, kd) = if row >= 18 { (82.0, 0.9) } else { (60.0, 0.3) };
            csv += &format!("{},{},0,{inc},{kd}\n", col as f64 * 0.05, row as f64 * 0.05);
        }
    }
    std::fs::write(d.path().join("floor.csv"), csv).unwrap();
    let segments = |limit: &str| {
        ok(&[
            "segment",
            &s("floor.csv"),
            &s("seg.csv"),
            "--method",
            "region",
            "--no-merge",
            "--grazing-limit",
            limit,
        ]);
        field_of(&s("seg.csv"), "segment")
    };
    // With the limit above the band, the band is a segment of its own.
    let apart = segments("89");
    assert_ne!(apart[0], apart[19 * 60], "{:?}", &apart[18 * 60..]);
    let joined = segments("80");
    assert!(
        joined.iter().all(|&v| v == joined[0] && v >= 0.0),
        "{:?}",
        &joined[17 * 60..]
    );
    // A limit below the map's own (every point past it) is said.
    let out = ok(&[
        "segment",
        &s("floor.csv"),
        &s("seg.csv"),
        "--method",
        "region",
        "--grazing-limit",
        "59",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("1200 of 1200 points with kd") && err.contains("pass the same here"),
        "{err}"
    );
}
