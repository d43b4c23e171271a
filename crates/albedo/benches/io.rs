//! Read and write speed, in points per second, for each format.
//!
//! `cargo bench -p albedo --bench io` writes a synthetic terrestrial-style
//! cloud (x, y, z, intensity, RGB, ring, timestamp) of ALBEDO_BENCH_POINTS
//! points (default 1,000,000) in every format, reads it back, and prints the
//! rates. ALBEDO_BENCH_LAZ_POINTS (default 10,000,000) sets the size of the
//! separate large-LAZ read.

use albedo::io::{read, write, Encoding, Format, ReadOptions, WriteOptions};
use albedo::{FieldData, Intensity, PointCloud, Rgb, SensorOrigin};
use std::time::Instant;

fn synthetic(n: usize) -> PointCloud {
    // A deterministic scan-like cloud: points on a 20 m sphere-ish shell.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut rand = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut c = PointCloud::default();
    let mut intensity = Vec::with_capacity(n);
    let (mut r, mut g, mut b) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let mut ring = Vec::with_capacity(n);
    let mut time = Vec::with_capacity(n);
    for i in 0..n {
        let az = rand() * std::f64::consts::TAU;
        let el = (rand() - 0.5) * 1.2;
        let range = 2.0 + 40.0 * rand();
        c.x.push(range * el.cos() * az.cos());
        c.y.push(range * el.cos() * az.sin());
        c.z.push(range * el.sin());
        intensity.push((rand() * 65535.0) as u16);
        r.push((rand() * 255.0) as u16);
        g.push((rand() * 255.0) as u16);
        b.push((rand() * 255.0) as u16);
        ring.push((i % 128) as u16);
        time.push(i as f64 * 1e-6);
    }
    c.intensity = Some(Intensity::from_raw("intensity", &FieldData::U16(intensity)));
    c.rgb = Some(Rgb { r, g, b, bits: 8 });
    c.set_field("ring", FieldData::U16(ring));
    c.set_field("timestamp", FieldData::F64(time));
    c.origin = SensorOrigin::Single([0.0; 3]);
    c
}

fn rate(n: usize, secs: f64) -> String {
    format!("{:>8.2} M points/s", n as f64 / secs / 1e6)
}

fn main() {
    let n: usize = std::env::var("ALBEDO_BENCH_POINTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let big: usize = std::env::var("ALBEDO_BENCH_LAZ_POINTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000_000);
    // `cargo test --benches` runs this with --bench absent; keep that quick.
    if !std::env::args().any(|a| a == "--bench") {
        eprintln!("io bench: run with `cargo bench -p albedo --bench io`");
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let cloud = synthetic(n);
    println!(
        "albedo io bench: {n} points, {} threads",
        rayon::current_num_threads()
    );
    println!(
        "{:<24} {:>20} {:>20} {:>12}",
        "format", "write", "read", "file MiB"
    );
    let cases = [
        ("las", Format::Las, None),
        ("laz", Format::Laz, None),
        ("e57", Format::E57, None),
        ("ply binary", Format::Ply, Some(Encoding::Binary)),
        ("ply ascii", Format::Ply, Some(Encoding::Ascii)),
        ("pcd binary", Format::Pcd, Some(Encoding::Binary)),
        (
            "pcd binary_compressed",
            Format::Pcd,
            Some(Encoding::Compressed),
        ),
        ("kitti bin", Format::Kitti, None),
        ("csv", Format::Csv, None),
    ];
    for (k, (name, format, encoding)) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("bench{k}.{}", format.name()));
        let opts = WriteOptions {
            format: Some(format),
            encoding,
        };
        let t = Instant::now();
        write(&path, &cloud, &opts).expect("write");
        let w = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let back = read(
            &path,
            &ReadOptions {
                format: Some(format),
                ..Default::default()
            },
        )
        .expect("read");
        let r = t.elapsed().as_secs_f64();
        assert_eq!(back.cloud.len(), n);
        let mib = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0) as f64 / (1 << 20) as f64;
        println!(
            "{name:<24} {:>20} {:>20} {mib:>12.1}",
            rate(n, w),
            rate(n, r)
        );
        let _ = std::fs::remove_file(&path);
    }
    if big > 0 {
        let cloud = synthetic(big);
        let path = dir.path().join("big.laz");
        write(&path, &cloud, &WriteOptions::default()).expect("write laz");
        drop(cloud);
        let t = Instant::now();
        let back = read(&path, &ReadOptions::default()).expect("read laz");
        let secs = t.elapsed().as_secs_f64();
        println!(
            "read {big}-point LAZ: {secs:.2} s ({})",
            rate(back.cloud.len(), secs)
        );
    }
}
