//! The adaptive rule's largest neighbourhood from cells of points, where
//! the surface is clean (`NormalOptions::cells_for_large_sizes`,
//! `albedo normals --fast-adaptive`).
//!
//! Scoring sizes up to 400 by exact nearest neighbours means a 400-point
//! search and sort per point (~2.6 s a million on this project's machine:
//! the floor of that design, docs/PERFORMANCE.md), and on a clean surface
//! the rule takes the largest size anyway. Moments add: the points are cut
//! into small octree cells (≤ `CELL_POINTS`, on the Hilbert keys the index
//! already has, so from positions alone and the same in a tile), each
//! cell's count, centroid and scatter summed once, each cell's nearest
//! cells found once, and a ball's moments about any point follow by the
//! parallel-axis rule: whole cells inside, cells across the boundary
//! weighted by the share of their width inside (a kernel centred on the
//! point; no point visited).
//!
//! Each cell scores every size above `EXACT_K` on such balls about its
//! centroid. Where the largest scores best for the cell and for every cell
//! within its reach ("deep"), and for the point its exact small sizes rise
//! to the largest of them and the cells' largest ball beats that, the
//! point gets the cells' ball. Everywhere else (edges, bends, clutter,
//! thin parts: 16 % of a room scan, 54 % of the sculpture scene) the
//! exact rule runs on the point's exact nearest neighbours, searched only
//! for those points. (Kernel balls at every size, for every point, were
//! 2.1× faster but noisier near edges: the soft edge reaches across an
//! edge before an exact ball does, and the demo's k_d fell apart.)

use super::super::neighbours::{Frame, KnnIndex};
use super::moments::{Moments, Scales};
use super::{normal_variance, Fit};
use crate::cloud::PointCloud;
use rayon::prelude::*;

/// Most points in a cell: cells split until they hold no more.
pub(super) const CELL_POINTS: usize = 32;
/// Cells each cell knows as its nearest: with cells of ~13 points on a
/// surface, enough for the ball of 400 about any point of the cell (64
/// missed some: the 3 m plane's error rose from 0.44° to 0.50°).
pub(super) const NEAR_CELLS: usize = 128;

/// The cells of an index's points, in the cells' own index order.
pub(super) struct Cells {
    /// Cell (position in the cells' order) of each point, in the points'
    /// index order.
    pub(super) of_point: Vec<u32>,
    /// Per cell: point count, centroid (relative to the points' index
    /// centre), scatter about the centroid (xx, xy, xz, yy, yz, zz) and the
    /// distance from the centroid to its farthest point.
    count: Vec<u32>,
    centroid: Vec<[f64; 3]>,
    scatter: Vec<[f64; 6]>,
    radius: Vec<f32>,
    /// `NEAR_CELLS` nearest cells of each cell (itself first), flat; fewer
    /// than that where the cloud has fewer cells (`u32::MAX` pads).
    near: Vec<u32>,
    /// Per cell, the ball radius about its centroid that holds each of
    /// the adaptive rule's sizes above `EXACT_K` (NaN where its nearest
    /// cells hold fewer), `sizes` a cell…
    large_radius: Vec<f32>,
    sizes: usize,
    /// …whether the largest size's ball scored best about its centroid (a
    /// clean surface, no edge within reach)…
    clean: Vec<bool>,
    /// …and whether the cells within reach of it are clean too.
    deep: Vec<bool>,
    /// The largest radius among each cell's nearest cells.
    row_radius: Vec<f32>,
}

/// One cell's nearest cells (`u32::MAX` pads).
#[derive(Clone)]
struct NearRow([u32; NEAR_CELLS]);

impl Default for NearRow {
    fn default() -> Self {
        NearRow([u32::MAX; NEAR_CELLS])
    }
}

