//! Fetches the three.js build that `albedo view` embeds in its pages, from
//! the npm registry, at the version `viewer/package-lock.json` pins (with
//! its integrity hash), into OUT_DIR: `npm ci` once per build folder.
//! `ALBEDO_THREE_DIR` may name an unpacked `three` package instead (an
//! offline build). Where neither works the library still builds, without
//! the viewer, and says so: `albedo view` then explains what is missing.

use std::path::{Path, PathBuf};
use std::process::Command;

const FILES: [(&str, &str); 3] = [
    ("build/three.module.min.js", "three.module.min.js"),
    ("examples/jsm/controls/OrbitControls.js", "OrbitControls.js"),
    ("LICENSE", "three-LICENSE"),
];

fn main() {
    println!("cargo:rustc-check-cfg=cfg(albedo_viewer)");
    println!("cargo:rerun-if-changed=viewer/package.json");
    println!("cargo:rerun-if-changed=viewer/package-lock.json");
    println!("cargo:rerun-if-env-changed=ALBEDO_THREE_DIR");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    match three_package(&out).and_then(|dir| copy_files(&dir, &out)) {
        Ok(()) => println!("cargo:rustc-cfg=albedo_viewer"),
        Err(why) => println!(
            "cargo:warning=albedo view is left out of this build: {why} (install Node.js and npm, or set ALBEDO_THREE_DIR to an unpacked three@0.170.0)"
        ),
    }
}

/// The folder of the `three` package: ALBEDO_THREE_DIR, else installed by
/// `npm ci` under OUT_DIR.
fn three_package(out: &Path) -> Result<PathBuf, String> {
    if let Some(dir) = std::env::var_os("ALBEDO_THREE_DIR") {
        return Ok(PathBuf::from(dir));
    }
    let work = out.join("viewer");
    let installed = work.join("node_modules/three");
    let lock = Path::new("viewer/package-lock.json");
    let same_lock = std::fs::read(work.join("package-lock.json")).ok() == std::fs::read(lock).ok();
    if installed.join("package.json").exists() && same_lock {
        return Ok(installed);
    }
    std::fs::create_dir_all(&work).map_err(|e| format!("{}: {e}", work.display()))?;
    for f in ["package.json", "package-lock.json"] {
        std::fs::copy(Path::new("viewer").join(f), work.join(f))
            .map_err(|e| format!("viewer/{f}: {e}"))?;
    }
    let status = Command::new("npm")
        .args([
            "ci",
            "--ignore-scripts",
            "--no-audit",
            "--no-fund",
            "--loglevel=error",
        ])
        .current_dir(&work)
        .status()
        .map_err(|e| format!("npm could not be run: {e}"))?;
    if !status.success() {
        return Err(format!("npm ci failed in {} ({status})", work.display()));
    }
    Ok(installed)
}

fn copy_files(dir: &Path, out: &Path) -> Result<(), String> {
    for (from, to) in FILES {
        std::fs::copy(dir.join(from), out.join(to))
            .map_err(|e| format!("{}: {e}", dir.join(from).display()))?;
    }
    Ok(())
}
