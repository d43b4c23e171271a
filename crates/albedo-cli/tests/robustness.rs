//! Issue 19: every command on awkward pieces of clouds — 1, 2 and 3 points,
//! duplicates, all-NaN coordinates, a flat patch, a line, no intensity —
//! ends with exit 0 or a clean exit 2 (a message naming the problem),
//! never a panic, and writes nothing when it fails.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A CSV cloud with a header and rows.
fn csv(dir: &Path, name: &str, header: &str, rows: &[String]) -> PathBuf {
    let p = dir.join(format!("{name}.csv"));
    let mut text = format!("{header}\n");
    for r in rows {
        text += r;
        text.push('\n');
    }
    std::fs::write(&p, text).unwrap();
    p
}

/// The awkward pieces: (name, file). Clouds with kd carry it for `segment`
/// and a label for `roc`.
fn pieces(dir: &Path) -> Vec<(String, PathBuf)> {
    let h = "x,y,z,intensity,kd,label,incidence_deg";
    let row = |x: f64, y: f64, z: f64, i: f64, kd: f64, l: i32| {
        format!("{x},{y},{z},{i},{kd},{l},{}", 10.0 + 5.0 * l as f64)
    };
    let mut v = Vec::new();
    for n in [1usize, 2, 3] {
        let rows: Vec<String> = (0..n)
            .map(|k| {
                row(
                    k as f64,
                    (k * k) as f64 * 0.5,
                    0.1 * k as f64,
                    0.5,
                    0.3,
                    k as i32 % 2,
                )
            })
            .collect();
        v.push((format!("{n}_points"), csv(dir, &format!("p{n}"), h, &rows)));
    }
    let dup: Vec<String> = (0..50)
        .map(|k| row(1.0, 2.0, 3.0, 0.4, 0.2, k % 2))
        .collect();
    v.push(("duplicates".into(), csv(dir, "dup", h, &dup)));
    let nan: Vec<String> = (0..5)
        .map(|_| "nan,nan,nan,0.5,nan,1,nan".to_string())
        .collect();
    v.push(("all_nan".into(), csv(dir, "nan", h, &nan)));
    let flat: Vec<String> = (0..400)
        .map(|k| {
            let (a, b) = ((k % 20) as f64 * 0.05, (k / 20) as f64 * 0.05);
            row(
                a,
                b,
                0.0,
                0.3 + 0.01 * (k % 7) as f64,
                0.3,
                (k % 20 < 10) as i32,
            )
        })
        .collect();
    v.push(("flat_patch".into(), csv(dir, "flat", h, &flat)));
    let line: Vec<String> = (0..100)
        .map(|k| row(k as f64 * 0.1, 0.0, 0.0, 0.5, 0.4, k % 2))
        .collect();
    v.push(("line".into(), csv(dir, "line", h, &line)));
    let bare: Vec<String> = (0..100)
        .map(|k| {
            format!(
                "{},{},{}",
                (k % 10) as f64 * 0.1,
                (k / 10) as f64 * 0.1,
                0.01 * (k % 3) as f64
            )
        })
        .collect();
    v.push(("no_intensity".into(), csv(dir, "bare", "x,y,z", &bare)));
    v
}