/// A cell's moments about a query point, from its own by the parallel-axis
/// rule: Σ(p − q) = n d and Σ(p − q)(p − q)ᵀ = S + n d dᵀ, d = centroid − q.
#[inline]
fn add_cell(m: &mut Moments, n: f64, d: [f64; 3], s: &[f64; 6]) {
    m.n += n;
    for (acc, v) in m.s.iter_mut().zip(d) {
        *acc += n * v;
    }
    m.ss[0] += s[0] + n * d[0] * d[0];
    m.ss[1] += s[1] + n * d[0] * d[1];
    m.ss[2] += s[2] + n * d[0] * d[2];
    m.ss[3] += s[3] + n * d[1] * d[1];
    m.ss[4] += s[4] + n * d[1] * d[2];
    m.ss[5] += s[5] + n * d[2] * d[2];
}

/// Runs of the index order that are octree cells of at most `CELL_POINTS`
/// points (or of the finest level): their start positions, and the end.
fn cell_starts(keys: &[u64], bits: u32) -> Vec<u32> {
    let mut starts = Vec::with_capacity(keys.len() / 4 + 1);
    // (first, end, level) of cells still to look at, last popped first.
    let mut stack = vec![(0usize, keys.len(), 0u32)];
    while let Some((a, b, level)) = stack.pop() {
        if a >= b {
            continue;
        }
        if b - a <= CELL_POINTS || level >= bits {
            starts.push(a as u32);
            continue;
        }
        // The eight children of this cell, as runs of the key order.
        let shift = 3 * (bits - level - 1);
        let mut bounds = [b; 9];
        bounds[0] = a;
        let prefix = keys[a] >> (shift + 3);
        for (c, bound) in bounds.iter_mut().enumerate().skip(1).take(7) {
            let edge = ((prefix << 3) | c as u64) << shift;
            *bound = a + keys[a..b].partition_point(|&k| k < edge);
        }
        for c in (0..8).rev() {
            stack.push((bounds[c], bounds[c + 1], level + 1));
        }
    }
    starts.push(keys.len() as u32);
    starts
}

