//! Seeded region growing over the k-nearest-neighbour graph: a neighbour
//! joins when its k_d differs from the region's mean by less than a
//! tolerance (and, optionally, when the normals agree). The tolerance defaults to a multiple of the k_d noise,
//! measured on the scan itself as the spread of neighbour differences.

use super::graph::{graph_adjacency, grid_graph, knn_graph, Graph, NONE};
use super::NO_SEGMENT;
use crate::geometry::neighbours::KnnIndex;
use crate::PointCloud;
use rayon::prelude::*;

/// Graph degree: enough to bridge the anisotropic spacing of scan lines.
pub const MAX_K: usize = 16;

#[derive(Clone, Debug)]
pub struct RegionOptions {
    /// Neighbours per point in the graph (≤ 16).
    pub k: usize,
    /// Largest relative k_d difference |a − b| / mean(a, b) across an edge;
    /// None: `noise_factor` × the scan's typical neighbour difference.
    pub tolerance: Option<f64>,
    pub noise_factor: f64,
    /// Largest angle between neighbours' normals (degrees); None: ignored.
    pub max_normal_angle_deg: Option<f64>,
    /// With per-point standard errors, an edge also joins when the two k_d
    /// differ by less than this many combined standard errors (so noisy
    /// surfaces get a wider tolerance than clean ones).
    pub stderr_factor: f64,
    /// The cap on a noisy point's own allowance (relative).
    pub max_tolerance: f64,
    /// Regions with fewer points are dissolved.
    pub min_size: usize,
    /// Give points without k_d, and those of dissolved regions, the segment
    /// most of their neighbours belong to.
    pub attach_leftovers: bool,
    /// Walk the scan's row × column grid (an organized scan) instead of the
    /// k nearest: each point's eight grid neighbours, cut where the 3D gap
    /// exceeds [`GRID_GAP`] of the range. No search: the graph costs one
    /// pass. A cloud without a grid falls back to the k nearest.
    pub grid: bool,
}

impl Default for RegionOptions {
    fn default() -> Self {
        RegionOptions {
            k: 10,
            tolerance: None,
            noise_factor: 4.0,
            max_normal_angle_deg: None,
            stderr_factor: 3.0,
            max_tolerance: 0.05,
            min_size: 50,
            attach_leftovers: true,
            grid: false,
        }
    }
}

/// Segment ids per point (largest segment 0, [`NO_SEGMENT`] for none).
#[derive(Clone, Debug, Default)]
pub struct Regions {
    pub segment: Vec<i32>,
    pub count: usize,
    /// The relative k_d tolerance used.
    pub tolerance: f64,
    /// Points given a segment by their neighbours' majority.
    pub attached: usize,
    /// Points in no segment.
    pub unassigned: usize,
    /// (a, b, edges) for each pair of segments a < b joined by graph edges.
    pub adjacency: Vec<(i32, i32, u32)>,
}

/// Grows regions on `kd` (with its standard errors `kd_stderr`, when
/// known); `normals` (nx, ny, nz) when normal agreement is asked for.
pub fn region_grow(
    cloud: &PointCloud,
    kd: &[f32],
    kd_stderr: Option<&[f32]>,
    normals: Option<[&[f32]; 3]>,
    options: &RegionOptions,
) -> Regions {
    let on_grid = cloud.grid.as_ref().filter(|_| options.grid);
    if let Some(graph) = on_grid.and_then(|grid| grid_graph(cloud, grid)) {
        // Rows in the cloud's order: the k_d column as it is, unless a point
        // that is no measurement has one (it must not seed a region).
        let stray = |i: usize| kd.get(i).is_some_and(|v| v.is_finite()) && !cloud.is_valid(i);
        let masked: Option<Vec<f32>> = (0..cloud.len()).into_par_iter().any(stray).then(|| {
            (0..kd.len())
                .map(|i| if stray(i) { f32::NAN } else { kd[i] })
                .collect()
        });
        crate::timing::mark("graph");
        let kd = masked.as_deref().unwrap_or(kd);
        return grow_over_graph(&graph, &Rows::Cloud, (kd, kd_stderr), normals, options);
    }
    let (graph, order) = knn_graph(cloud, options.k.clamp(2, MAX_K));
    crate::timing::mark("graph");
    grow_over_graph(
        &graph,
        &Rows::Sorted(order),
        (kd, kd_stderr),
        normals,
        options,
    )
}

