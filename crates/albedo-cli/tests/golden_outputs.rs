//! Byte-identical outputs: the demo and every command on the shared scans,
//! hashed file by file against `tests/golden/outputs.sha256`.
//!
//! A refactor must not change what a user gets. When a change is meant to
//! change outputs, regenerate the list with
//! `ALBEDO_BLESS=1 cargo test -p albedo-cli --test golden_outputs` and say
//! why in the commit. Left out: the demo's run time (`seconds` in
//! metrics.json, the run-time row of index.html, its first printed line);
//! and the shared data's folder, which printed reports name, becomes
//! `$DATA`, so the record holds in any checkout. PNG text is drawn by a
//! rasterizer that picks SIMD code at run time: a very different CPU may
//! change a picture's bytes (re-record after looking at it).

use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const GOLDEN: &str = "tests/golden/outputs.sha256";

fn shared_dir() -> PathBuf {
    std::env::var_os("ALBEDO_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

/// Runs one command; its stdout is an output too.
fn run(out: &Path, name: &str, args: &[String]) {
    let o = Command::new(env!("CARGO_BIN_EXE_albedo"))
        .args(args)
        .current_dir(out)
        .output()
        .expect("run albedo");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::write(out.join(format!("{name}.stdout")), &o.stdout).unwrap();
}

/// The commands, each a name (for its stdout) and its arguments; paths to
/// the shared data are absolute, outputs relative to the work folder.
fn commands(data: &Path) -> Vec<(&'static str, Vec<String>)> {
    let d = |rel: &str| data.join(rel).display().to_string();
    let pump = d("e57_pumpA/pumpAVisualReferenceImage.e57");
    let kitti = d("semantickitti_seq00/velodyne/000000.bin");
    let os1 = d("ouster/OS-1-32-G_v2.1.1_1024x10_frame0.pcd");
    let autzen = d("las_als/autzen_trim.laz");
    let sample_c = d("las_als/sample_c.las");
    let ring = d("pcd_128ring/000000.pcd");
    let nus =
        d("nuscenes_lidar_top/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin");
    let s = |v: &[&str]| v.iter().map(|a| a.to_string()).collect::<Vec<_>>();
    vec![
        ("info_pump", s(&["info", &pump, "--json"])),
        ("info_kitti", s(&["info", &kitti])),
        ("info_nuscenes", s(&["info", &nus, "--json"])),
        ("info_autzen", s(&["info", &autzen, "--json"])),
        ("convert_pump", s(&["convert", &pump, "pump.ply", "--json"])),
        ("convert_kitti", s(&["convert", &kitti, "kitti.laz"])),
        ("convert_os1", s(&["convert", &os1, "os1.csv"])),
        ("convert_pump_e57", s(&["convert", &pump, "pump.e57"])),
        ("convert_kitti_e57", s(&["convert", &kitti, "kitti.e57"])),
        ("convert_os1_e57", s(&["convert", &os1, "os1.e57"])),
        (
            "convert_e57_back",
            s(&["convert", "pump.e57", "pump_back.ply"]),
        ),
        (
            "convert_sample_c",
            s(&["convert", &sample_c, "sample_c.laz"]),
        ),
        (
            "convert_ring",
            s(&[
                "convert",
                &ring,
                "ring.pcd",
                "--encoding",
                "binary_compressed",
            ]),
        ),
        (
            "normals_pump",
            s(&["normals", &pump, "pump_normals.ply", "--json"]),
        ),
        (
            "normals_kitti",
            s(&[
                "normals",
                &kitti,
                "kitti_normals.pcd",
                "--k",
                "16",
                "--json",
            ]),
        ),
        (
            "reflectance_pump",
            s(&["reflectance", &pump, "pump_kd.ply", "--json"]),
        ),
        (
            "reflectance_kitti",
            s(&[
                "reflectance",
                &kitti,
                "kitti_kd.ply",
                "--self-calibrate",
                "--grazing-limit",
                "89.9",
                "--json",
            ]),
        ),
        (
            "reflectance_os1",
            s(&[
                "reflectance",
                &os1,
                "os1_kd.ply",
                "--self-calibrate",
                "--json",
            ]),
        ),
        (
            "reflectance_autzen",
            s(&[
                "reflectance",
                &autzen,
                "autzen_kd.laz",
                "--origin",
                "636590,849216,3520",
                "--self-calibrate",
                "--json",
            ]),
        ),
        (
            "segment_kitti",
            s(&[
                "segment",
                "kitti_kd.ply",
                "kitti_seg.ply",
                "--method",
                "region",
                "--segments",
                "kitti_segments.csv",
                "--json",
            ]),
        ),
        (
            "threshold_kitti",
            s(&[
                "segment",
                "kitti_kd.ply",
                "kitti_thr.ply",
                "--method",
                "threshold",
                "--lo",
                "0.2",
                "--hi",
                "0.5",
                "--json",
            ]),
        ),
        (
            "roc_kitti",
            s(&[
                "roc",
                "kitti_kd.ply",
                "--score",
                "kd",
                "--truth",
                "label",
                "--positive",
                "60",
                "--negative",
                "40",
                "--plot",
                "kitti_roc.png",
                "--json",
            ]),
        ),
        (
            "render_kitti",
            s(&[
                "render",
                "kitti_kd.ply",
                "kitti_kd.png",
                "--field",
                "kd",
                "--json",
            ]),
        ),
        (
            "render_segments",
            s(&[
                "render",
                "kitti_seg.ply",
                "kitti_seg.png",
                "--field",
                "segment",
            ]),
        ),
        (
            "simulate_sculpture",
            s(&["simulate", "--preset", "sculpture", "sculpture.ply"]),
        ),
        ("demo", s(&["demo", "--out", "demo"])),
        (
            "segment_materials",
            s(&[
                "segment",
                "demo/sculpture.ply",
                "sculpture_mat.ply",
                "--method",
                "materials",
                "--materials",
                "demo/materials.toml",
                "--calibration",
                "demo/calibration.toml",
                "--segments",
                "sculpture_segments.json",
                "--json",
            ]),
        ),
        (
            "reflectance_calibrated",
            s(&[
                "reflectance",
                "sculpture.ply",
                "sculpture_kd.ply",
                "--calibration",
                "demo/calibration.toml",
                "--materials",
                "demo/materials.toml",
                "--k-normals",
                "16",
                "--json",
            ]),
        ),
    ]
}

/// What a rerun elsewhere may change: the run time, and where the shared
/// data are (paths in printed reports become `$DATA`).
fn normalised(rel: &str, bytes: Vec<u8>, data: &str) -> Vec<u8> {
    let textual = [".stdout", ".json", ".html", ".toml", ".csv"]
        .iter()
        .any(|ext| rel.ends_with(ext));
    if !textual {
        return bytes;
    }
    let text = String::from_utf8_lossy(&bytes).replace(data, "$DATA");
    without_run_time(rel, text.into_bytes())
}

/// The run time is the one thing a rerun may change.
fn without_run_time(rel: &str, bytes: Vec<u8>) -> Vec<u8> {
    let keep = |line: &&str| match rel {
        "demo/metrics.json" => !line.trim_start().starts_with("\"seconds\""),
        "demo/index.html" => !line.contains("<td>run time</td>"),
        "demo.stdout" => !line.starts_with("albedo demo:"),
        _ => true,
    };
    if !matches!(rel, "demo/metrics.json" | "demo/index.html" | "demo.stdout") {
        return bytes;
    }
    let text = String::from_utf8_lossy(&bytes);
    text.lines()
        .filter(keep)
        .collect::<Vec<_>>()
        .join("\n")
        .into_bytes()
}

fn hashes(dir: &Path, data: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let rel = p.strip_prefix(dir).unwrap().display().to_string();
            let bytes = normalised(&rel, std::fs::read(&p).unwrap(), data);
            let digest = Sha256::digest(&bytes);
            let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
            out.insert(rel, hex);
        }
    }
    out
}

