//! What the CLI tests share: running the real binary, and finding the
//! shared scans (skipped loudly where they are absent).
// Each test file uses some of these.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

pub fn albedo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_albedo"))
        .args(args)
        .output()
        .expect("run albedo")
}

/// Runs albedo with `ALBEDO_TILE_POINTS` (small tiles on small files) and
/// asserts it succeeded.
pub fn tiled(args: &[&str], tile_points: &str) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_albedo"))
        .args(args)
        .env("ALBEDO_TILE_POINTS", tile_points)
        .output()
        .expect("run albedo");
    assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
    o
}

/// A written cloud, read back with the library.
pub fn read_back(path: &std::path::Path) -> albedo::PointCloud {
    albedo::io::read(path, &Default::default())
        .expect("read output")
        .cloud
}

/// What the command printed on stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs albedo and asserts it succeeded, showing its stderr if not.
pub fn ok(args: &[&str]) -> Output {
    let o = albedo(args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// A file under the shared data folder (ALBEDO_SHARED_DATA, else
/// ../shared/data beside the repository), or None with a loud SKIPPED.
pub fn shared(rel: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("ALBEDO_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    if !dir.join("README.md").is_file() {
        eprintln!(
            "\n!!!!!!!!!! SKIPPED: shared LiDAR data not found at {} !!!!!!!!!!\n",
            dir.display()
        );
        return None;
    }
    Some(dir.join(rel))
}

/// `albedo roc FILE --score SCORE --truth classification --positive 2`'s
/// AUC: ground against the rest of an airborne scan.
pub fn ground_auc(file: &str, score: &str) -> f64 {
    let o = ok(&[
        "roc",
        file,
        "--score",
        score,
        "--truth",
        "classification",
        "--positive",
        "2",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("roc json");
    v["auc"].as_f64().expect("auc")
}

/// A field of a file albedo wrote, as f64 (NaN where missing).
pub fn field_of(path: &str, name: &str) -> Vec<f64> {
    let c = albedo::io::read(path, &Default::default()).unwrap().cloud;
    c.field(name).expect(name).data.to_f64_vec()
}