/// Count, centroid, scatter and radius of the points `local[a..b]`.
fn cell_moments(local: &[[f32; 3]]) -> (u32, [f64; 3], [f64; 6], f32) {
    let n = local.len() as f64;
    let mut c = [0.0f64; 3];
    for p in local {
        for a in 0..3 {
            c[a] += p[a] as f64;
        }
    }
    c = c.map(|v| v / n);
    let mut s = [0.0f64; 6];
    let mut r2 = 0.0f64;
    for p in local {
        let d = [p[0] as f64 - c[0], p[1] as f64 - c[1], p[2] as f64 - c[2]];
        s[0] += d[0] * d[0];
        s[1] += d[0] * d[1];
        s[2] += d[0] * d[2];
        s[3] += d[1] * d[1];
        s[4] += d[1] * d[2];
        s[5] += d[2] * d[2];
        r2 = r2.max(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    }
    (local.len() as u32, c, s, r2.sqrt() as f32)
}

impl Cells {
    /// Cells of the index's points, and each cell's best size among the
    /// `ks` above `EXACT_K`.
    pub(super) fn build(index: &KnnIndex, cloud: &PointCloud, ks: &[usize]) -> Cells {
        let (keys, bits) = index.keys_in_order(cloud);
        let starts = cell_starts(&keys, bits);
        drop(keys);
        let moments: Vec<(u32, [f64; 3], [f64; 6], f32)> = starts
            .par_windows(2)
            .map(|w| cell_moments(index.local.get(w[0] as usize..w[1] as usize).unwrap_or(&[])))
            .collect();
        // The cells' own index, to find each cell's nearest cells.
        let centres = PointCloud {
            x: moments.iter().map(|m| m.1[0] + index.centre[0]).collect(),
            y: moments.iter().map(|m| m.1[1] + index.centre[1]).collect(),
            z: moments.iter().map(|m| m.1[2] + index.centre[2]).collect(),
            ..Default::default()
        };
        let cell_index = KnnIndex::build(&centres, |_| true);
        let near_rows: Vec<NearRow> = cell_index.map_knn(
            NEAR_CELLS,
            true,
            || (),
            |_, _, ids| {
                let mut row = NearRow::default();
                for (slot, &q) in row.0.iter_mut().zip(ids) {
                    *slot = q;
                }
                row
            },
        );
        // Everything in the cells' index order.
        let order = &cell_index.sorted;
        let mut place = vec![0u32; order.len()];
        for (pos, &cell) in order.iter().enumerate() {
            if let Some(p) = place.get_mut(cell as usize) {
                *p = pos as u32;
            }
        }
        let pick = |pos: &u32| moments.get(*pos as usize).copied().unwrap_or_default();
        let mut cells = Cells {
            of_point: points_to_cells(&starts, &place, index.len()),
            count: order.iter().map(|p| pick(p).0).collect(),
            centroid: order.iter().map(|p| pick(p).1).collect(),
            scatter: order.iter().map(|p| pick(p).2).collect(),
            radius: order.iter().map(|p| pick(p).3).collect(),
            near: near_rows.into_iter().flat_map(|r| r.0).collect(),
            large_radius: Vec::new(),
            sizes: ks.len() - ks.partition_point(|&k| k <= EXACT_K),
            clean: Vec::new(),
            deep: Vec::new(),
            row_radius: Vec::new(),
        };
        cells.row_radius = (0..cells.count.len())
            .into_par_iter()
            .map(|c| {
                let radii = cells
                    .row(c)
                    .iter()
                    .filter_map(|&q| cells.radius.get(q as usize));
                radii.copied().fold(0.0f32, f32::max)
            })
            .collect();
        let sizes = cells.sizes;
        let mut radii = vec![f32::NAN; cells.count.len() * sizes];
        let clean: Vec<bool> = radii
            .par_chunks_mut(sizes.max(1))
            .enumerate()
            .map(|(c, radii)| cells.large_sizes(c, ks, radii))
            .collect();
        (cells.large_radius, cells.clean) = (radii, clean);
        cells.deep = (0..cells.count.len())
            .into_par_iter()
            .map(|c| cells.is_deep(c))
            .collect();
        cells
    }

    /// The cell's nearest cells, itself first (fewer where the cloud has
    /// fewer cells).
    fn row(&self, cell: usize) -> &[u32] {
        let row = self
            .near
            .get(cell * NEAR_CELLS..(cell + 1) * NEAR_CELLS)
            .unwrap_or(&[]);
        let len = row.iter().position(|&c| c == u32::MAX).unwrap_or(row.len());
        &row[..len]
    }

    /// The ball about the cell's centroid that holds each size of `ks`
    /// above `EXACT_K`, into `radii`, and whether the adaptive rule scores
    /// the largest best there.
    fn large_sizes(&self, cell: usize, ks: &[usize], radii: &mut [f32]) -> bool {
        let Some(&centre) = self.centroid.get(cell) else {
            return false;
        };
        let first = ks.partition_point(|&k| k <= EXACT_K);
        let (mut next, mut union, mut count) = (first, Moments::default(), 0usize);
        let (mut best, mut last) = (f64::INFINITY, f64::INFINITY);
        for &c in self.row(cell) {
            let (n, reach) = self.add_to(&mut union, c, centre);
            count += n;
            while ks.get(next).is_some_and(|&k| k <= count) {
                // The centroids within the crossing radius held `count`
                // points, the ball of that radius fewer (part of each
                // boundary cell), so it is widened, as a surface's count
                // grows with the radius squared, to hold about as many.
                let k = ks[next];
                let r = reach - self.radius.get(c as usize).copied().unwrap_or(0.0) as f64;
                let held = self.ball_moments(centre, cell, r).n;
                let r = if held > 0.0 && held < k as f64 {
                    r * (k as f64 / held).sqrt()
                } else {
                    r
                };
                if let Some(slot) = radii.get_mut(next - first) {
                    *slot = r as f32;
                }
                last = self.ball_score(centre, cell, r);
                best = best.min(last);
                next += 1;
            }
            if next >= ks.len() {
                break;
            }
        }
        // The largest size scores best: the rule would take it here.
        next >= ks.len() && last <= best
    }

    /// A clean cell whose nearest cells within its largest ball's reach
    /// (plus its own radius, for its points off the centroid) are clean.
    fn is_deep(&self, cell: usize) -> bool {
        let (Some(&clean), Some(own), Some(&rho)) = (
            self.clean.get(cell),
            self.centroid.get(cell),
            self.radius.get(cell),
        ) else {
            return false;
        };
        let reach = self
            .large_radius
            .get((cell + 1) * self.sizes - 1)
            .map_or(0.0, |&r| r as f64)
            + rho as f64;
        clean
            && self.row(cell).iter().all(|&c| {
                let c = c as usize;
                let d = self.centroid.get(c).map_or(f64::INFINITY, |m| {
                    ((m[0] - own[0]).powi(2) + (m[1] - own[1]).powi(2) + (m[2] - own[2]).powi(2))
                        .sqrt()
                });
                d > reach || self.clean.get(c).copied().unwrap_or(false)
            })
    }

    /// The adaptive rule's score (predicted normal variance) of the ball
    /// of `radius` about `p` (∞ where it has none).
    fn ball_score(&self, p: [f64; 3], cell: usize, radius: f64) -> f64 {
        let ball = self.ball_moments(p, cell, radius);
        let score = ball
            .low_eigenvalues()
            .map_or(f64::INFINITY, |ev| normal_variance(&ev, ball.n as usize));
        if score.is_nan() {
            f64::INFINITY
        } else {
            score
        }
    }

    /// Moments of the points within `radius` of `p` (index-local) among
    /// the cells near `cell`: whole cells inside the ball by their sums,
    /// the points of cells that cross its boundary one by one. An exact
    /// ball about `p`, as nearest neighbours are, where a union of whole
    /// cells is centred only roughly (on a curved surface a PCA normal is
    /// that of the neighbourhood's centroid, so an off-centre union tilts
    /// it: spheres' normal errors doubled).
    fn ball_moments(&self, p: [f64; 3], cell: usize, radius: f64) -> Moments {
        let mut m = Moments::default();
        let dist = |a: &[f64; 3], b: &[f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let (Some(own), Some(&widest)) = (self.centroid.get(cell), self.row_radius.get(cell))
        else {
            return m;
        };
        // The row is in order of distance from the cell's centroid: past
        // this, no cell reaches into the ball.
        let horizon = radius + dist(own, &p) + widest as f64;
        for &c in self.row(cell) {
            let c = c as usize;
            let (Some(cen), Some(&rho)) = (self.centroid.get(c), self.radius.get(c)) else {
                continue;
            };
            if dist(cen, own) > horizon {
                break;
            }
            let d = dist(cen, &p);
            let rho = rho as f64;
            if d - rho > radius {
                continue;
            }
            if d + rho <= radius {
                self.add_to(&mut m, c as u32, p);
                continue;
            }
            let dd = [cen[0] - p[0], cen[1] - p[1], cen[2] - p[2]];
            // A cell across the boundary counts by the share of its
            // width inside: a kernel that falls off linearly over one cell,
            // centred on `p` as a hard cut through cells is not.
            let w = ((radius - d + rho) / (2.0 * rho)).clamp(0.0, 1.0);
            if let (Some(&n), Some(sc)) = (self.count.get(c), self.scatter.get(c)) {
                add_cell(&mut m, w * n as f64, dd, &sc.map(|v| v * w));
            }
        }
        m
    }

    /// Adds cell `c` to moments about `p`; returns its count and how far
    /// from `p` its farthest point can lie.
    #[inline]
    fn add_to(&self, m: &mut Moments, c: u32, p: [f64; 3]) -> (usize, f64) {
        let c = c as usize;
        let (Some(&n), Some(cen), Some(s), Some(&r)) = (
            self.count.get(c),
            self.centroid.get(c),
            self.scatter.get(c),
            self.radius.get(c),
        ) else {
            return (0, 0.0);
        };
        let d = [cen[0] - p[0], cen[1] - p[1], cen[2] - p[2]];
        add_cell(m, n as f64, d, s);
        let reach = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() + r as f64;
        (n as usize, reach)
    }
}

/// The cell (position in the cells' order) of each point, from the cells'
/// runs of the points' order.
fn points_to_cells(starts: &[u32], place: &[u32], points: usize) -> Vec<u32> {
    const CHUNK: usize = 4096;
    let mut of_point = vec![0u32; points];
    of_point
        .par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, out)| {
            let first = c * CHUNK;
            let mut cell = starts
                .partition_point(|&s| s as usize <= first)
                .saturating_sub(1);
            for (off, o) in out.iter_mut().enumerate() {
                while starts
                    .get(cell + 1)
                    .is_some_and(|&s| s as usize <= first + off)
                {
                    cell += 1;
                }
                *o = place.get(cell).copied().unwrap_or(0);
            }
        });
    of_point
}

