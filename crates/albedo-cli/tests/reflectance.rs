//! The k_d map, segmentation, ROC, pictures and the demo, through the real
//! binary: the targets on the simulated sculpture, the public field
//! names and JSON keys, and clean failures.

use std::path::Path;
use std::process::Output;

mod common;

use common::{albedo, ok, shared, stderr};

const ROC_KEYS: [&str; 14] = [
    "auc",
    "threshold",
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
    "positives",
    "negatives",
];

fn has_roc_keys(v: &serde_json::Value, what: &str) {
    for k in ROC_KEYS {
        assert!(v.get(k).is_some(), "{what}: no key {k} in {v}");
        assert!(
            v["paper_rule"].get(k).is_some(),
            "{what}: no paper_rule.{k}"
        );
    }
}

#[test]
fn demo_meets_the_targets_and_writes_the_report() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("report");
    let o = ok(&["demo", "--out", out.to_str().unwrap()]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("sculpture accuracy"), "{table}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let s = &m["sculpture"];
    has_roc_keys(s, "metrics.json sculpture");
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    eprintln!(
        "demo metrics: {}",
        serde_json::to_string_pretty(&m).unwrap()
    );
    assert!(f(&s["accuracy"]) >= 0.95, "accuracy {}", s["accuracy"]);
    assert!(
        f(&s["sensitivity"]) >= 0.95,
        "sensitivity {}",
        s["sensitivity"]
    );
    assert!(f(&s["region_iou"]) >= 0.9, "region IoU {}", s["region_iou"]);
    assert_eq!(s["region_material"], "bronze");
    // The report reads like one (issue 18): every picture it shows exists,
    // figures are numbered 1, 2, 3, … and no number has more than four decimals.
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let mut numbers = Vec::new();
    for part in html.split("Figure ").skip(1) {
        if let Some((n, _)) = part.split_once('.') {
            numbers.push(n.parse::<usize>().unwrap());
        }
    }
    assert!(!numbers.is_empty());
    assert_eq!(
        numbers,
        (1..=numbers.len()).collect::<Vec<_>>(),
        "figure numbers"
    );
    for src in html
        .split("src=\"")
        .skip(1)
        .filter_map(|p| p.split('"').next())
    {
        assert!(out.join(src).is_file(), "missing picture {src}");
    }
    let text: String = html
        .split('<')
        .filter_map(|p| p.split_once('>').map(|x| x.1))
        .collect::<Vec<_>>()
        .join(" ");
    for w in text.split(|c: char| !(c.is_ascii_digit() || c == '.')) {
        if let Some((_, dec)) = w.split_once('.') {
            assert!(
                dec.trim_end_matches('.').len() <= 4,
                "a raw number in the report: {w}"
            );
        }
    }
    // The real scan is self-calibrated when one is at hand, never Z_att = 1.
    if let Some(r) = m.get("real") {
        assert_eq!(r["calibrated"], true, "{r}");
    }
    let e = &m["diffuse_kd_error"];
    assert!(f(&e["median"]) <= 0.02, "median k_d error {}", e["median"]);
    assert!(f(&e["p90"]) <= 0.06, "p90 k_d error {}", e["p90"]);
    assert!(e["points"].as_u64().unwrap() > 10_000);
    // Counts add up: every labelled point is in one cell of the table.
    let total = ["tp", "fp", "tn", "fn"]
        .iter()
        .map(|k| s[k].as_u64().unwrap())
        .sum::<u64>();
    assert_eq!(total, s["points"].as_u64().unwrap());
    // The same material's k_d from two positions agrees within 2 %.
    let p = &m["second_position"];
    let (a, b) = (
        f(&p["sculpture_kd_median"]),
        f(&p["first_sculpture_kd_median"]),
    );
    assert!((a / b - 1.0).abs() < 0.02, "{a} vs {b}");
    let pngs: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .chain(std::fs::read_dir(out.join("materials")).unwrap())
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png"))
        .collect();
    assert!(pngs.len() >= 8, "{pngs:?}");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    for fig in [
        "sculpture_kd.png",
        "sculpture_roc.png",
        "calibration_attenuation.png",
        "materials_kd.png",
    ] {
        assert!(html.contains(fig), "index.html does not show {fig}");
        assert!(out.join(fig).is_file(), "{fig} missing");
    }
}