/// Which point each row of a graph is: the cloud's points in another
/// order (`Sorted(order)`, row j is point `order[j]`), or every point of
/// the cloud in its own order (`Cloud`: a graph assembled tile by tile).
pub(crate) enum Rows {
    Sorted(Vec<u32>),
    Cloud,
}

impl Rows {
    /// The cloud index of row j.
    fn id(&self, j: usize) -> usize {
        match self {
            Rows::Sorted(order) => order.get(j).map_or(usize::MAX, |&i| i as usize),
            Rows::Cloud => j,
        }
    }

    /// A per-point column in the rows' order (borrowed where it is the
    /// cloud's own order).
    fn column<'a>(&self, v: &'a [f32]) -> std::borrow::Cow<'a, [f32]> {
        match self {
            Rows::Sorted(order) => order
                .iter()
                .map(|&i| v.get(i as usize).copied().unwrap_or(f32::NAN))
                .collect(),
            Rows::Cloud => std::borrow::Cow::Borrowed(v),
        }
    }
}

/// Region growing over a graph built beforehand (`kd` and `kd_stderr` are
/// the cloud's, in its order, one per point). Nothing here depends on the
/// order of the graph's rows — seeds tie by cloud index, the noise is
/// sampled by cloud index — so a graph assembled tile by tile in the
/// cloud's order grows the same segments as the Hilbert-ordered one.
pub(crate) fn grow_over_graph(
    graph: &Graph,
    rows: &Rows,
    (kd, kd_stderr): (&[f32], Option<&[f32]>),
    normals: Option<[&[f32]; 3]>,
    options: &RegionOptions,
) -> Regions {
    let n = kd.len();
    let kd_rows = rows.column(kd);
    let se_rows = match kd_stderr {
        Some(se) => rows.column(se),
        None => std::borrow::Cow::Owned(vec![0.0; graph.len()]),
    };
    let tolerance = options
        .tolerance
        .unwrap_or_else(|| noise_tolerance(graph, rows, &kd_rows, options.noise_factor));
    let cos_max = options.max_normal_angle_deg.map(|a| a.to_radians().cos());
    let agree = |a: u32, b: u32| match (normals, cos_max) {
        (Some([x, y, z]), Some(c)) => {
            let (a, b) = (rows.id(a as usize), rows.id(b as usize));
            dot_of([x, y, z], a, b).is_some_and(|dot| dot.abs() >= c)
        }
        _ => true,
    };
    let grower = Grower {
        graph,
        kd: &kd_rows,
        se: &se_rows,
        tolerance,
        options,
    };
    crate::timing::mark("tolerance");
    let (region, size) = grower.grow(rows, &agree);
    crate::timing::mark("grow");
    let (mut seg, count) = numbered_by_size(&region, &size, options.min_size);
    let attached = if options.attach_leftovers {
        attach_leftovers(graph, &mut seg, &kd_rows)
    } else {
        0
    };
    crate::timing::mark("attach");
    let adjacency = graph_adjacency(graph, &seg);
    crate::timing::mark("adjacency");
    let segment = match rows {
        Rows::Sorted(order) => {
            let mut segment = vec![NO_SEGMENT; n];
            for (&i, &s) in order.iter().zip(&seg) {
                if let Some(slot) = segment.get_mut(i as usize) {
                    *slot = s;
                }
            }
            segment
        }
        Rows::Cloud => seg,
    };
    let unassigned = segment.iter().filter(|&&s| s == NO_SEGMENT).count();
    Regions {
        segment,
        count,
        tolerance,
        attached,
        unassigned,
        adjacency,
    }
}

