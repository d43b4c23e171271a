//! k-nearest-neighbour search with `kiddo`, over points sorted along a
//! Morton (Z-order) curve so that consecutive queries touch nearby memory.

use crate::cloud::PointCloud;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZeroUsize;

/// A k-d tree over the valid points of a cloud, in Morton order.
pub struct KnnIndex {
    tree: ImmutableKdTree<f32, 3>,
    /// `sorted[j]` is the cloud index of the j-th point in Morton order.
    pub sorted: Vec<u32>,
    /// Positions relative to `centre`, in Morton order (f32 is enough for
    /// search once the georeferenced offset is removed).
    pub local: Vec<[f32; 3]>,
    pub centre: [f64; 3],
}

/// Spreads the low 21 bits of `v` to every third bit.
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f00000000ffff;
    x = (x | (x << 16)) & 0x1f0000ff0000ff;
    x = (x | (x << 8)) & 0x100f00f00f00f00f;
    x = (x | (x << 4)) & 0x10c30c30c30c30c3;
    x = (x | (x << 2)) & 0x1249249249249249;
    x
}

impl KnnIndex {
    /// Builds the index over the points for which `keep(i)` is true.
    pub fn build(cloud: &PointCloud, keep: impl Fn(usize) -> bool + Sync) -> KnnIndex {
        use rayon::prelude::*;
        let n = cloud.len();
        let (lo, hi) = cloud.bounds().unwrap_or(([0.0; 3], [0.0; 3]));
        let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0];
        let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f64, f64::max).max(1e-9);
        let q = ((1u64 << 21) - 1) as f64 / extent;
        let mut keyed: Vec<(u64, u32)> = (0..n)
            .into_par_iter()
            .filter(|&i| keep(i))
            .map(|i| {
                let c = |v: f64, k: usize| ((v - lo[k]) * q).clamp(0.0, ((1u64 << 21) - 1) as f64) as u64;
                let code =
                    spread(c(cloud.x[i], 0)) | (spread(c(cloud.y[i], 1)) << 1) | (spread(c(cloud.z[i], 2)) << 2);
                (code, i as u32)
            })
            .collect();
        keyed.par_sort_unstable();
        let sorted: Vec<u32> = keyed.into_iter().map(|(_, i)| i).collect();
        let local: Vec<[f32; 3]> = sorted
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                [
                    (cloud.x[i] - centre[0]) as f32,
                    (cloud.y[i] - centre[1]) as f32,
                    (cloud.z[i] - centre[2]) as f32,
                ]
            })
            .collect();
        let tree = ImmutableKdTree::new_from_slice(&local).unwrap_or_else(|_| ImmutableKdTree::default());
        KnnIndex {
            tree,
            sorted,
            local,
            centre,
        }
    }

    pub fn len(&self) -> usize {
        self.sorted.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sorted.is_empty()
    }

    /// The `k` nearest points to the j-th sorted point (itself included), as
    /// sorted positions, nearest first, appended to `out`.
    pub fn nearest(&self, j: usize, k: usize, out: &mut Vec<u32>) {
        out.clear();
        let Some(k) = NonZeroUsize::new(k.min(self.len())) else {
            return;
        };
        let found = self
            .tree
            .query(&self.local[j])
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute();
        out.extend(found.iter().map(|r| r.item as u32));
    }
}
