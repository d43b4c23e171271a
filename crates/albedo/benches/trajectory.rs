//! Trajectory reconstruction speed on a real airborne file.
//!
//! `cargo bench -p albedo --bench trajectory` reconstructs the flight line
//! of the shared `las_als/autzen_trim.laz` (110,000 points, about 9,000
//! multi-return pulses; ALBEDO_SHARED_DATA or ../shared/data) ten times and
//! prints the median time (target: at most 1 s).

use albedo::geometry::trajectory::{reconstruct, TrajectoryOptions};
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        eprintln!("trajectory bench: run with `cargo bench -p albedo --bench trajectory`");
        return;
    }
    let dir = std::env::var_os("ALBEDO_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    let path = dir.join("las_als/autzen_trim.laz");
    if !path.is_file() {
        eprintln!(
            "\n!!!!!!!!!! SKIPPED: {} not found !!!!!!!!!!\n",
            path.display()
        );
        return;
    }
    let cloud = albedo::io::read(&path, &Default::default())
        .expect("read autzen_trim.laz")
        .cloud;
    let mut times = Vec::new();
    let mut pulses = 0;
    for _ in 0..10 {
        let t = Instant::now();
        let (tracks, _) = reconstruct(&cloud, &TrajectoryOptions::default()).expect("trajectory");
        times.push(t.elapsed().as_secs_f64());
        pulses = tracks.iter().map(|t| t.pulses).sum();
    }
    times.sort_by(f64::total_cmp);
    println!(
        "trajectory of autzen_trim.laz: {} points, {pulses} multi-return pulses used, median {:.4} s over 10 runs (min {:.4} s; target ≤ 1 s), {} threads",
        cloud.len(),
        times[times.len() / 2],
        times[0],
        rayon::current_num_threads()
    );
}
