//! The whole reflectance stage in points per second: geometry (adaptive
//! normals, range, incidence) and the k_d map (bilateral weighted fit of
//! k_d and, where the angles allow, k_s; and with eleven material
//! signatures).
//!
//! `cargo bench -p albedo --bench reflectance` scans the synthetic room of
//! the normals bench at 1M and 10M points (ALBEDO_BENCH_SIZES), with walls
//! of four reflectances, Z_att = 40 / (r² + 20) and 2 % intensity noise.

use albedo::geometry::{estimate_normals, range_and_incidence, NormalOptions};
use albedo::reflectance::{kd_map, Attenuation, KdOptions, Signature};
use albedo::{FieldData, Intensity};
use std::time::Instant;

#[path = "support/room.rs"]
mod room;
use room::room_scan;

fn status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The eleven materials of the simulator's library, as signatures.
fn signatures() -> Vec<Signature> {
    let mut specs = albedo::simulate::presets::materials();
    specs.extend(albedo::simulate::presets::outdoor_materials());
    specs
        .iter()
        .filter_map(|m| {
            let e = albedo::reflectance::materials::MaterialEntry {
                name: m.name.clone(),
                model: m.model.clone(),
                kd: m.kd,
                ks: m.ks,
                n: m.n,
                m: m.m,
                b: m.b,
                sigma: m.sigma,
                best: true,
                ..Default::default()
            };
            Signature::from_entry(&e)
        })
        .collect()
}

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        eprintln!("reflectance bench: run with `cargo bench -p albedo --bench reflectance`");
        return;
    }
    let sizes: Vec<usize> = std::env::var("ALBEDO_BENCH_SIZES")
        .unwrap_or_else(|_| "1000000,10000000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let attenuation = Attenuation::InverseSquare {
        a: 40.0,
        near: 20.0,
    };
    let sigs = signatures();
    println!(
        "albedo reflectance bench, {} threads",
        rayon::current_num_threads()
    );
    println!(
        "{:>10} {:>28} {:>9} {:>14} {:>12}",
        "points", "stage", "seconds", "points/s", "bytes/point"
    );
    for &n in &sizes {
        let mut cloud = room_scan(n);
        let _ = std::fs::write("/proc/self/clear_refs", "5");
        let base = status_kib("VmRSS:").unwrap_or(0);
        let t = Instant::now();
        let normals =
            estimate_normals(&cloud, &NormalOptions::default(), &|_| {}).expect("normals");
        let g = range_and_incidence(&cloud, &normals);
        let t_geometry = t.elapsed().as_secs_f64();
        // Walls of four reflectances (by quadrant), Lambertian, 2 % noise.
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let raw: Vec<f32> = (0..n)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = 1.0 + 0.02 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.46;
                let kd = [0.2, 0.35, 0.5, 0.8]
                    [usize::from(cloud.x[i] > 2.0) + 2 * usize::from(cloud.y[i] > 1.0)];
                let cos = (g.incidence_deg[i] as f64).to_radians().cos();
                (attenuation.evaluate(g.range[i] as f64) * kd * cos * noise).clamp(0.0, 1.0) as f32
            })
            .collect();
        cloud.intensity = Some(Intensity::from_raw("intensity", &FieldData::F32(raw)));
        for (stage, options) in [
            ("k_d map (blinn-phong n=20)", KdOptions::default()),
            (
                "k_d map (11 signatures)",
                KdOptions {
                    signatures: sigs.clone(),
                    ..Default::default()
                },
            ),
        ] {
            let t = Instant::now();
            let map = kd_map(
                &cloud,
                &g.range,
                &g.incidence_deg,
                &attenuation,
                &options,
                &|_| {},
            );
            let secs = t.elapsed().as_secs_f64();
            let peak = status_kib("VmHWM:").unwrap_or(0);
            let per_point = (peak.saturating_sub(base) * 1024) as f64 / n as f64;
            assert!(map.with_kd > n / 2, "{} of {n} with kd", map.with_kd);
            println!(
                "{n:>10} {stage:>28} {secs:>9.2} {:>14.0} {per_point:>12.1}",
                n as f64 / secs
            );
            if options.signatures.is_empty() {
                println!(
                    "{n:>10} {:>28} {:>9.2} {:>14.0}",
                    "geometry + k_d map",
                    t_geometry + secs,
                    n as f64 / (t_geometry + secs)
                );
            }
        }
        println!(
            "{n:>10} {:>28} {t_geometry:>9.2} {:>14.0}",
            "geometry (adaptive normals)",
            n as f64 / t_geometry
        );
        // The same with fixed-k normals (`--k-normals 16`), much faster.
        let t = Instant::now();
        let fixed = NormalOptions {
            k: Some(16),
            ..Default::default()
        };
        let normals = estimate_normals(&cloud, &fixed, &|_| {}).expect("normals");
        let g16 = range_and_incidence(&cloud, &normals);
        let map = kd_map(
            &cloud,
            &g16.range,
            &g16.incidence_deg,
            &attenuation,
            &KdOptions::default(),
            &|_| {},
        );
        let secs = t.elapsed().as_secs_f64();
        assert!(map.with_kd > n / 2);
        println!(
            "{n:>10} {:>28} {secs:>9.2} {:>14.0}",
            "geometry k=16 + k_d map",
            n as f64 / secs
        );
    }
}
