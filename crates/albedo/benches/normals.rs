//! Normal estimation speed and memory, in points per second.
//!
//! `cargo bench -p albedo --bench normals` scans a synthetic 20 × 12 × 4 m
//! room (walls, floor, ceiling and a pillar; 4 mm range noise) with a
//! terrestrial scanner at 1M and 10M points (ALBEDO_BENCH_SIZES=1000000,...),
//! and times `estimate_normals` + `range_and_incidence` at k = 16 and k = 30
//! (ALBEDO_BENCH_KS). Memory is the peak resident growth over the cloud.

use albedo::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use std::time::Instant;

#[path = "support/room.rs"]
mod room;
use room::room_scan;

fn status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        eprintln!("normals bench: run with `cargo bench -p albedo --bench normals`");
        return;
    }
    let list = |var: &str, default: &str| -> Vec<usize> {
        std::env::var(var)
            .unwrap_or_else(|_| default.into())
            .split(',')
            .filter_map(|s| s.trim().parse().ok())
            .collect()
    };
    let sizes = list("ALBEDO_BENCH_SIZES", "1000000,10000000");
    let ks = list("ALBEDO_BENCH_KS", "16,30");
    println!(
        "albedo normals bench, {} threads",
        rayon::current_num_threads()
    );
    println!(
        "{:>10} {:>5} {:>10} {:>18} {:>16}",
        "points", "k", "seconds", "points/s", "bytes/point"
    );
    for &n in &sizes {
        let cloud = room_scan(n);
        for &k in &ks {
            let _ = std::fs::write("/proc/self/clear_refs", "5");
            let base = status_kib("VmRSS:").unwrap_or(0);
            let t = Instant::now();
            let options = NormalOptions {
                k: Some(k),
                ..Default::default()
            };
            let normals = estimate_normals(&cloud, &options, &|_| {}).expect("normals");
            let geometry = range_and_incidence(&cloud, &normals);
            let secs = t.elapsed().as_secs_f64();
            let peak = status_kib("VmHWM:").unwrap_or(0);
            let per_point = (peak.saturating_sub(base) * 1024) as f64 / n as f64;
            assert_eq!(geometry.facing_away, 0);
            println!(
                "{n:>10} {k:>5} {secs:>10.2} {:>18.0} {per_point:>16.1}",
                n as f64 / secs
            );
        }
    }
}