/// Runs one command; returns its exit code and stderr.
fn run(args: &[&str]) -> (Option<i32>, String) {
    // Tiles of a few points, so that `--max-memory` splits even these.
    let o = Command::new(env!("CARGO_BIN_EXE_albedo"))
        .args(args)
        .env("ALBEDO_TILE_POINTS", "16")
        .output()
        .expect("run albedo");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn every_command_on_awkward_clouds_ends_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let mut failures = Vec::new();
    for (name, file) in pieces(dir) {
        let f = file.to_str().unwrap();
        let out = |ext: &str| dir.join(format!("{name}_out.{ext}")).display().to_string();
        let (ply, png, toml) = (out("ply"), out("png"), out("toml"));
        let commands: Vec<Vec<String>> = vec![
            vec!["info".into(), f.into(), "--json".into()],
            vec!["convert".into(), f.into(), out("laz")],
            vec!["convert".into(), f.into(), out("e57")],
            vec!["convert".into(), f.into(), out("pcd")],
            vec!["convert".into(), f.into(), out("bin")],
            vec![
                "normals".into(),
                f.into(),
                ply.clone(),
                "--origin".into(),
                "0,0,5".into(),
            ],
            vec![
                "normals".into(),
                f.into(),
                ply.clone(),
                "--unoriented".into(),
                "--k".into(),
                "3".into(),
            ],
            vec![
                "reflectance".into(),
                f.into(),
                ply.clone(),
                "--origin".into(),
                "0,0,5".into(),
            ],
            vec![
                "reflectance".into(),
                f.into(),
                ply.clone(),
                "--origin".into(),
                "0,0,5".into(),
                "--self-calibrate".into(),
            ],
            vec![
                "segment".into(),
                f.into(),
                ply.clone(),
                "--method".into(),
                "region".into(),
                "--segments".into(),
                out("csv"),
            ],
            vec![
                "segment".into(),
                f.into(),
                ply.clone(),
                "--method".into(),
                "region".into(),
                "--merge-by-model".into(),
                "--truth".into(),
                "label".into(),
                "--positive".into(),
                "1".into(),
                "--segments".into(),
                out("json"),
            ],
            vec![
                "reflectance".into(),
                f.into(),
                ply.clone(),
                "--origin".into(),
                "0,0,5".into(),
                "--self-calibrate".into(),
                "--by".into(),
                "label".into(),
            ],
            vec![
                "segment".into(),
                f.into(),
                ply.clone(),
                "--method".into(),
                "threshold".into(),
                "--lo".into(),
                "0.1".into(),
                "--hi".into(),
                "0.5".into(),
            ],
            vec![
                "roc".into(),
                f.into(),
                "--score".into(),
                "kd".into(),
                "--truth".into(),
                "label".into(),
                "--positive".into(),
                "1".into(),
            ],
            vec![
                "render".into(),
                f.into(),
                png.clone(),
                "--field".into(),
                "z".into(),
                "--view".into(),
                "top".into(),
            ],
            vec![
                "render".into(),
                f.into(),
                png,
                "--field".into(),
                "kd".into(),
                "--origin".into(),
                "0,0,5".into(),
            ],
            vec![
                "calibrate".into(),
                f.into(),
                "--reflectance".into(),
                "0.5".into(),
                "-o".into(),
                toml.clone(),
                "--origin".into(),
                "0,0,5".into(),
            ],
            vec![
                "characterize".into(),
                f.into(),
                "-o".into(),
                toml,
                "--origin".into(),
                "0,0,5".into(),
            ],
        ];
        // Both out-of-core jobs, in tiles (see `run`).
        let tiled = ["normals", "reflectance"].map(|c| {
            [
                c,
                f,
                &out("laz"),
                "--origin",
                "0,0,5",
                "--max-memory",
                "1GiB",
            ]
            .map(String::from)
            .to_vec()
        });
        for args in commands.iter().chain(&tiled) {
            let refs: Vec<&str> = args.iter().map(String::as_str).collect();
            let (code, err) = run(&refs);
            let clean = match code {
                Some(0) => !err.contains("panicked"),
                Some(2) => {
                    err.lines().last().is_some_and(|l| l.starts_with("error: "))
                        && !err.contains("panicked")
                }
                _ => false,
            };
            if !clean {
                failures.push(format!("{name}: {} -> {code:?}: {}", refs[0], err.trim()));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Issue 14/19: one strip of an airborne survey (sample_c's point source
/// 54) made `reflectance --self-calibrate` index out of bounds.
#[test]
fn one_airborne_strip_self_calibrates_or_says_why() {
    let data = std::env::var_os("ALBEDO_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    let file = data.join("las_als/sample_c.las");
    if !file.is_file() {
        eprintln!(
            "\n!!!!!!!!!! SKIPPED: shared LiDAR data not found at {} !!!!!!!!!!\n",
            file.display()
        );
        return;
    }
    let read = albedo::io::read(&file, &albedo::io::ReadOptions::default()).unwrap();
    let mut cloud = read.cloud;
    let source = cloud.field("point_source_id").unwrap().data.to_f64_vec();
    let keep: Vec<usize> = (0..cloud.len()).filter(|&i| source[i] == 54.0).collect();
    assert!(keep.len() > 1000, "strip 54 has {} points", keep.len());
    cloud = cloud.select(&keep);
    let d = tempfile::tempdir().unwrap();
    let strip = d.path().join("strip54.las");
    albedo::io::write(&strip, &cloud, &albedo::io::WriteOptions::default()).unwrap();
    let out = d.path().join("kd.ply");
    let (code, err) = run(&[
        "reflectance",
        strip.to_str().unwrap(),
        out.to_str().unwrap(),
        "--origin",
        "674563,1206777,3656",
        "--self-calibrate",
    ]);
    assert!(
        code == Some(0) || (code == Some(2) && !err.contains("panicked")),
        "{code:?}: {err}"
    );
}

/// An output whose folder does not exist fails before any work, naming
/// the folder; all-NaN k_d is refused by `segment` with a reason.
#[test]
fn missing_output_folders_and_all_nan_kd_fail_at_once() {
    let d = tempfile::tempdir().unwrap();
    let pieces = pieces(d.path());
    let flat = pieces
        .iter()
        .find(|p| p.0 == "flat_patch")
        .unwrap()
        .1
        .clone();
    let nan = pieces.iter().find(|p| p.0 == "all_nan").unwrap().1.clone();
    let missing = d.path().join("no_such_folder");
    let out = |f: &str| missing.join(f).display().to_string();
    let f = flat.to_str().unwrap();
    for args in [
        vec!["convert", f, &out("a.ply")],
        vec!["normals", f, &out("a.ply"), "--origin", "0,0,5"],
        vec!["reflectance", f, &out("a.ply"), "--origin", "0,0,5"],
        vec!["segment", f, &out("a.ply"), "--method", "region"],
        vec!["render", f, &out("a.png"), "--field", "z", "--view", "top"],
        vec![
            "calibrate",
            f,
            "--reflectance",
            "0.5",
            "-o",
            &out("c.toml"),
            "--origin",
            "0,0,5",
        ],
    ] {
        let (code, err) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(
            err.contains("no_such_folder") && err.contains("does not exist"),
            "{args:?}: {err}"
        );
    }
    assert!(!missing.exists());
    let seg_dir = d.path().join("seg");
    std::fs::create_dir(&seg_dir).unwrap();
    let (code, err) = run(&[
        "segment",
        nan.to_str().unwrap(),
        seg_dir.join("s.ply").to_str().unwrap(),
        "--method",
        "region",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("all NaN"), "{err}");
    assert_eq!(
        std::fs::read_dir(&seg_dir).unwrap().count(),
        0,
        "nothing written"
    );
}