/// The dot product of points a's and b's normals (None where either is
/// out of range).
fn dot_of([x, y, z]: [&[f32]; 3], a: usize, b: usize) -> Option<f64> {
    let v = |c: &[f32], i: usize| c.get(i).copied();
    let dot = v(x, a)? * v(x, b)? + v(y, a)? * v(y, b)? + v(z, a)? * v(z, b)?;
    Some(dot as f64)
}

fn relative(a: f32, b: f32) -> f64 {
    ((a - b).abs() / ((a + b) / 2.0).max(1e-6)) as f64
}

/// Noise: the median relative difference across edges (most edges lie
/// inside a surface, so the median is the within-surface spread), times
/// `factor`.
fn noise_tolerance(graph: &Graph, rows: &Rows, kd: &[f32], factor: f64) -> f64 {
    // One point in seven by its cloud index, so that the sample does not
    // depend on the order of the graph's rows.
    let mut d: Vec<f64> = (0..graph.len())
        .into_par_iter()
        .filter(|&j| rows.id(j).is_multiple_of(7))
        .filter_map(|j| {
            let q = graph.neighbours(j).next()?;
            let (a, b) = (*kd.get(j)?, *kd.get(q as usize)?);
            (a.is_finite() && b.is_finite()).then(|| relative(a, b))
        })
        .collect();
    if d.is_empty() {
        return 0.05;
    }
    let mid = d.len() / 2;
    let (_, med, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    (factor * *med).max(0.005)
}

/// A seed key's high half for a point without k_d: above every f32's bits
/// that a reliability (non-negative, or +∞) can have.
const NO_KD_KEY: u32 = u32::MAX;

/// Seeded growing over the graph, on k_d in the index's order.
struct Grower<'a> {
    graph: &'a Graph,
    kd: &'a [f32],
    se: &'a [f32],
    tolerance: f64,
    options: &'a RegionOptions,
}

