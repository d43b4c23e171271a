//! Normal estimation speed and memory, in points per second.
//!
//! `cargo bench -p albedo --bench normals` scans a synthetic 20 × 12 × 4 m
//! room (walls, floor, ceiling and a pillar; 4 mm range noise) with a
//! terrestrial scanner at 1M and 10M points (ALBEDO_BENCH_SIZES=1000000,...),
//! and times `estimate_normals` + `range_and_incidence` at k = 16 and k = 30
//! (ALBEDO_BENCH_KS). Memory is the peak resident growth over the cloud.

use albedo::geometry::{estimate_normals, range_and_incidence, NormalOptions};

use albedo::{PointCloud, SensorOrigin};
use std::time::Instant;

/// Casts `n` rays from (0, 0, 1.5) into an axis-aligned room with a pillar.
pub fn room_scan(n: usize) -> PointCloud {
    let (lo, hi) = ([-8.0, -5.0, 0.0], [12.0, 7.0, 4.0]);
    let origin = [0.0, 0.0, 1.5];
    let rows = ((n as f64 / 2.0).sqrt()).round().max(1.0) as usize;
    let cols = n.div_ceil(rows);
    let mut c = PointCloud {
        x: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        z: Vec::with_capacity(n),
        origin: SensorOrigin::Single(origin),
        ..Default::default()
    };
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut gauss = move || {
        let mut u = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        };
        let (a, b) = (u().max(1e-300), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    'outer: for r in 0..rows {
        let el = -1.2 + 2.4 * (r as f64 + 0.5) / rows as f64;
        for k in 0..cols {
            if c.x.len() == n {
                break 'outer;
            }
            let az = std::f64::consts::TAU * (k as f64 + 0.5) / cols as f64;
            let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            // Exit distance from inside the room box.
            let mut t = f64::INFINITY;
            for a in 0..3 {
                if d[a].abs() > 1e-12 {
                    let bound = if d[a] > 0.0 { hi[a] } else { lo[a] };
                    t = t.min((bound - origin[a]) / d[a]);
                }
            }
            // A 1 m square pillar centred at (4, 2).
            let (px, py, h) = (4.0, 2.0, 0.5);
            for (axis, sign) in [(0usize, -1.0), (0, 1.0), (1, -1.0), (1, 1.0)] {
                let plane = if axis == 0 {
                    px + sign * h
                } else {
                    py + sign * h
                };
                if d[axis].abs() > 1e-12 {
                    let s = (plane - origin[axis]) / d[axis];
                    let other = 1 - axis;
                    let q = origin[other] + s * d[other];
                    let centre = if other == 0 { px } else { py };
                    if s > 0.0 && s < t && (q - centre).abs() <= h {
                        t = s;
                    }
                }
            }
            let t = t + 0.004 * gauss();
            c.x.push(origin[0] + t * d[0]);
            c.y.push(origin[1] + t * d[1]);
            c.z.push(origin[2] + t * d[2]);
        }
    }
    c
}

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