/// Sizes up to this many come from the exact nearest neighbours (the
/// adaptive rule's eight smallest, 10…47); the larger from cells.
pub(super) const EXACT_K: usize = 47;

/// Adaptive PCA fits over every valid point: where the surface is clean
/// (the point's cell and the cells around it score best at the largest
/// size, each size better than the one before, and so do the point's own
/// exact small sizes), the largest size's ball from cells; elsewhere
/// (edges, bends, clutter, thin parts) the exact rule on the point's exact
/// nearest neighbours, as without cells. (cloud index of each fit, fits),
/// in the index's order.
pub(super) fn fits_over_knn_and_cells(
    cloud: &PointCloud,
    valid: &[bool],
    frame: Option<&Frame>,
    scales: &Scales,
    progress: &(dyn Fn(usize) + Sync),
) -> (Vec<u32>, Vec<Option<Fit>>) {
    let index = KnnIndex::build_about(cloud, |i| valid[i], frame);
    let cells = Cells::build(&index, cloud, &scales.ks);
    crate::timing::mark("cells");
    let exact_k = scales.ks.last().map_or(EXACT_K, |&k| k.min(EXACT_K));
    const CHUNK: usize = 4096;
    let relative = |pts: &mut Vec<[f64; 3]>, j: usize, ids: &[u32]| {
        pts.clear();
        let p = index.local[j];
        for &q in ids {
            let l = index.local[q as usize];
            pts.push([
                (l[0] - p[0]) as f64,
                (l[1] - p[1]) as f64,
                (l[2] - p[2]) as f64,
            ]);
        }
        pts.iter().skip(1).any(|q| *q != pts[0])
    };
    // Some(fit or None for a degenerate neighbourhood); None: the exact rule is needed.
    let mut fits: Vec<Option<Option<Fit>>> = index.map_knn(
        exact_k,
        true,
        || Vec::with_capacity(exact_k),
        |pts: &mut Vec<[f64; 3]>, j, ids| {
            if j % CHUNK == 0 {
                progress(CHUNK.min(index.len() - j));
            }
            if !relative(pts, j, ids) {
                return Some(None);
            }
            let cell = cells.of_point.get(j).copied()? as usize;
            let p = index.local[j].map(|v| v as f64);
            fit_where_clean(pts, (&cells, p, cell), scales).map(Some)
        },
    );
    crate::timing::mark("cells' fits");
    let k_max = scales.ks.last().copied().unwrap_or(EXACT_K);
    let need: Vec<bool> = fits.iter().map(Option::is_none).collect();
    let left = need.iter().filter(|&&x| x).count();
    let exact: Vec<Option<Fit>> = index.map_knn_where(
        (k_max, true),
        &need,
        || Vec::with_capacity(k_max),
        |pts: &mut Vec<[f64; 3]>, j, ids| {
            if !relative(pts, j, ids) {
                return None;
            }
            let plane = super::fit_pca(pts, scales, true)?;
            let reach = pts.iter().map(|q| q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
            Some(Fit {
                reach: reach.fold(0.0, f64::max).sqrt() as f32,
                ..Fit::new(&plane)
            })
        },
    );
    for ((slot, fit), needed) in fits.iter_mut().zip(exact).zip(&need) {
        if *needed {
            *slot = Some(fit);
        }
    }
    crate::timing::mark("knn + fits");
    if std::env::var_os("ALBEDO_CELLS_DEBUG").is_some() {
        eprintln!("cells: {} of {} points by the exact rule", left, fits.len());
    }
    (
        index.into_order(),
        fits.into_iter().map(Option::flatten).collect(),
    )
}

/// The largest size's ball from cells where the point's exact small sizes
/// and its cell's neighbourhood are clean; None where the exact rule is
/// needed.
fn fit_where_clean(
    pts: &[[f64; 3]],
    (cells, p, cell): (&Cells, [f64; 3], usize),
    scales: &Scales,
) -> Option<Fit> {
    if !cells.deep.get(cell).copied().unwrap_or(false) {
        return None;
    }
    let ks = &scales.ks;
    // The exact small sizes' scores: the largest must be the best of them.
    let mut m = Moments::default();
    let (mut next, mut best, mut last) = (0, f64::INFINITY, f64::INFINITY);
    for (i, q) in pts.iter().enumerate() {
        m.add_unit(*q);
        if ks.get(next) == Some(&(i + 1)) {
            next += 1;
            let ev = m.low_eigenvalues()?;
            last = normal_variance(&ev, i + 1);
            best = best.min(last);
        }
    }
    // (NaN scores fail both tests: the exact rule then.)
    if last.partial_cmp(&best) == Some(std::cmp::Ordering::Greater) || last.is_nan() {
        return None;
    }
    let radii = cells
        .large_radius
        .get(cell * cells.sizes..(cell + 1) * cells.sizes)?;
    let radius = *radii.last()? as f64;
    let ball = cells.ball_moments(p, cell, radius);
    let ev = ball.low_eigenvalues()?;
    let large = normal_variance(&ev, ball.n as usize);
    if large.is_nan() || large >= last {
        return None;
    }
    // A cell across the ball's boundary counts in part: its points reach
    // up to two cell radii past it.
    let widest = cells.row_radius.get(cell).copied().unwrap_or(0.0) as f64;
    let plane = ball.plane(ball.n as usize)?;
    Some(Fit {
        reach: (radius + 2.0 * widest) as f32,
        ..Fit::new(&plane)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cells_moments_about_a_point_are_its_points_moments() {
        let pts: Vec<[f32; 3]> = (0..11)
            .map(|i| {
                let t = i as f32;
                [0.1 * t, 0.03 * t * t, (0.7 * t).sin()]
            })
            .collect();
        let (n, c, s, r) = cell_moments(&pts);
        let q = [0.4, -0.2, 0.9];
        let mut by_cell = Moments::default();
        let d = [c[0] - q[0], c[1] - q[1], c[2] - q[2]];
        add_cell(&mut by_cell, n as f64, d, &s);
        let mut direct = Moments::default();
        for p in &pts {
            direct.add_unit([p[0] as f64 - q[0], p[1] as f64 - q[1], p[2] as f64 - q[2]]);
        }
        assert_eq!(by_cell.n, direct.n);
        for (a, b) in by_cell.ss.iter().zip(&direct.ss) {
            assert!((a - b).abs() < 1e-9, "{a} {b}");
        }
        for (a, b) in by_cell.s.iter().zip(&direct.s) {
            assert!((a - b).abs() < 1e-9, "{a} {b}");
        }
        assert!(r > 0.0);
    }

    #[test]
    fn cells_cover_the_order_in_runs_of_at_most_the_cell_size() {
        // Keys of a 4-bit grid: 16^3 cells, several points in some.
        let mut keys: Vec<u64> = (0..3000u64).map(|i| (i * 7919) % 4096).collect();
        keys.sort_unstable();
        let starts = cell_starts(&keys, 4);
        assert_eq!(starts[0], 0);
        assert_eq!(*starts.last().unwrap_or(&0) as usize, keys.len());
        for w in starts.windows(2) {
            let (a, b) = (w[0] as usize, w[1] as usize);
            assert!(b > a);
            // Over the limit only where the run is one finest cell.
            assert!(b - a <= CELL_POINTS || keys[a] == keys[b - 1], "{a}..{b}");
        }
    }
}