impl Grower<'_> {
    /// The seeds' rows, most reliable (least relative standard error)
    /// first, ties by cloud index (not by row, so that the order of the
    /// graph's rows does not matter). The key is computed once per point
    /// and packed with the cloud index into one u64 (a non-negative f32's
    /// bits order like the value), so the sort compares integers: a
    /// comparison closure that divided twice per call was an eighth of the
    /// whole command's time. The indices are turned into rows after the
    /// sort, in place: a seed's row is its key's low 32 bits.
    fn seeds(&self, rows: &Rows) -> Vec<u64> {
        let reliability = |j: usize| {
            let (a, s) = (self.kd[j], self.se[j]);
            let r = s / a;
            if s.is_finite() && a > 0.0 && r >= 0.0 {
                r
            } else {
                f32::INFINITY
            }
        };
        // Points without k_d get the top key and are cut off after the sort
        // (a filter before collecting would gather pieces and copy them).
        let mut keys: Vec<u64> = self
            .kd
            .par_iter()
            .enumerate()
            .map(|(j, a)| {
                let high = if a.is_finite() {
                    reliability(j).to_bits()
                } else {
                    NO_KD_KEY
                };
                (u64::from(high) << 32) | rows.id(j) as u32 as u64
            })
            .collect();
        keys.par_sort_unstable();
        let seeds = keys.partition_point(|&key| (key >> 32) as u32 != NO_KD_KEY);
        keys.truncate(seeds);
        match rows {
            // The key's low half is the row: no second array.
            Rows::Cloud => keys,
            Rows::Sorted(order) => {
                let mut row_of = crate::cloud::filled(
                    order.iter().map(|&i| i as usize + 1).max().unwrap_or(0),
                    NONE,
                );
                for (j, &i) in order.iter().enumerate() {
                    row_of[i as usize] = j as u32;
                }
                keys.par_iter_mut().for_each(|key| {
                    *key = u64::from(row_of.get(*key as u32 as usize).copied().unwrap_or(NONE))
                });
                keys
            }
        }
    }

    /// Whether point q (k_d `b`) may join a region of running mean `mean`:
    /// within the tolerance, or (a noisy point) within its own allowance
    /// up to a cap. Relative to the mean, but tested on the absolute
    /// difference against `limits` (the mean's tolerance and cap, updated
    /// when the mean moves): no division on an edge.
    fn close(&self, q: usize, b: f32, mean: f64, limits: Limits) -> bool {
        let d = (b as f64 - mean).abs();
        let own = (self.options.stderr_factor * self.se[q] as f64).min(limits.cap);
        d <= limits.tolerance || d <= own
    }

    fn limits(&self, mean: f64) -> Limits {
        let m = mean.abs().max(1e-6);
        Limits {
            tolerance: self.tolerance * m,
            cap: self.options.max_tolerance * m,
        }
    }

    /// The most reliable points seed first, and a neighbour joins when its
    /// k_d is within the tolerance of the region's running mean (not merely
    /// of the neighbour it is reached from, which would let a region drift
    /// across a gradual boundary). Returns each point's region and the
    /// regions' sizes.
    fn grow(&self, rows: &Rows, agree: &impl Fn(u32, u32) -> bool) -> (Vec<u32>, Vec<u32>) {
        let mut region = vec![NONE; self.kd.len()];
        // Which rows are taken, a bit each: the seeds come in reliability
        // order, scattered over the cloud, and most are taken by then; the
        // bits (an eighth of a megabyte a million points) stay in cache
        // where `region` would be a cache miss per seed.
        let mut taken = Taken::new(self.kd.len());
        let mut size: Vec<u32> = Vec::new();
        let mut queue: std::collections::VecDeque<u32> = std::collections::VecDeque::new();
        let seeds = self.seeds(rows);
        crate::timing::mark("seeds");
        for key in seeds {
            // The row, in the key's low half.
            let seed = key as u32;
            if taken.get(seed as usize) {
                continue;
            }
            let Some(slot) = region.get_mut(seed as usize) else {
                continue;
            };
            let id = size.len() as u32;
            size.push(1);
            *slot = id;
            taken.set(seed as usize);
            let (mut mean, mut count) = (self.kd[seed as usize] as f64, 1.0f64);
            let mut limits = self.limits(mean);
            queue.clear();
            queue.push_back(seed);
            while let Some(j) = queue.pop_front() {
                for q in self.graph.neighbours(j as usize) {
                    let qi = q as usize;
                    if taken.get(qi) {
                        continue;
                    }
                    let b = self.kd[qi];
                    if b.is_finite() && self.close(qi, b, mean, limits) && agree(j, q) {
                        region[qi] = id;
                        taken.set(qi);
                        size[id as usize] += 1;
                        count += 1.0;
                        mean += (b as f64 - mean) / count;
                        limits = self.limits(mean);
                        queue.push_back(q);
                    }
                }
            }
        }
        (region, size)
    }
}

/// A region's absolute allowances about its running mean.
#[derive(Clone, Copy)]
struct Limits {
    tolerance: f64,
    cap: f64,
}

/// One bit per row: taken by a region.
struct Taken(Vec<u64>);

impl Taken {
    fn new(rows: usize) -> Taken {
        Taken(vec![0; rows.div_ceil(64)])
    }

    /// Whether row j is taken (a row past the end counts as taken: it
    /// must not be grown into).
    fn get(&self, j: usize) -> bool {
        self.0.get(j / 64).is_none_or(|w| w >> (j % 64) & 1 == 1)
    }

    fn set(&mut self, j: usize) {
        if let Some(w) = self.0.get_mut(j / 64) {
            *w |= 1 << (j % 64);
        }
    }
}

