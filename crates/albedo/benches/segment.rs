//! Region growing over the k-nearest-neighbour graph (issue 15), with
//! criterion: `segment::region_grow` at the defaults (k = 10, tolerance
//! from the k_d noise) on the synthetic room of the normals bench, walls of
//! four k_d with 2 % noise, at 1M and 2M points (ALBEDO_BENCH_SIZES).
//! Everything the CLI does between reading and writing: the Hilbert order,
//! the tree, the graph, the growing, the leftovers and the adjacency.
//!
//! `cargo bench -p albedo --bench segment`; the whole process against PCL's
//! RegionGrowing is `scripts/compare_region_growing.sh`.

use albedo::segment::{region_grow, RegionOptions};
use albedo::PointCloud;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

#[path = "support/room.rs"]
mod room;

/// Four k_d by quadrant with 2 % multiplicative noise (xorshift, fixed seed).
fn kd_of(cloud: &PointCloud) -> Vec<f32> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    (0..cloud.len())
        .map(|i| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = 1.0 + 0.02 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.46;
            let kd = [0.2, 0.35, 0.5, 0.8]
                [usize::from(cloud.x[i] > 2.0) + 2 * usize::from(cloud.y[i] > 1.0)];
            (kd * noise) as f32
        })
        .collect()
}

fn sizes() -> Vec<usize> {
    std::env::var("ALBEDO_BENCH_SIZES")
        .unwrap_or_else(|_| "1000000,2000000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect()
}

fn region_growing(c: &mut Criterion) {
    let mut group = c.benchmark_group("region_grow");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(15));
    for n in sizes() {
        let cloud = room::room_scan(n);
        let kd = kd_of(&cloud);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                let regions = region_grow(&cloud, &kd, None, None, &RegionOptions::default());
                assert!(regions.count >= 4, "{} segments", regions.count);
                regions
            })
        });
    }
    group.finish();
}

criterion_group!(benches, region_growing);
criterion_main!(benches);