#[test]
fn every_command_writes_what_it_wrote_before() {
    let data = shared_dir();
    if !data.join("README.md").is_file() {
        eprintln!(
            "\n!!!!!!!!!! SKIPPED: shared LiDAR data not found at {} !!!!!!!!!!\n",
            data.display()
        );
        return;
    }
    let work = tempfile::tempdir().unwrap();
    for (name, args) in commands(&data) {
        run(work.path(), name, &args);
    }
    let got = hashes(work.path(), &data.display().to_string());
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join(GOLDEN);
    let text: String = got.iter().map(|(f, h)| format!("{h}  {f}\n")).collect();
    if std::env::var_os("ALBEDO_BLESS").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        std::fs::write(&golden, text).unwrap();
        return;
    }
    let want: BTreeMap<String, String> = std::fs::read_to_string(&golden)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_once("  "))
        .map(|(h, f)| (f.to_string(), h.to_string()))
        .collect();
    let mut differ = Vec::new();
    for (f, h) in &want {
        match got.get(f) {
            Some(g) if g == h => {}
            Some(_) => differ.push(format!("changed: {f}")),
            None => differ.push(format!("missing: {f}")),
        }
    }
    for f in got.keys().filter(|f| !want.contains_key(*f)) {
        differ.push(format!("new: {f}"));
    }
    assert!(
        differ.is_empty(),
        "{} of {} outputs differ from {GOLDEN}:\n{}",
        differ.len(),
        want.len(),
        differ.join("\n")
    );
}
