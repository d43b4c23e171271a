//! Tests of the neighbour search: block kNN against brute force, the
//! Hilbert order.

use super::*;
use crate::cloud::PointCloud;

/// A clustered cloud: dense patches far apart, so curve runs jump.
fn cloud(n: usize) -> PointCloud {
    let mut state = 12345u64;
    let mut u = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut c = PointCloud::default();
    for i in 0..n {
        let cluster = (i % 7) as f64 * 10.0;
        c.x.push(cluster + u());
        c.y.push(u() * 0.5);
        c.z.push(if i % 3 == 0 { u() * 0.01 } else { u() });
    }
    c
}

fn brute(idx: &KnnIndex, j: usize, k: usize) -> Vec<u32> {
    let p = idx.local[j];
    let mut all: Vec<(f32, u32)> = (0..idx.len() as u32)
        .map(|q| (dist2(&p, &idx.local[q as usize]), q))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.truncate(k);
    all.into_iter().map(|t| t.1).collect()
}

#[test]
fn block_knn_matches_brute_force() {
    let c = cloud(3000);
    let idx = KnnIndex::build(&c, |_| true);
    for (k, sorted) in [(1, true), (8, false), (16, true), (30, false), (100, true)] {
        let got: Vec<Vec<u32>> = idx.map_knn(k, sorted, || (), |_, _, nb| nb.to_vec());
        for (j, nb) in got.iter().enumerate() {
            assert_eq!(nb.len(), k);
            assert_eq!(nb[0] as usize, j, "query point first");
            let want = brute(&idx, j, k);
            let kth = |v: &[u32]| {
                v.iter()
                    .map(|&q| dist2(&idx.local[j], &idx.local[q as usize]))
                    .fold(0.0f32, f32::max)
            };
            // Same k-th distance (the sets agree up to ties at that distance).
            assert_eq!(kth(nb), kth(&want), "point {j}, k {k}");
            if sorted {
                let d: Vec<f32> = nb
                    .iter()
                    .map(|&q| dist2(&idx.local[j], &idx.local[q as usize]))
                    .collect();
                assert!(
                    d.windows(2).all(|w| w[0] <= w[1]) || d[0] == 0.0,
                    "point {j}: not sorted"
                );
            }
        }
    }
}

/// The curve visits every cell of a 16³ grid once, each step to a face
/// neighbour; eight lanes at a time give the same keys as one.
#[test]
fn the_neighbour_table_holds_each_points_k_nearest_but_itself() {
    let c = cloud(3000);
    let idx = KnnIndex::build(&c, |_| true);
    let k = 7;
    let table = idx.knn_table(k, false);
    assert_eq!(table.len(), idx.len() * k);
    for j in (0..idx.len()).step_by(97) {
        let mut row = table[j * k..(j + 1) * k].to_vec();
        let mut want: Vec<u32> = brute(&idx, j, k + 1)
            .into_iter()
            .filter(|&q| q as usize != j)
            .take(k)
            .collect();
        row.sort_unstable();
        want.sort_unstable();
        assert_eq!(row, want, "point {j}");
    }
}

#[test]
fn hilbert_steps_between_face_neighbours() {
    let bits = 4;
    let side = 1u32 << bits;
    let mut cells: Vec<(u64, [u32; 3])> = Vec::new();
    for x in 0..side {
        for y in 0..side {
            for z in 0..side {
                let one = hilbert_lanes([[x], [y], [z]], bits)[0];
                let eight = hilbert_lanes([[x; 8], [y; 8], [z; 8]], bits);
                assert!(eight.iter().all(|&h| h == one));
                cells.push((one, [x, y, z]));
            }
        }
    }
    cells.sort();
    let keys: Vec<u64> = cells.iter().map(|c| c.0).collect();
    assert_eq!(keys, (0..(side as u64).pow(3)).collect::<Vec<_>>());
    for w in cells.windows(2) {
        let step: u32 = (0..3).map(|a| w[0].1[a].abs_diff(w[1].1[a])).sum();
        assert_eq!(step, 1, "{:?} -> {:?}", w[0], w[1]);
    }
}

#[test]
fn neighbours_come_out_the_same_on_every_run() {
    // Which blocks a worker takes depends on the scheduling; the rows,
    // their order included, must not (they once differed in a few of
    // 200,000: a block's search margin came from the worker's last block).
    let c = cloud(200_000);
    let idx = KnnIndex::build(&c, |_| true);
    let first = idx.knn_table(10, false);
    let rows = |_: &mut (), _: usize, ids: &[u32]| ids.to_vec();
    let listed = idx.map_knn(11, false, || (), rows);
    for _ in 0..4 {
        assert!(idx.knn_table(10, false) == first);
        assert!(idx.map_knn(11, false, || (), rows) == listed);
    }
}

#[test]
fn runs_are_the_maximal_stretches_of_needed_points() {
    let need = |j: usize| ![0, 3, 4, 8].contains(&j);
    let got: Vec<_> = runs(0..10, &need).collect();
    assert_eq!(got, vec![1..3, 5..8, 9..10]);
    assert_eq!(runs(3..5, &need).count(), 0);
}

/// The bounded nearest query is the brute-force nearest within the radius
/// (ties by position), and nothing where no point lies that close: for
/// points of the cloud, points between its clusters, and points far off.
#[test]
fn nearest_within_is_the_brute_force_nearest_inside_the_radius() {
    let c = cloud(2000);
    let idx = KnnIndex::build(&c, |_| true);
    let queries: Vec<[f64; 3]> = (0..300)
        .map(|i| {
            let t = i as f64;
            [
                (t * 0.37) % 75.0 - 2.0,
                (t * 0.011) % 0.7,
                (t * 0.029) % 1.1,
            ]
        })
        .chain([[1e6, 0.0, 0.0], [f64::NAN, 0.0, 0.0]])
        .collect();
    for radius in [0.0, 0.02, 0.3, 5.0] {
        for p in &queries {
            let got = idx.nearest_within(*p, radius);
            let local = [
                (p[0] - idx.centre[0]) as f32,
                (p[1] - idx.centre[1]) as f32,
                (p[2] - idx.centre[2]) as f32,
            ];
            let want = (0..idx.len() as u32)
                .map(|q| (dist2(&local, &idx.local[q as usize]), q))
                .filter(|(d, _)| *d <= (radius * radius) as f32)
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            match (got, want) {
                (None, None) => {}
                (Some((j, d)), Some((d2, q))) if p.iter().all(|v| v.is_finite()) => {
                    assert_eq!(j as u32, q, "{p:?} r {radius}");
                    assert!((d - (d2 as f64).sqrt()).abs() < 1e-6, "{d} {d2}");
                }
                other => panic!("{p:?} r {radius}: {other:?}"),
            }
        }
    }
    assert_eq!(
        KnnIndex::build(&c, |_| false).nearest_within([0.0; 3], 1.0),
        None
    );
}