/// A simulated sculpture scan and the truth's calibration, in `dir`.
fn sculpture(dir: &Path) -> (String, String) {
    let scan = dir.join("sculpture.ply");
    ok(&["simulate", "--preset", "sculpture", scan.to_str().unwrap()]);
    let cal = dir.join("cal.toml");
    std::fs::write(
        &cal,
        "[attenuation]\nmodel = \"inverse-square\"\na = 40.0\nnear = 20.0\n",
    )
    .unwrap();
    (scan.to_str().unwrap().into(), cal.to_str().unwrap().into())
}

#[test]
fn reflectance_segment_roc_and_render_chain() {
    let d = tempfile::tempdir().unwrap();
    let (scan, cal) = sculpture(d.path());
    let kd = d.path().join("kd.ply");
    let o = ok(&[
        "reflectance",
        &scan,
        kd.to_str().unwrap(),
        "--calibration",
        &cal,
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let points = j["points"].as_u64().unwrap();
    assert!(points > 90_000);
    assert!(j["grazing"].as_u64().unwrap() > 1000, "{j}");
    assert!(stderr(&o).contains("grazing"), "{}", stderr(&o));
    assert_eq!(j["geometry_computed"], true);
    // Every input field kept, the new ones added, every point kept.
    let info = ok(&["info", kd.to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["points"].as_u64().unwrap(), points);
    let text = info.to_string();
    for f in [
        "label",
        "material",
        "kd_true",
        "nx",
        "incidence_deg",
        "kd",
        "kd_stderr",
        "ks",
    ] {
        assert!(text.contains(&format!("\"{f}\"")), "no field {f}: {text}");
    }
    // Without a calibration, k_d is said to be relative.
    let rel = d.path().join("rel.ply");
    let o = ok(&["reflectance", kd.to_str().unwrap(), rel.to_str().unwrap()]);
    assert!(stderr(&o).contains("relative"), "{}", stderr(&o));
    // Region growing with a table of segments.
    let seg = d.path().join("seg.ply");
    let table = d.path().join("segments.csv");
    ok(&[
        "segment",
        kd.to_str().unwrap(),
        seg.to_str().unwrap(),
        "--method",
        "region",
        "--segments",
        table.to_str().unwrap(),
    ]);
    let csv = std::fs::read_to_string(&table).unwrap();
    assert!(
        csv.starts_with("segment,points,mean_kd,mean_ks,centroid_x"),
        "{csv}"
    );
    assert!(csv.lines().count() > 10, "{csv}");
    // Threshold: trained on the truth, it finds an interval around the bronze.
    let thr = d.path().join("thr.ply");
    let o = ok(&[
        "segment",
        kd.to_str().unwrap(),
        thr.to_str().unwrap(),
        "--method",
        "threshold",
        "--train",
        kd.to_str().unwrap(),
        "--truth",
        "label",
        "--positive",
        "3",
        "--json",
    ]);
    let t: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(t["lo"].as_f64().unwrap() < t["hi"].as_f64().unwrap(), "{t}");
    // ROC of k_d alone against the sculpture: the contract's keys.
    let png = d.path().join("roc.png");
    let o = ok(&[
        "roc",
        kd.to_str().unwrap(),
        "--score",
        "kd",
        "--truth",
        "label",
        "--positive",
        "3",
        "--plot",
        png.to_str().unwrap(),
        "--json",
    ]);
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    has_roc_keys(&r, "roc --json");
    assert!(
        r["positives"].as_u64().unwrap() > 3000 && r["negatives"].as_u64().unwrap() > 90_000,
        "{r}"
    );
    assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
    // The control with no physics, scored the same way beside it.
    let o = ok(&[
        "roc",
        kd.to_str().unwrap(),
        "--score",
        "kd",
        "--truth",
        "label",
        "--positive",
        "3",
        "--control",
        "smooth:20",
        "--json",
    ]);
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(c["auc"], r["auc"], "the score's figures stay as they were");
    assert_eq!(c["control"]["name"], "smooth:20", "{c}");
    has_roc_keys(&c["control"], "roc --control");
    assert_eq!(c["control"]["positives"], r["positives"]);
    let o = ok(&[
        "roc",
        kd.to_str().unwrap(),
        "--score",
        "kd",
        "--truth",
        "label",
        "--positive",
        "3",
        "--control",
        "smooth",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("control smooth:20"), "{text}");
    assert_eq!(
        albedo(&[
            "roc",
            kd.to_str().unwrap(),
            "--score",
            "kd",
            "--truth",
            "label",
            "--positive",
            "3",
            "--control",
            "blur"
        ])
        .status
        .code(),
        Some(2)
    );
    // Every view renders.
    for view in ["panorama", "top", "front", "perspective"] {
        let png = d.path().join(format!("{view}.png"));
        ok(&[
            "render",
            kd.to_str().unwrap(),
            png.to_str().unwrap(),
            "--field",
            "kd",
            "--view",
            view,
            "--range",
            "0,1",
        ]);
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{view}");
    }
}

#[test]
fn missing_inputs_fail_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let (scan, _) = sculpture(d.path());
    let out = d.path().join("out.ply");
    // No kd yet.
    let o = albedo(&[
        "segment",
        &scan,
        out.to_str().unwrap(),
        "--method",
        "region",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("sculpture.ply") && stderr(&o).contains("albedo reflectance"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    // A broken calibration file is named.
    let bad = d.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[attenuation]\nmodel = \"table\"\nrange = [2, 1]\nfactor = [1, 1]\n",
    )
    .unwrap();
    let o = albedo(&[
        "reflectance",
        &scan,
        out.to_str().unwrap(),
        "--calibration",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml"), "{}", stderr(&o));
    assert!(!out.exists());
    // An unknown score field.
    let o = albedo(&[
        "roc",
        &scan,
        "--score",
        "nope",
        "--truth",
        "label",
        "--positive",
        "3",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no field 'nope'"), "{}", stderr(&o));
    // No positives.
    let o = albedo(&[
        "roc",
        &scan,
        "--score",
        "intensity",
        "--truth",
        "label",
        "--positive",
        "99",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

/// Issue 7's AUC target on SemanticKITTI, through the binary: the k_d map
/// of a self-calibrated frame (default k = 20; every point scored, as raw
/// intensity is, so `--grazing-limit 89.9`) against raw intensity on five
/// tasks — higher on most, lower by more than 0.01 on none.
#[test]
fn self_calibrated_kd_separates_kitti_classes_better_than_raw_intensity() {
    for frame in ["000000", "000001"] {
        let Some(path) = shared(&format!("semantickitti_seq00/velodyne/{frame}.bin")) else {
            return;
        };
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("kd.ply");
        let out = out.to_str().unwrap();
        ok(&[
            "reflectance",
            path.to_str().unwrap(),
            out,
            "--self-calibrate",
            "--grazing-limit",
            "89.9",
        ]);
        // One frame cannot choose Z's shape (held-out error within 1 % over
        // the whole penalty grid), and the calibration says so.
        let cal = std::fs::read_to_string(d.path().join("kd_calibration.toml")).unwrap();
        let factor: f64 = cal
            .lines()
            .find_map(|l| l.strip_prefix("range_undecided_factor = "))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{frame}: no range_undecided_factor in {cal}"));
        eprintln!("{frame}: Z's shape undecided, the two ends {factor:.2}x apart");
        assert!(factor > 1.5, "{frame}: {factor}");
        let auc = |score: &str, task: &[&str]| -> f64 {
            let mut args = vec!["roc", out, "--score", score, "--truth", "label", "--json"];
            args.extend_from_slice(task);
            let v: serde_json::Value = serde_json::from_slice(&ok(&args).stdout).unwrap();
            v["auc"].as_f64().unwrap()
        };
        let tasks: [(&str, &[&str]); 5] = [
            (
                "lane-marking/road",
                &["--positive", "60", "--negative", "40"],
            ),
            ("road/sidewalk", &["--positive", "40", "--negative", "48"]),
            (
                "vegetation/terrain",
                &["--positive", "70", "--negative", "72"],
            ),
            ("car/rest", &["--positive", "10"]),
            ("traffic-sign/rest", &["--positive", "81"]),
        ];
        let mut higher = 0;
        for (name, task) in tasks {
            let (kd, raw) = (auc("kd", task), auc("intensity", task));
            eprintln!("{frame} AUC {name:<20} k_d {kd:.3}  raw {raw:.3}");
            assert!(
                kd > raw - 0.01,
                "{frame} {name}: k_d {kd} against raw {raw}"
            );
            higher += usize::from(kd > raw);
        }
        assert!(higher >= 3, "{frame}: k_d higher on {higher} of 5 tasks");
    }
}

/// Issue 7 on the airborne LAS files: ground (class 2) against the rest,
/// each flight line's trajectory reconstructed from the points (LAS stores
/// none). Where the ranges span under 10 % (autzen, warsaw_small: one or
/// two lines over a small area) Z cannot be told from what lies there
/// (ground is always farther than roofs): it is held at the extended-target
/// law r⁻², and said so; g then carries the correction. The lines are
/// calibrated together with a gain each (warsaw_small's two differ by a
/// factor of 37 in raw intensity).
#[test]
fn self_calibrated_kd_finds_the_ground_of_airborne_scans() {
    for (file, held, min_gain) in [
        ("las_als/autzen_trim.laz", true, 0.02),
        ("las_als/sample_c.las", false, 0.05),
        ("las_als/warsaw_small.las", true, 0.01),
    ] {
        let Some(path) = shared(file) else {
            return;
        };
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("kd.ply");
        let out = out.to_str().unwrap();
        let o = ok(&[
            "reflectance",
            path.to_str().unwrap(),
            out,
            "--self-calibrate",
            "--by",
            "point_source_id",
            "--grazing-limit",
            "89.9",
        ]);
        assert_eq!(
            stderr(&o).contains("Z_att held at the extended-target law r⁻²"),
            held,
            "{file}: {}",
            stderr(&o)
        );
        let auc = |score: &str| common::ground_auc(out, score);
        let (kd, raw) = (auc("kd"), auc("intensity"));
        eprintln!("{file}: ground vs rest AUC k_d {kd:.3}, raw {raw:.3}");
        assert!(kd > raw + min_gain, "{file}: k_d {kd} against raw {raw}");
    }
}

#[test]
fn self_calibration_writes_a_reusable_calibration() {
    let Some(frame) = shared("semantickitti_seq00/velodyne/000000.bin") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("kd.ply");
    let cal = d.path().join("cal.toml");
    let o = ok(&[
        "reflectance",
        frame.to_str().unwrap(),
        out.to_str().unwrap(),
        "--self-calibrate",
        "--write-calibration",
        cal.to_str().unwrap(),
        "--json",
    ]);
    let err = stderr(&o);
    assert!(err.contains("64 rings recovered"), "{err}");
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["self_calibrated"], true);
    let text = std::fs::read_to_string(&cal).unwrap();
    let file = albedo::reflectance::calibrate::CalibrationFile::parse(&text).unwrap();
    let angle = file.angle.expect("[angle]");
    assert_eq!(angle.degrees[0], 0.0);
    assert!((angle.factor[0] - 1.0).abs() < 1e-9);
    assert!(
        angle.factor.windows(2).all(|w| w[1] <= w[0] + 1e-12),
        "g must not rise: {:?}",
        angle.factor
    );
    assert!(file.self_calibration.unwrap().patches > 100);
    assert!(d.path().join("cal_range.png").is_file() && d.path().join("cal_angle.png").is_file());
    // The same calibration, reused, gives the same k_d.
    let again = d.path().join("again.ply");
    ok(&[
        "reflectance",
        frame.to_str().unwrap(),
        again.to_str().unwrap(),
        "--calibration",
        cal.to_str().unwrap(),
    ]);
    let a = ok(&["info", out.to_str().unwrap(), "--json"]);
    let b = ok(&["info", again.to_str().unwrap(), "--json"]);
    let stats = |o: &Output| -> serde_json::Value {
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["fields"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["name"] == "kd")
            .cloned()
            .unwrap()
    };
    assert_eq!(stats(&a), stats(&b));
}

/// Where one frame cannot choose Z's shape, `--range-smoothness` makes the
/// choice: the two ends of the grid give different Z (no cross-validation,
/// so no "undecided" note), and a penalty that is not positive is refused.
#[test]
fn range_smoothness_chooses_z_s_shape_where_the_frame_cannot() {
    let Some(path) = shared("semantickitti_seq00/velodyne/000000.bin") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let z_of = |lambda: &str| -> Vec<f64> {
        let out = d.path().join(format!("kd_{lambda}.ply"));
        let out = out.to_str().unwrap();
        let args = [path.to_str().unwrap(), out, "--self-calibrate"];
        ok(&[&["reflectance"][..], &args, &["--range-smoothness", lambda]].concat());
        let cal = std::fs::read_to_string(d.path().join(format!("kd_{lambda}_calibration.toml")))
            .unwrap();
        assert!(!cal.contains("range_undecided"), "{cal}");
        let table: toml::Table = cal.parse().unwrap();
        table["attenuation"]["factor"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect()
    };
    let (rough, smooth) = (z_of("1e-7"), z_of("1e-4"));
    let apart = rough
        .iter()
        .zip(&smooth)
        .map(|(a, b)| (a.ln() - b.ln()).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "KITTI 000000: Z at the two ends of the grid up to {:.2}x apart",
        apart.exp()
    );
    assert!(apart.exp() > 1.5, "{rough:?} {smooth:?}");
    let o = albedo(&[
        "reflectance",
        path.to_str().unwrap(),
        "x.ply",
        "--self-calibrate",
        "--range-smoothness",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("not a positive number"),
        "{}",
        stderr(&o)
    );
}