/// Regions of at least `min_size` points, numbered by size (largest
/// first); the others' points in no segment. Returns (segments, count).
fn numbered_by_size(region: &[u32], size: &[u32], min_size: usize) -> (Vec<i32>, usize) {
    let mut kept: Vec<u32> = (0..size.len() as u32)
        .filter(|&r| size[r as usize] as usize >= min_size.max(1))
        .collect();
    kept.sort_by_key(|&r| (std::cmp::Reverse(size[r as usize]), r));
    let mut id_of_root = vec![NO_SEGMENT; size.len()];
    for (id, &r) in kept.iter().enumerate() {
        id_of_root[r as usize] = id as i32;
    }
    let seg = region
        .par_iter()
        .map(|&r| {
            if r != NONE {
                id_of_root.get(r as usize).copied().unwrap_or(NO_SEGMENT)
            } else {
                NO_SEGMENT
            }
        })
        .collect();
    (seg, kept.len())
}

/// Sweeps until nothing changes: each leftover takes the segment most of
/// its segmented neighbours have (two at least), so leftovers fill in from
/// the segments around them. A point without k_d (seen past the grazing
/// limit) says nothing of its material: it joins only within
/// [`ATTACH_HOPS_WITHOUT_KD`] sweeps, so that a whole field of grazing
/// ground behind a sphere is not flooded into the sphere's segment from
/// where they touch. Returns how many were attached.
fn attach_leftovers(graph: &Graph, seg: &mut [i32], kd: &[f32]) -> usize {
    let mut attached = 0;
    let mut left: Vec<u32> = (0..seg.len() as u32)
        .filter(|&j| seg[j as usize] == NO_SEGMENT)
        .collect();
    let mut sweep = 0;
    while !left.is_empty() {
        sweep += 1;
        if sweep > ATTACH_HOPS_WITHOUT_KD {
            left.retain(|&j| kd.get(j as usize).is_some_and(|v| v.is_finite()));
        }
        let decided: Vec<(u32, i32)> = left
            .par_iter()
            .map(|&j| (j, majority_of_neighbours(graph.neighbours(j as usize), seg)))
            .collect();
        let before = left.len();
        for &(j, s) in &decided {
            seg[j as usize] = s;
        }
        left.retain(|&j| seg[j as usize] == NO_SEGMENT);
        attached += before - left.len();
        if left.len() == before {
            break;
        }
    }
    attached
}

/// How far (graph hops) a point without k_d may be from its segment.
pub const ATTACH_HOPS_WITHOUT_KD: usize = 3;

/// The segment most of a point's segmented neighbours have, when two at
/// least are segmented.
fn majority_of_neighbours(row: impl Iterator<Item = u32>, seg: &[i32]) -> i32 {
    let mut votes: [(i32, u8); MAX_K] = [(NO_SEGMENT, 0); MAX_K];
    let mut segmented = 0u8;
    for q in row {
        let s = seg.get(q as usize).copied().unwrap_or(NO_SEGMENT);
        if s == NO_SEGMENT {
            continue;
        }
        segmented += 1;
        if let Some(v) = votes.iter_mut().find(|v| v.0 == s || v.1 == 0) {
            v.0 = s;
            v.1 += 1;
        }
    }
    match votes.iter().max_by_key(|v| v.1) {
        Some(&(s, c)) if segmented >= 2 && c > 0 => s,
        _ => NO_SEGMENT,
    }
}

/// (a, b, edges) for each pair of segments a < b that touch in the
/// k-nearest-neighbour graph.
pub fn segment_adjacency(cloud: &PointCloud, segment: &[i32], k: usize) -> Vec<(i32, i32, u32)> {
    let index = KnnIndex::build(cloud, |i| cloud.is_valid(i) && segment[i] != NO_SEGMENT);
    let rows: Vec<Vec<(i32, i32)>> = index.map_knn(
        k.clamp(2, MAX_K) + 1,
        false,
        || (),
        |_: &mut (), j, ids| {
            let a = segment[index.sorted[j] as usize];
            ids.iter()
                .skip(1)
                .map(|&q| segment[index.sorted[q as usize] as usize])
                .filter(|&b| b != a)
                .map(|b| (a.min(b), a.max(b)))
                .collect()
        },
    );
    let mut touching: std::collections::HashMap<(i32, i32), u32> = std::collections::HashMap::new();
    for pair in rows.into_iter().flatten() {
        *touching.entry(pair).or_insert(0) += 1;
    }
    let mut out: Vec<(i32, i32, u32)> = touching.into_iter().map(|((a, b), c)| (a, b, c)).collect();
    out.sort_unstable();
    out
}

