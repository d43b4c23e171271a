//! k-nearest-neighbour search with `kiddo`, over points sorted along a
//! Hilbert curve so that consecutive queries touch nearby memory. (A Morton
//! curve was used first: its runs jump between distant cells at every
//! power-of-two boundary, so blocks were elongated and gathered more
//! candidates; the Hilbert order measured ~15 % faster at 1M points and 30
//! bytes a point leaner.)
//!
//! All-points kNN runs block by block: a run of consecutive Hilbert-ordered
//! points is spatially compact, so one `kiddo` radius query around a block
//! of 64 gathers candidates for all of them; each sub-block of 16 keeps the
//! candidates in its own smaller ball, and each point's k nearest are picked
//! from those by brute force. (One query per 16 points spent a fifth of the
//! time in the tree; per 64 with the sub-block filter, 10M normals at k = 16
//! took 6.4 s instead of 6.8.) A point's result is exact when the ball of its
//! k-th distance lies inside the candidate ball; the rare point for which it
//! does not is answered by its own `kiddo` query. This is several times
//! faster than one tree query per point, and gives the same neighbours.

use crate::cloud::PointCloud;
use kiddo::SquaredEuclidean;

/// An immutable tree with flat leaf storage: the fastest of kiddo's layouts
/// measured here, and the leanest (the arena layout took ~50 bytes a point
/// more once touched). Leaves of 64: one level fewer to build than 32
/// (10M points: 0.60 s instead of 0.66), and the block queries no slower.
type Tree = kiddo::KdTree<f32, u32, kiddo::Eytzinger, kiddo::FlatVec<f32, u32, 3, 64>, 3, 64>;
use std::num::NonZeroUsize;

mod select;
use select::{ball, dist2, nearest_k, pack, packed_distance};

/// The bounds and size of the whole cloud a part (a tile) belongs to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub bounds: ([f64; 3], [f64; 3]),
    pub points: usize,
}

/// A k-d tree over the valid points of a cloud, in Hilbert order.
pub struct KnnIndex {
    tree: Tree,
    /// `sorted[j]` is the cloud index of the j-th point in Hilbert order.
    pub sorted: Vec<u32>,
    /// Positions relative to `centre`, in Hilbert order (f32 is enough for
    /// search once the georeferenced offset is removed).
    pub local: Vec<[f32; 3]>,
    pub centre: [f64; 3],
    /// The curve's grid: (low corner, cells per unit, bits per axis).
    grid: ([f64; 3], f64, u32),
}

/// Points searched together with one tree query.
const BLOCK: usize = 64;
/// Blocks done in turn by one worker (the unit of parallel work): a
/// block's search margin comes from the block before it within a group.
const GROUP: usize = 64;

/// Per-worker buffers for block kNN: no allocation per point.
#[derive(Default)]
struct BlockScratch {
    /// Candidates of the whole block, from one tree query…
    block: Candidates,
    /// …and those of the current sub-block, filtered from them.
    cand: Candidates,
    top: Vec<u64>,
    dist: Vec<f32>,
    /// The previous point's k-th squared distance.
    hint: f32,
    ids: Vec<u32>,
    /// (end of the last block, k-th distance of its last point).
    last_dk: Option<(usize, f32)>,
}

impl BlockScratch {
    /// Forgets the previous block: at the start of each group of blocks,
    /// so that results do not depend on which groups a worker took.
    fn forget(&mut self) {
        self.hint = 0.0;
        self.last_dk = None;
    }
}

/// The maximal runs of consecutive positions in `range` with `need`.
fn runs<'a>(
    range: std::ops::Range<usize>,
    need: &'a (dyn Fn(usize) -> bool + Sync),
) -> impl Iterator<Item = std::ops::Range<usize>> + 'a {
    let end = range.end;
    let mut a = range.start;
    std::iter::from_fn(move || {
        while a < end && !need(a) {
            a += 1;
        }
        if a >= end {
            return None;
        }
        let start = a;
        while a < end && need(a) {
            a += 1;
        }
        Some(start..a)
    })
}