/// One row of the segment table.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SegmentRow {
    pub segment: i32,
    pub points: usize,
    pub mean_kd: f64,
    /// NaN where no point of the segment has k_s.
    pub mean_ks: f64,
    pub centroid: [f64; 3],
    /// Size of the axis-aligned bounding box.
    pub extent: [f64; 3],
}

/// Points, mean k_d and k_s, centroid and extent of each segment id 0..count.
pub fn segment_table(
    cloud: &PointCloud,
    segment: &[i32],
    kd: &[f32],
    ks: Option<&[f32]>,
    count: usize,
) -> Vec<SegmentRow> {
    let mut sums = SegmentSums::new(count);
    sums.add(cloud, segment, kd, ks);
    sums.rows()
}

/// The sums behind the segment table, added chunk by chunk (a tiled run
/// writes its output a chunk at a time).
#[derive(Clone, Debug)]
pub struct SegmentSums(Vec<SegmentAcc>);

#[derive(Clone, Debug)]
struct SegmentAcc {
    n: usize,
    kd: (f64, usize),
    ks: (f64, usize),
    sum: [f64; 3],
    lo: [f64; 3],
    hi: [f64; 3],
}

impl SegmentSums {
    pub fn new(count: usize) -> SegmentSums {
        let empty = SegmentAcc {
            n: 0,
            kd: (0.0, 0),
            ks: (0.0, 0),
            sum: [0.0; 3],
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
        };
        SegmentSums(vec![empty; count])
    }

    /// Adds the points of `cloud` (one per entry of `segment`, `kd`, `ks`).
    pub fn add(&mut self, cloud: &PointCloud, segment: &[i32], kd: &[f32], ks: Option<&[f32]>) {
        for (i, &s) in segment.iter().enumerate() {
            let Some(a) = usize::try_from(s).ok().and_then(|s| self.0.get_mut(s)) else {
                continue;
            };
            a.n += 1;
            if let Some(v) = kd.get(i).copied().filter(|v| v.is_finite()) {
                a.kd.0 += v as f64;
                a.kd.1 += 1;
            }
            if let Some(v) = ks.and_then(|k| k.get(i).copied()).filter(|v| v.is_finite()) {
                a.ks.0 += v as f64;
                a.ks.1 += 1;
            }
            let (Some(&x), Some(&y), Some(&z)) = (cloud.x.get(i), cloud.y.get(i), cloud.z.get(i))
            else {
                continue;
            };
            for (k, v) in [x, y, z].into_iter().enumerate() {
                a.sum[k] += v;
                a.lo[k] = a.lo[k].min(v);
                a.hi[k] = a.hi[k].max(v);
            }
        }
    }