/// Candidate neighbours of a block, as a struct of arrays.
#[derive(Default)]
struct Candidates {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    ids: Vec<u32>,
}

impl Candidates {
    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.ids.clear();
    }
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

/// The 3D Hilbert indices of `L` points of `bits`-bit coordinates (≤ 21;
/// Skilling, "Programming the Hilbert curve", 2004), `x[axis][lane]`: its
/// runs are more compact than a Z-order's, which jumps between distant
/// cells at every power-of-two boundary.
///
/// Branch-free (masks instead of ifs: the bits are random, so branches were
/// mispredicted half the time) and lane by lane, so that the compiler keeps
/// several points' long dependency chains in flight at once (SIMD): one
/// point at a time took 58 ns, latency-bound.
// Lane-wise indexing across the three axes is the point here.
#[allow(clippy::needless_range_loop)]
fn hilbert_lanes<const L: usize>(mut x: [[u32; L]; 3], bits: u32) -> [u64; L] {
    let set = |v: u32, q: u32| 0u32.wrapping_sub(u32::from(v & q != 0));
    let m = 1u32 << (bits - 1);
    // Inverse undo of the rotations and reflections.
    let mut q = m;
    while q > 1 {
        let p = q - 1;
        for l in 0..L {
            // Axis 0: invert the low bits when its bit is set (else a no-op swap).
            x[0][l] ^= p & set(x[0][l], q);
        }
        for i in 1..3 {
            for l in 0..L {
                let invert = set(x[i][l], q);
                // Exchange the low bits of x[0] and x[i] when the bit is clear.
                let t = (x[0][l] ^ x[i][l]) & p & !invert;
                x[0][l] ^= (p & invert) ^ t;
                x[i][l] ^= t;
            }
        }
        q >>= 1;
    }
    let mut out = [0u64; L];
    for l in 0..L {
        // Gray encode.
        x[1][l] ^= x[0][l];
        x[2][l] ^= x[1][l];
        let mut t = 0;
        let mut q = m;
        while q > 1 {
            t ^= (q - 1) & set(x[2][l], q);
            q >>= 1;
        }
        let [a, b, c] = [x[0][l] ^ t, x[1][l] ^ t, x[2][l] ^ t];
        // The transposed index, interleaved with axis 0 most significant.
        out[l] = (spread(a as u64) << 2) | (spread(b as u64) << 1) | spread(c as u64);
    }
    out
}

/// Hilbert keys of the points `start..start + out.len()`, eight at a time;
/// `key(i, h)` packs point i's index `h` (or marks it dropped).
#[allow(clippy::needless_range_loop)]
fn hilbert_keys<T>(
    cell: &(impl Fn(usize) -> [u32; 3] + Sync),
    bits: u32,
    start: usize,
    out: &mut [T],
    key: &impl Fn(usize, u64) -> T,
) {
    const L: usize = 8;
    for (c, out) in out.chunks_mut(L).enumerate() {
        let base = start + c * L;
        let mut x = [[0u32; L]; 3];
        for l in 0..out.len() {
            let v = cell(base + l);
            for a in 0..3 {
                x[a][l] = v[a];
            }
        }
        let h = hilbert_lanes(x, bits);
        for (l, o) in out.iter_mut().enumerate() {
            *o = key(base + l, h[l]);
        }
    }
}

impl KnnIndex {
    /// Builds the index over the points for which `keep(i)` is true.
    pub fn build(cloud: &PointCloud, keep: impl Fn(usize) -> bool + Sync) -> KnnIndex {
        Self::build_about(cloud, keep, None)
    }

    /// Like [`build`](Self::build), in the frame of a larger cloud this
    /// one is a part of (default: its own). A tile given the whole cloud's
    /// frame rounds its coordinates to f32 alike and orders its points
    /// alike along the curve, so that ties between equally distant
    /// neighbours are broken alike: its neighbours are the whole cloud's.
    pub fn build_about(
        cloud: &PointCloud,
        keep: impl Fn(usize) -> bool + Sync,
        frame: Option<&Frame>,
    ) -> KnnIndex {
        use rayon::prelude::*;
        let n = cloud.len();
        let (lo, hi) = match frame {
            Some(f) => f.bounds,
            None => cloud.bounds().unwrap_or(([0.0; 3], [0.0; 3])),
        };
        let centre = [
            (lo[0] + hi[0]) / 2.0,
            (lo[1] + hi[1]) / 2.0,
            (lo[2] + hi[2]) / 2.0,
        ];
        let extent = (0..3)
            .map(|k| hi[k] - lo[k])
            .fold(0.0f64, f64::max)
            .max(1e-9);
        // Below 2^25 points the key and the index pack into one u64 (13
        // bits an axis: 8192 cells across the extent, fine enough for
        // locality), which sorts about twice as fast as (u64, u32) pairs.
        const INDEX_BITS: u32 = 25;
        let packed = frame.map_or(n, |f| f.points.max(n)) < (1usize << INDEX_BITS);
        let bits = if packed { 13 } else { 21 };
        let top = ((1u64 << bits) - 1) as f64;
        let q = top / extent;
        let cell = |i: usize| {
            let c = |v: f64, k: usize| ((v - lo[k]) * q).clamp(0.0, top) as u32;
            [c(cloud.x[i], 0), c(cloud.y[i], 1), c(cloud.z[i], 2)]
        };
        // Keys for every point, in place (dropped points sort last and are
        // cut off): an indexed collect, not a filtered one that gathers
        // pieces and copies them.
        fn keyed<T: Ord + Copy + Send + Sync>(
            n: usize,
            cell: &(impl Fn(usize) -> [u32; 3] + Sync),
            bits: u32,
            key: impl Fn(usize, u64) -> T + Sync,
            dropped: T,
        ) -> Vec<T> {
            use rayon::prelude::*;
            const CHUNK: usize = 4096;
            let mut keyed = crate::cloud::filled(n, dropped);
            keyed
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, out)| hilbert_keys(cell, bits, c * CHUNK, out, &key));
            keyed.par_sort_unstable();
            let kept = keyed.partition_point(|&k| k < dropped);
            keyed.truncate(kept);
            keyed
        }
        let sorted: Vec<u32> = if packed {
            let keyed = keyed(
                n,
                &cell,
                bits,
                |i, h| {
                    if keep(i) {
                        (h << INDEX_BITS) | i as u64
                    } else {
                        u64::MAX
                    }
                },
                u64::MAX,
            );
            crate::timing::mark("hilbert sort");
            keyed
                .into_par_iter()
                .map(|k| (k & ((1 << INDEX_BITS) - 1)) as u32)
                .collect()
        } else {
            let keyed = keyed(
                n,
                &cell,
                bits,
                |i, h| {
                    if keep(i) {
                        (h, i as u32)
                    } else {
                        (u64::MAX, u32::MAX)
                    }
                },
                (u64::MAX, u32::MAX),
            );
            keyed.into_par_iter().map(|(_, i)| i).collect()
        };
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
        crate::timing::mark("local copy");
        let tree = Tree::new_from_slice_parallel(&local).unwrap_or_else(|_| Tree::default());
        crate::timing::mark("kd-tree");
        KnnIndex {
            tree,
            sorted,
            local,
            centre,
            grid: (lo, q, bits),
        }
    }

    /// The Hilbert key of every indexed point, in the index's order
    /// (ascending), on the grid the order was made on: a key's leading
    /// 3·l bits name the octree cell of level l that holds the point.
    pub(crate) fn keys_in_order(&self, cloud: &PointCloud) -> (Vec<u64>, u32) {
        use rayon::prelude::*;
        let (lo, q, bits) = self.grid;
        let top = ((1u64 << bits) - 1) as f64;
        let cell = |j: usize| {
            let i = self.sorted[j] as usize;
            let c = |v: f64, k: usize| ((v - lo[k]) * q).clamp(0.0, top) as u32;
            [c(cloud.x[i], 0), c(cloud.y[i], 1), c(cloud.z[i], 2)]
        };
        const CHUNK: usize = 4096;
        let mut keys = vec![0u64; self.len()];
        keys.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, out)| hilbert_keys(&cell, bits, c * CHUNK, out, &|_, h| h));
        (keys, bits)
    }

    pub fn len(&self) -> usize {
        self.sorted.len()
    }

    /// Frees the tree and keeps only the Hilbert order (cloud indices).
    pub fn into_order(self) -> Vec<u32> {
        self.sorted
    }

    pub fn is_empty(&self) -> bool {
        self.sorted.is_empty()
    }

    /// The indexed point nearest to `p` (a position in the cloud's frame,
    /// from this cloud or another) within `radius`: its sorted position and
    /// distance; None where no indexed point lies that close. Bounded, a
    /// query whose point has nothing near prunes at once, where an
    /// unbounded nearest-one search walks on to the nearest point however
    /// far (the tie search of a joint calibration and `albedo compare` ask
    /// this of every point, many of them off the other scan's surfaces:
    /// 8 % of a 500k-point pair's joint run). Streamed, so no result
    /// vector per call. Of points equally near, the lowest position.
    pub fn nearest_within(&self, p: [f64; 3], radius: f64) -> Option<(usize, f64)> {
        if self.is_empty() || radius.is_nan() || radius < 0.0 || !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        let q = [
            (p[0] - self.centre[0]) as f32,
            (p[1] - self.centre[1]) as f32,
            (p[2] - self.centre[2]) as f32,
        ];
        if radius.is_infinite() {
            let nn = self
                .tree
                .query(&q)
                .nearest_one::<SquaredEuclidean<f32>>()
                .execute();
            return nn
                .distance
                .is_finite()
                .then(|| (nn.item as usize, (nn.distance as f64).sqrt()));
        }
        let r2 = (radius * radius) as f32;
        let mut best: Option<(f32, u32)> = None;
        self.tree
            .query(&q)
            .within::<SquaredEuclidean<f32>>(r2)
            .unsorted()
            .visit(|hit| {
                let better = best.is_none_or(|(d, i)| (hit.distance, hit.item) < (d, i));
                if better {
                    best = Some((hit.distance, hit.item));
                }
            });
        best.map(|(d, i)| (i as usize, (d as f64).sqrt()))
    }

    /// Maps every sorted point j, in parallel, through `f(state, j,
    /// neighbours)` with its `k` nearest points (itself first) as sorted
    /// positions, nearest first; the results come back in sorted order, in
    /// one allocation of exactly `len()` values. `init` makes one state per
    /// worker.
    /// With `sorted` false the neighbours after the first come in no
    /// particular order (enough for a fixed-k fit, and faster).
    pub fn map_knn<S, T, I, F>(&self, k: usize, sorted: bool, init: I, f: F) -> Vec<T>
    where
        T: Send + Clone + Default,
        I: Fn() -> S + Sync + Send,
        F: Fn(&mut S, usize, &[u32]) -> T + Sync + Send,
    {
        self.map_runs((k, sorted), &|_| true, GROUP, init, f)
    }

    /// [`map_knn`](Self::map_knn) for the points with `need[j]` only
    /// (the others get `T::default()`): each run of needed points is
    /// searched as a block of its own, the rest not at all.
    pub fn map_knn_where<S, T, I, F>(
        &self,
        (k, sorted): (usize, bool),
        need: &[bool],
        init: I,
        f: F,
    ) -> Vec<T>
    where
        T: Send + Clone + Default,
        I: Fn() -> S + Sync + Send,
        F: Fn(&mut S, usize, &[u32]) -> T + Sync + Send,
    {
        let needed = |j: usize| need.get(j).copied().unwrap_or(false);
        self.map_runs((k, sorted), &needed, 16, init, f)
    }

    /// Every sorted point's `k` nearest others (itself left out), as sorted
    /// positions in one flat table of `len() × k` (row j at `j·k`), padded
    /// with `u32::MAX` where the cloud has fewer points: a neighbour graph
    /// at 4k bytes per point, with no per-row allocation. With
    /// `nearest_first` each row is in order of distance, ties by position
    /// (the same order whatever tree found them: a tile's table in the
    /// whole cloud's frame is the whole cloud's); otherwise in no order.
    pub fn knn_table(&self, k: usize, nearest_first: bool) -> Vec<u32> {
        use rayon::prelude::*;
        let (n, k) = (self.len(), k.max(1));
        let mut out = vec![u32::MAX; n * k];
        let search = (k + 1).min(n);
        out.par_chunks_mut(GROUP * BLOCK * k)
            .enumerate()
            .for_each_init(BlockScratch::default, |s, (g, group)| {
                s.forget();
                for (b, chunk) in group.chunks_mut(BLOCK * k).enumerate() {
                    let start = (g * GROUP + b) * BLOCK;
                    let end = start + chunk.len() / k;
                    self.block_knn(start..end, search, nearest_first, s, &mut |j, nb| {
                        let at = (j - start) * k;
                        if let Some(row) = chunk.get_mut(at..at + k) {
                            let others = nb.iter().filter(|&&q| q as usize != j);
                            for (slot, &q) in row.iter_mut().zip(others) {
                                *slot = q;
                            }
                        }
                    });
                }
            });
        out
    }

    /// Groups of `group` blocks of 64 points of the order in parallel,
    /// each group's blocks in turn on one worker; within each block, every
    /// run of points with `need(j)` searched as one block.
    fn map_runs<S, T, I, F>(
        &self,
        (k, sorted): (usize, bool),
        need: &(dyn Fn(usize) -> bool + Sync),
        group: usize,
        init: I,
        f: F,
    ) -> Vec<T>
    where
        T: Send + Clone + Default,
        I: Fn() -> S + Sync + Send,
        F: Fn(&mut S, usize, &[u32]) -> T + Sync + Send,
    {
        use rayon::prelude::*;
        let n = self.len();
        let k = k.min(n);
        let mut out = vec![T::default(); n];
        out.par_chunks_mut(BLOCK * group.max(1))
            .enumerate()
            .for_each_init(
                || (init(), BlockScratch::default()),
                |(state, s), (g, points)| {
                    s.forget();
                    let first = g * BLOCK * group.max(1);
                    for (b, chunk) in points.chunks_mut(BLOCK).enumerate() {
                        let start = first + b * BLOCK;
                        for run in runs(start..start + chunk.len(), need) {
                            self.block_knn(run, k, sorted, s, &mut |j, nb| {
                                if let Some(o) = chunk.get_mut(j - start) {
                                    *o = f(state, j, nb);
                                }
                            });
                        }
                    }
                },
            );
        out
    }

    fn block_knn(
        &self,
        range: std::ops::Range<usize>,
        k: usize,
        sorted: bool,
        s: &mut BlockScratch,
        visit: &mut impl FnMut(usize, &[u32]),
    ) {
        let pts = &self.local[range.clone()];
        let (c, rho) = ball(pts);
        // The search margin is the k-th distance of the block's first point:
        // measured with one tree query, or taken from the previous block of
        // the same group when that lay next to this one (the usual case).
        // The margin and the previous point's k-th distance (`hint`) decide
        // the order in which the k nearest come out, so they never come
        // from outside the group (see `BlockScratch::forget`).
        let dk = match s.last_dk {
            Some((end, d)) if end == range.start => d,
            _ => {
                self.nearest(range.start, k, &mut s.ids);
                s.ids
                    .last()
                    .map_or(0.0, |&q| dist2(&self.local[q as usize], &pts[0]).sqrt())
            }
        };
        // A curve run can jump between distant regions: split such a block
        // (searching a handful of points alone) rather than gather them all.
        let compact = (pts.len() as f32 / k as f32).sqrt().max(1.0) * 3.0 * dk.max(1e-6);
        if rho > compact && pts.len() > 8 {
            let mid = range.start + pts.len() / 2;
            self.block_knn(range.start..mid, k, sorted, s, visit);
            self.block_knn(mid..range.end, k, sorted, s, visit);
            return;
        }
        if rho > compact {
            return self.each_alone(range, (k, dk), s, visit);
        }
        // One tree query for the whole block; then each sub-block of SUB
        // points keeps only the candidates in its own, smaller ball, so the
        // per-point distance loop stays short while the tree is asked once
        // per BLOCK points.
        const SUB: usize = 16;
        let margin = 1.2 * dk + 1e-6;
        // The block's ball holds every sub-block's ball.
        let radius = range
            .clone()
            .step_by(SUB)
            .map(|a| {
                let (c_s, rho_s) = ball(&self.local[a..(a + SUB).min(range.end)]);
                dist2(&c_s, &c).sqrt() + rho_s
            })
            .fold(rho, f32::max)
            * (1.0 + 2e-5)
            + margin;
        self.gather(&c, radius, &mut s.block);
        for sub in range.clone().step_by(SUB) {
            let sub = sub..(sub + SUB).min(range.end);
            let sp = &self.local[sub.clone()];
            let (c_s, rho_s) = ball(sp);
            let r_s = rho_s + margin;
            if dist2(&c_s, &c).sqrt() + r_s <= radius * (1.0 - 1e-5) {
                let r2 = r_s * r_s;
                let (b, c) = (&s.block, &mut s.cand);
                let m = b.ids.len();
                // Branch-free compaction, as in `nearest_k`.
                for v in [&mut c.x, &mut c.y, &mut c.z] {
                    v.resize(m, 0.0);
                }
                c.ids.resize(m, 0);
                let mut len = 0;
                for t in 0..m {
                    let (x, y, z) = (b.x[t], b.y[t], b.z[t]);
                    let d = (x - c_s[0]) * (x - c_s[0])
                        + (y - c_s[1]) * (y - c_s[1])
                        + (z - c_s[2]) * (z - c_s[2]);
                    (c.x[len], c.y[len], c.z[len], c.ids[len]) = (x, y, z, b.ids[t]);
                    len += usize::from(d <= r2);
                }
                for v in [&mut c.x, &mut c.y, &mut c.z] {
                    v.truncate(len);
                }
                c.ids.truncate(len);
            } else {
                self.gather(&c_s, r_s, &mut s.cand);
            }
            for (off, p) in sp.iter().enumerate() {
                let j = sub.start + off;
                let exact = s.cand.ids.len() >= k && {
                    nearest_k(p, &s.cand, k, sorted, s.hint, &mut s.top, &mut s.dist);
                    // The k-th distance is the largest kept (the list may be unsorted).
                    let kth2 = s
                        .top
                        .iter()
                        .map(|&t| packed_distance(t))
                        .fold(0.0f32, f32::max);
                    s.hint = kth2;
                    let kth = kth2.sqrt();
                    // Slack for f32 rounding in the containment test.
                    kth + dist2(p, &c_s).sqrt() <= r_s * (1.0 - 1e-5)
                };
                if exact {
                    s.ids.clear();
                    s.ids.extend(s.top.iter().map(|&t| t as u32));
                    // The query point itself first, even among duplicates.
                    if let Some(pos) = s.ids.iter().position(|&q| q as usize == j) {
                        s.ids[..=pos].rotate_right(1);
                    }
                } else {
                    self.nearest_settled(j, k, &mut s.top, &mut s.ids);
                }
                visit(j, &s.ids);
            }
        }
        let last = pts.len() - 1;
        let kth = s
            .ids
            .last()
            .map_or(dk, |&q| dist2(&self.local[q as usize], &pts[last]).sqrt());
        s.last_dk = Some((range.end, kth));
    }

    /// A handful of points far apart (the curve jumped), each searched
    /// alone: a ball about them all gathers much of the cloud (1.1M
    /// candidates, 5.6 m, for a few points of a 2M-point room scan: 50 MB
    /// and the time of their distances).
    fn each_alone(
        &self,
        range: std::ops::Range<usize>,
        (k, dk): (usize, f32),
        s: &mut BlockScratch,
        visit: &mut impl FnMut(usize, &[u32]),
    ) {
        for j in range.clone() {
            self.nearest_settled(j, k, &mut s.top, &mut s.ids);
            visit(j, &s.ids);
        }
        let last = range.end.saturating_sub(1);
        let kth = match (s.ids.last(), self.local.get(last)) {
            (Some(&q), Some(p)) => dist2(&self.local[q as usize], p).sqrt(),
            _ => dk,
        };
        s.last_dk = Some((range.end, kth));
    }

    /// Every point within `radius` of `c`, into `out` (struct of arrays).
    fn gather(&self, c: &[f32; 3], radius: f32, out: &mut Candidates) {
        let found = self
            .tree
            .query(c)
            .within::<SquaredEuclidean<f32>>(radius * radius)
            .unsorted()
            .execute();
        out.clear();
        for r in &found {
            let q = self.local[r.item as usize];
            out.x.push(q[0]);
            out.y.push(q[1]);
            out.z.push(q[2]);
            out.ids.push(r.item);
        }
    }

    /// [`nearest`](Self::nearest) with ties at the k-th distance settled as
    /// the block search settles them, by position: the tree breaks them by
    /// its own shape, which differs between a tile and the whole cloud (on
    /// a 12M-point scan one such tie moved a point to another segment).
    /// `keys` is scratch.
    fn nearest_settled(&self, j: usize, k: usize, keys: &mut Vec<u64>, out: &mut Vec<u32>) {
        self.nearest(j, k, out);
        let Some(p) = self.local.get(j) else {
            return;
        };
        let d2 = |q: u32| {
            self.local
                .get(q as usize)
                .map_or(f32::INFINITY, |l| dist2(l, p))
        };
        let kth2 = out.iter().map(|&q| d2(q)).fold(0.0f32, f32::max);
        let found = self
            .tree
            .query(p)
            .within::<SquaredEuclidean<f32>>(kth2 * (1.0 + 1e-5) + f32::MIN_POSITIVE)
            .unsorted()
            .execute();
        keys.clear();
        keys.extend(
            found
                .iter()
                .map(|r| (d2(r.item), r.item))
                .filter(|&(d, _)| d <= kth2)
                .map(|(d, q)| pack(d, q)),
        );
        if keys.len() < out.len() {
            return;
        }
        keys.sort_unstable();
        keys.truncate(out.len());
        out.clear();
        out.extend(keys.iter().map(|&t| t as u32));
        if let Some(pos) = out.iter().position(|&q| q as usize == j) {
            out[..=pos].rotate_right(1);
        }
    }

    /// The `k` indexed points nearest to `p` (a position in the cloud's
    /// frame, from this cloud or another), as sorted positions, nearest
    /// first, in `out` (empty where `p` is not finite).
    pub fn nearest_to(&self, p: [f64; 3], k: usize, out: &mut Vec<u32>) {
        out.clear();
        let Some(k) = NonZeroUsize::new(k.min(self.len())) else {
            return;
        };
        if !p.iter().all(|v| v.is_finite()) {
            return;
        }
        let q = [
            (p[0] - self.centre[0]) as f32,
            (p[1] - self.centre[1]) as f32,
            (p[2] - self.centre[2]) as f32,
        ];
        let found = self
            .tree
            .query(&q)
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute();
        out.extend(found.iter().map(|r| r.item));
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
        out.extend(found.iter().map(|r| r.item));
        if let Some(pos) = out.iter().position(|&q| q as usize == j) {
            out[..=pos].rotate_right(1);
        }
    }
}

#[cfg(test)]
mod tests;