    pub fn rows(&self) -> Vec<SegmentRow> {
        let mean = |(s, c): (f64, usize)| if c > 0 { s / c as f64 } else { f64::NAN };
        self.0
            .iter()
            .enumerate()
            .map(|(id, a)| SegmentRow {
                segment: id as i32,
                points: a.n,
                mean_kd: mean(a.kd),
                mean_ks: mean(a.ks),
                centroid: a.sum.map(|v| v / a.n.max(1) as f64),
                extent: [0, 1, 2].map(|k| (a.hi[k] - a.lo[k]).max(0.0)),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An organized scan seen from the origin: a 60 × 80 grid of rays onto
    /// a wall at 10 m whose right half (columns ≥ 40) is a board 3 m in
    /// front of it, all of one k_d, and a darker patch on the wall.
    fn wall_and_board() -> (PointCloud, Vec<f32>) {
        let (rows, cols) = (60u32, 80u32);
        let mut c = PointCloud {
            origin: crate::SensorOrigin::Single([0.0; 3]),
            ..Default::default()
        };
        let (mut row, mut col, mut kd) = (Vec::new(), Vec::new(), Vec::new());
        for r in 0..rows {
            for q in 0..cols {
                let (az, el) = ((q as f64 - 40.0) * 0.004, (r as f64 - 30.0) * 0.004);
                let depth = if q >= 40 { 7.0 } else { 10.0 };
                c.x.push(depth);
                c.y.push(depth * az.tan());
                c.z.push(depth * el.tan());
                row.push(r);
                col.push(q);
                let e = (((r * 31 + q * 17) % 41) as f32 / 40.0 - 0.5) * 0.02;
                let dark = q < 20 && r < 30;
                kd.push(if dark { 0.25 } else { 0.5 } * (1.0 + e));
            }
        }
        c.grid = Some(crate::cloud::Grid {
            rows,
            cols,
            row,
            col,
        });
        (c, kd)
    }

    #[test]
    fn the_grid_graph_cuts_at_depth_jumps_and_at_kd_edges() {
        let (c, kd) = wall_and_board();
        let grid = RegionOptions {
            grid: true,
            min_size: 20,
            ..Default::default()
        };
        let r = region_grow(&c, &kd, None, None, &grid);
        // Wall, board (same k_d, 3 m apart) and the dark patch; the grid's
        // columns wrap, but the seam between column 79 (board) and 0 (wall)
        // is far more than 5 % of the range apart.
        assert_eq!(r.count, 3, "{:?}", r.adjacency);
        let at = |row: usize, q: usize| r.segment[row * 80 + q];
        assert_ne!(at(50, 10), at(50, 60), "wall and board");
        assert_ne!(at(5, 5), at(50, 10), "dark patch");
        assert!(r.segment.iter().all(|&s| s != NO_SEGMENT));
        // The k nearest join the board to the wall nowhere either (3 m gap),
        // and without a grid the option falls back to them.
        let mut ungridded = c.clone();
        ungridded.grid = None;
        let knn = region_grow(&ungridded, &kd, None, None, &grid);
        assert_eq!(knn.count, 3);
        assert_eq!(
            (r.adjacency.len(), knn.adjacency.len()),
            (1, 1),
            "only the patch touches the wall: {:?} {:?}",
            r.adjacency,
            knn.adjacency
        );
    }

    /// Two touching 1 m squares of k_d 0.3 and 0.6 with 2 % noise.
    #[test]
    fn two_squares_of_different_kd_become_two_segments() {
        let mut c = PointCloud::default();
        let mut kd = Vec::new();
        for a in 0..100 {
            for b in 0..50 {
                c.x.push(a as f64 * 0.02);
                c.y.push(b as f64 * 0.02);
                c.z.push(0.0);
                let e = (((a * 31 + b * 17) % 41) as f32 / 40.0 - 0.5) * 0.04;
                kd.push(if a < 50 {
                    0.3 * (1.0 + e)
                } else {
                    0.6 * (1.0 + e)
                });
            }
        }
        kd[10] = f32::NAN;
        let r = region_grow(&c, &kd, None, None, &RegionOptions::default());
        assert_eq!(r.count, 2, "{r:?}");
        let left = r.segment[..2500]
            .iter()
            .filter(|&&s| s == r.segment[0])
            .count();
        let right = r.segment[2500..]
            .iter()
            .filter(|&&s| s == r.segment[4999])
            .count();
        assert!(left >= 2499 && right == 2500, "{left} {right}");
        assert_ne!(r.segment[0], r.segment[4999]);
        // The NaN point is attached to its square.
        assert_eq!(r.segment[10], r.segment[0]);
        let table = segment_table(&c, &r.segment, &kd, None, r.count);
        assert_eq!(table.iter().map(|t| t.points).sum::<usize>(), 5000);
        let mean: Vec<f64> = table.iter().map(|t| t.mean_kd).collect();
        assert!(
            mean.iter().any(|m| (m - 0.3).abs() < 0.005)
                && mean.iter().any(|m| (m - 0.6).abs() < 0.01),
            "{mean:?}"
        );
        assert!((table[0].extent[0] - 0.98).abs() < 1e-9);
    }
}
