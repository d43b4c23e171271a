//! Surface normals by PCA of each point's neighbourhood.
//!
//! - `pca`: the eigenvector of the smallest eigenvalue of the neighbourhood
//!   covariance. Without `--k`, each point picks its own k in 10…400: the k
//!   whose normal has the least predicted angular variance λ0 / (k (λ1 − λ0)).
//!   Planes far from edges get large neighbourhoods that average the range
//!   noise out; edges, bends and clutter get small ones. (Weinmann et al.'s
//!   eigen-entropy rule was tried first: on a scanner's anisotropic grid it
//!   picks small, line-like neighbourhoods, whose normals are poor.)
//! - `robust`: near an edge a neighbourhood holds two surfaces and PCA returns
//!   a compromise. The robust method fits a plane to each of eight
//!   half-neighbourhoods (the points behind the query point along eight
//!   tangent directions); one of them lies on the point's own side of the edge
//!   and has the least surface variation. That plane is then refined by
//!   iteratively reweighted PCA (Cauchy weights of the plane residuals) over
//!   the whole neighbourhood, which also discounts outliers.
//!
//! Curvature is the surface variation λ0/(λ0+λ1+λ2); planarity is (λ1−λ0)/λ2.

use super::neighbours::KnnIndex;
use super::GeometryError;
use crate::cloud::PointCloud;
use bend::{all_eigenvalues, bend_bias, BEND_STEP};
use moments::{Moments, Plane, Scales};
use nalgebra::Vector3;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NormalMethod {
    /// PCA (adaptive k unless fixed).
    #[default]
    Pca,
    /// Adaptive PCA, and the robust fit where the neighbourhood looks like
    /// an edge (its smallest eigenvalue grows with k instead of staying at
    /// the noise level). On cluttered real scans this flags many points and
    /// runs ~3.5× slower than `Pca`, so it is not the default.
    Auto,
    Robust,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NeighbourMode {
    /// k nearest neighbours in space.
    #[default]
    Knn,
    /// A row × column window of an organized scan, without neighbours across depth jumps.
    Grid,
}

#[derive(Clone, Debug)]
pub struct NormalOptions {
    /// A fixed neighbourhood size. None: PCA picks k per point by
    /// least predicted normal variance in `k_min..=k_max`; the robust method
    /// uses `robust_k`.
    pub k: Option<usize>,
    pub k_min: usize,
    pub k_max: usize,
    pub robust_k: usize,
    pub method: NormalMethod,
    pub neighbours: NeighbourMode,
    /// Orient normals toward the sensor origin (needs a known origin).
    pub orient: bool,
    /// Grid mode: a neighbour is rejected when its range differs from the
    /// point's by more than this fraction of the point's range.
    pub depth_jump: f64,
    /// The frame of the neighbour search (default: the cloud's own); tiled
    /// runs give each tile the whole cloud's, so that its normals are the
    /// whole cloud's.
    pub frame: Option<super::neighbours::Frame>,
    /// Adaptive PCA: where the surface is clean, the largest size's ball
    /// from small cells of points (`coarse`) instead of the 400 exact
    /// nearest neighbours; the exact rule elsewhere. ~1.6× faster on a
    /// room scan, the same accuracy; not yet the default.
    pub cells_for_large_sizes: bool,
    /// Where PCA normals are taken at the point itself from a quadric over
    /// the chosen neighbourhood ([`jet`]) where the surface bends more than
    /// its noise, not from the plane through the neighbourhood's centroid
    /// (on curved surfaces near a limb that plane leans towards the
    /// scanner). Default: with the adaptive size, whose growth of λ0 tells
    /// a bend (the pipeline turns it off for spinning scanners' frames, as
    /// the bend term). Not in the cells of `cells_for_large_sizes`.
    pub jet: JetMode,
    /// The adaptive rule weighs, beside the normal's variance, its bias on
    /// a bent surface (the plane through a one-sided neighbourhood's
    /// centroid leans off the point; `bend::bend_bias`), so that it stops
    /// growing the neighbourhood where the bias outweighs the noise. Off for
    /// spinning scanners (`pipeline` decides: a `ring` field, or KITTI's
    /// `.bin`): their beams are offset from each other by their own
    /// calibration, which grows λ0 as a bend would.
    pub bend: bool,
}

/// When the normal is taken at the point ([`NormalOptions::jet`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum JetMode {
    /// With the adaptive size: where λ0 grew by more than 1.5× from the
    /// probe to the chosen size (flat surfaces skip it and its cost).
    #[default]
    Adaptive,
    /// Also with a fixed k, where there is no probe size: tried at every
    /// point (its F and residual tests still keep the plane where no bend
    /// shows).
    Always,
    /// Never: the normal of the plane through the neighbourhood's centroid.
    Never,
}

impl Default for NormalOptions {
    fn default() -> Self {
        NormalOptions {
            k: None,
            // A terrestrial scan at 0.1° and 3 m has 5 mm spacing and ~4 mm
            // range noise: meeting 1° there takes ~300 points (the PCA normal
            // error falls as σ·spacing / R², so it needs a wide patch).
            k_min: 10,
            k_max: 400,
            robust_k: 200,
            method: NormalMethod::Pca,
            neighbours: NeighbourMode::Knn,
            orient: true,
            depth_jump: 0.05,
            frame: None,
            cells_for_large_sizes: false,
            jet: JetMode::Adaptive,
            bend: true,
        }
    }
}

/// Per-point normals, in the cloud's point order. NaN where the point is
/// invalid or its neighbourhood is degenerate.
#[derive(Clone, Debug, Default)]
pub struct Normals {
    pub nx: Vec<f32>,
    pub ny: Vec<f32>,
    pub nz: Vec<f32>,
    pub curvature: Vec<f32>,
    pub planarity: Vec<f32>,
    /// Neighbourhood size used per point (0 where no normal).
    pub k_used: Vec<u16>,
    /// Distance to the farthest neighbour searched (NaN where none, and in
    /// grid mode): a tiled run checks with it that a point's neighbourhood
    /// lay inside its tile and halo.
    pub reach: Vec<f32>,
    /// Valid points whose neighbourhood had fewer than 3 distinct points or was collinear.
    pub degenerate: usize,
    /// Points skipped because their coordinates are not a measurement.
    pub invalid: usize,
}

/// What is kept of a plane fit until it is scattered to the output arrays.
#[derive(Clone, Copy)]
struct Fit {
    normal: [f32; 3],
    curvature: f32,
    planarity: f32,
    k: u16,
    reach: f32,
}

impl Fit {
    fn new(p: &Plane) -> Fit {
        let [l0, l1, l2] = p.eigenvalues;
        Fit {
            normal: [p.normal.x as f32, p.normal.y as f32, p.normal.z as f32],
            curvature: (l0 / (l0 + l1 + l2)) as f32,
            planarity: ((l1 - l0) / l2) as f32,
            k: p.k.min(u16::MAX as usize) as u16,
            reach: f32::NAN,
        }
    }
}

/// Predicted angular variance of a PCA normal from k points (first-order
/// perturbation: var θ ≈ λ0 / (k (λ1 − λ0))). It falls with k on a noisy
/// plane, rises once the neighbourhood spans an edge or a bend, and is large
/// for a linear neighbourhood (λ1 ≈ λ0), whose normal is undetermined.
fn normal_variance(ev: &[f64; 2], k: usize) -> f64 {
    let gap = ev[1] - ev[0];
    if gap <= 0.0 {
        f64::INFINITY
    } else {
        ev[0] / (k as f64 * gap)
    }
}

/// Candidate neighbourhood sizes for the adaptive rule: geometric, ×1.25.
fn candidates(k_min: usize, k_max: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut k = k_min.max(3) as f64;
    while (k as usize) < k_max {
        out.push(k as usize);
        k = (k * 1.25).max(k + 1.0);
    }
    out.push(k_max.max(3));
    out.dedup();
    out
}

/// Scratch reused across the points of one worker: no allocation per point.
struct Scratch {
    pts: Vec<[f64; 3]>,
    residuals: Vec<f64>,
}

fn fit_pca(pts: &[[f64; 3]], scales: &Scales, adaptive: bool) -> Option<Plane> {
    fit_pca_checked(pts, scales, adaptive).map(|(p, _)| p)
}

/// λ0 at the chosen size over λ0 at the probe size, above which the
/// surface bends more than its noise over the neighbourhood and the PCA
/// normal (the patch's mean) is replaced by the normal at the point.
/// Below it the two differ by less than the noise, so flat surfaces keep
/// their PCA normal and skip the quadric's cost.
const JET_RATIO: f64 = 1.5;

/// Neighbourhood size at which the noise-level λ0 is measured.
const EDGE_PROBE_K: usize = 20;
/// λ0 at the chosen size over λ0 at the probe size beyond which a
/// neighbourhood is taken to span an edge: on a noisy plane λ0 stays near
/// σ² at every size; across an edge it grows with the size.
const EDGE_RATIO: f64 = 4.0;

/// PCA fit, and how much λ0 grew from the probe size to the chosen one
/// (None below the probe size): on a noisy plane it stays near 1; across
/// a bend or an edge it grows.
/// The neighbours come nearest first, so the moments of every candidate
/// size are running sums over one pass. (Shells of a distance histogram in
/// place of the sort were no faster once their sizes were exact; shells of
/// radii from an assumed density were faster but moved the sizes enough
/// to split the demo's sculpture.)
fn fit_pca_checked(
    pts: &[[f64; 3]],
    scales: &Scales,
    adaptive: bool,
) -> Option<(Plane, Option<Growth>)> {
    let ks = &scales.ks;
    let mut m = Moments::default();
    // (score, moments at the best size, size, its λ0): by the variance
    // alone, and with a bend's bias added.
    let mut best: Option<(f64, Moments, usize, f64)> = None;
    let mut best_bent: Option<(f64, Moments, usize, f64)> = None;
    let mut probe: Option<[f64; 3]> = None;
    // λ0 and the size at the last candidate from the probe on, and whether
    // λ0 ever jumped faster than a smooth bend lets it grow.
    let mut last: Option<(f64, usize)> = None;
    let mut stepped = false;
    let point = pts.first().copied().unwrap_or_default();
    let mut next = 0;
    for (i, p) in pts.iter().enumerate() {
        m.add_unit(*p);
        let count = i + 1;
        if count == EDGE_PROBE_K {
            probe = all_eigenvalues(&m);
        }
        if ks.get(next) != Some(&count) {
            continue;
        }
        next += 1;
        if !adaptive {
            continue;
        }
        let Some(ev) = m.low_eigenvalues() else {
            continue;
        };
        let variance = normal_variance(&ev, count);
        if variance.is_finite() && best.as_ref().is_none_or(|(b, _, _, _)| variance < *b) {
            best = Some((variance, m, count, ev[0]));
        }
        if !scales.bend {
            continue;
        }
        // Below the probe size the bend cannot be measured; it is also
        // smallest there (it grows with the size).
        let bias = probe.map_or(0.0, |probe| bend_bias(&m, &ev, probe, point));
        let score = variance + bias;
        if score.is_finite() && best_bent.as_ref().is_none_or(|(b, _, _, _)| score < *b) {
            best_bent = Some((score, m, count, ev[0]));
        }
        if probe.is_none() {
            continue;
        }
        if let Some((l0, k0)) = last {
            let smooth = (count as f64 / k0 as f64).powi(2);
            stepped |= ev[0] > BEND_STEP * smooth * l0;
        }
        last = Some((ev[0], count));
    }
    // The edge test reads λ0's growth at the size the variance alone
    // picks: the bend's smaller size would hide an edge from `auto`.
    let unbent_l0 = best.as_ref().map(|(_, _, _, l0)| *l0);
    let chosen = if stepped { best } else { best_bent.or(best) };
    let plane = match chosen {
        Some((_, moments, count, _)) => moments.plane(count)?,
        // Fixed k, or fewer neighbours than the smallest candidate: use them all.
        None => m.plane(pts.len())?,
    };
    let growth = probe.map(|[l0, _, _]| Growth {
        chosen: plane.eigenvalues[0] / l0.max(1e-30),
        unbent: unbent_l0.unwrap_or(plane.eigenvalues[0]) / l0.max(1e-30),
    });
    Some((plane, growth))
}

/// λ0 at a chosen size over λ0 at the probe size: at the size the rule
/// chose, and at the one the variance alone would have.
#[derive(Clone, Copy, Debug)]
struct Growth {
    chosen: f64,
    unbent: f64,
}

/// Plane through `centre` with unit `normal`: signed distance of `p`.
#[inline]
fn residual(p: &[f64; 3], centre: &[f64; 3], normal: &Vector3<f64>) -> f64 {
    (p[0] - centre[0]) * normal.x + (p[1] - centre[1]) * normal.y + (p[2] - centre[2]) * normal.z
}

/// Noise scale from the 25th percentile of |residual|, which stays right
/// while up to three quarters of the neighbourhood lie off the plane
/// (for Gaussian noise the 25th percentile of |r| is 0.319 σ).
fn robust_scale(
    pts: &[[f64; 3]],
    centre: &[f64; 3],
    normal: &Vector3<f64>,
    buf: &mut Vec<f64>,
) -> f64 {
    buf.clear();
    buf.extend(pts.iter().map(|p| residual(p, centre, normal).abs()));
    let q = buf.len() / 4;
    let (_, v, _) = buf.select_nth_unstable_by(q, f64::total_cmp);
    (*v / 0.319).max(1e-9)
}

/// Iteratively reweighted PCA (Tukey biweight, c = 3σ̂) from a start plane.
fn refine(
    pts: &[[f64; 3]],
    start: &Plane,
    start_centre: [f64; 3],
    buf: &mut Vec<f64>,
) -> Option<(Plane, [f64; 3], f64)> {
    let (mut normal, mut centre) = (start.normal, start_centre);
    let mut plane = *start;
    let mut sigma = robust_scale(pts, &centre, &normal, buf);
    for _ in 0..4 {
        let c = 3.0 * sigma;
        let mut m = Moments::default();
        for p in pts {
            let u = residual(p, &centre, &normal) / c;
            if u.abs() < 1.0 {
                m.add(*p, (1.0 - u * u).powi(2));
            }
        }
        let next = m.plane(pts.len())?;
        centre = m.centroid();
        normal = next.normal;
        plane = next;
        sigma = robust_scale(pts, &centre, &normal, buf);
    }
    Some((plane, centre, sigma))
}

/// Tangent directions that split a neighbourhood in halves: 12 keep every
/// edge within 15° of one of the dividing lines.
const HALF_DIRECTIONS: usize = 12;

/// Candidates: the whole neighbourhood and its half-neighbourhoods,
/// each refined; the winner is the plane the query point's own few nearest
/// neighbours sit on (small mean residual) with a small noise scale.
fn fit_robust(
    pts: &[[f64; 3]],
    scales: &Scales,
    adaptive: bool,
    buf: &mut Vec<f64>,
) -> Option<Plane> {
    let k = *scales.ks.last()?;
    let pts = &pts[..pts.len().min(k)];
    let first = fit_pca(pts, scales, adaptive)?;
    let p0 = pts[0];
    let n = first.normal;
    let (u, v) = crate::geometry::tangent_basis(&n);
    let near = &pts[..pts.len().min(5)];
    let mut best: Option<(f64, Plane)> = None;
    let mut consider = |start: Plane, centre: [f64; 3]| {
        if let Some((plane, c, sigma)) = refine(pts, &start, centre, buf) {
            let mean_near = near
                .iter()
                .map(|p| residual(p, &c, &plane.normal))
                .sum::<f64>()
                / near.len() as f64;
            let score = mean_near.abs() + sigma;
            if best.as_ref().is_none_or(|(b, _)| score < *b) {
                best = Some((score, plane));
            }
        }
    };
    let mut all = Moments::default();
    pts.iter().for_each(|p| all.add(*p, 1.0));
    if let Some(plane) = all.plane(pts.len()) {
        consider(plane, all.centroid());
    }
    for j in 0..HALF_DIRECTIONS {
        let a = j as f64 * std::f64::consts::TAU / HALF_DIRECTIONS as f64;
        let d = u * a.cos() + v * a.sin();
        let mut m = Moments::default();
        let mut count = 0;
        for p in pts {
            let r = Vector3::new(p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]);
            if r.dot(&d) <= 0.0 {
                m.add(*p, 1.0);
                count += 1;
            }
        }
        if count >= 6.max(pts.len() / 4) {
            if let Some(plane) = m.plane(count) {
                consider(plane, m.centroid());
            }
        }
    }
    best.map(|(_, mut p)| {
        p.k = pts.len();
        p
    })
}

/// Estimates a normal for every valid point. `progress` is called with the
/// number of points done since its last call.
pub fn estimate_normals(
    cloud: &PointCloud,
    options: &NormalOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Normals, GeometryError> {
    if let Some(k) = options.k {
        if k < 3 {
            return Err(GeometryError::BadK(k));
        }
    }
    if options.orient && !cloud.origin.is_known() {
        return Err(GeometryError::UnknownOrigin);
    }
    let ks = match (options.k, options.method) {
        (Some(k), _) => vec![k],
        (None, NormalMethod::Robust) => vec![options.robust_k.max(3)],
        (None, NormalMethod::Pca | NormalMethod::Auto) => candidates(options.k_min, options.k_max),
    };
    let adaptive = ks.len() > 1;
    let jet = match options.jet {
        JetMode::Adaptive => adaptive,
        JetMode::Always => true,
        JetMode::Never => false,
    };
    // The robust re-fit of `auto` works on the nearest `robust_k` (or k) points.
    let robust_k = options.k.unwrap_or(options.robust_k).max(3);
    let k_query = match options.method {
        NormalMethod::Auto => (*ks.last().unwrap_or(&20)).max(robust_k),
        _ => *ks.last().unwrap_or(&20),
    };
    let scales = Scales {
        bend: options.bend,
        ..Scales::new(ks)
    };
    let robust_scales = Scales::new(vec![robust_k]);
    // The jet moves only PCA normals: the robust fit's plane is one side of
    // an edge, which a quadric over every neighbour would bend across.
    let at_point = |pts: &[[f64; 3]], (plane, growth): (Plane, Option<Growth>), view| {
        if !jet {
            return plane;
        }
        let growth = growth.map(|g| g.chosen);
        let bent = growth.is_none_or(|g| g > JET_RATIO);
        // λ0 at the probe size: the noise, before the bend adds to it.
        let noise = growth.map(|g| plane.eigenvalues[0] / g.max(1e-300));
        let at_chosen = bent.then(|| jet::jet_normal(pts, &plane, noise)).flatten();
        let normal = at_chosen
            .or_else(|| jet::wider_jet(pts, &plane, noise, view))
            .unwrap_or(plane.normal);
        Plane { normal, ..plane }
    };
    let edge = |growth: Option<Growth>| growth.is_some_and(|g| g.unbent > EDGE_RATIO);
    // `view`: the sensor's position relative to the point, where known.
    let fit = |pts: &[[f64; 3]], buf: &mut Vec<f64>, view| match options.method {
        NormalMethod::Pca => {
            fit_pca_checked(pts, &scales, adaptive).map(|f| at_point(pts, f, view))
        }
        NormalMethod::Robust => fit_robust(pts, &scales, adaptive, buf),
        NormalMethod::Auto => match fit_pca_checked(pts, &scales, adaptive)? {
            (_, g) if edge(g) => fit_robust(pts, &robust_scales, false, buf),
            f => Some(at_point(pts, f, view)),
        },
    };
    let valid: Vec<bool> = (0..cloud.len())
        .into_par_iter()
        .map(|i| cloud.is_valid(i))
        .collect();
    // (cloud index of each fit, fits): 32 bytes a point while the tree is
    // alive, so the output arrays are allocated only after it is dropped.
    let (order, fits) = match options.neighbours {
        NeighbourMode::Knn
            if adaptive && options.method == NormalMethod::Pca && options.cells_for_large_sizes =>
        {
            let frame = options.frame.as_ref();
            coarse::fits_over_knn_and_cells(cloud, &valid, frame, &scales, progress)
        }
        NeighbourMode::Knn => {
            // The adaptive rule and the robust method (which looks at the
            // query point's nearest few) need the neighbours ordered by distance.
            let sorted = adaptive || options.method != NormalMethod::Pca;
            let search = (k_query, sorted, options.frame.as_ref());
            fits_over_knn(cloud, &valid, search, &fit, progress)
        }
        NeighbourMode::Grid => {
            let grid = cloud.grid.as_ref().ok_or(GeometryError::NoGrid)?;
            if grid.cells_for(cloud.len()).is_none() {
                return Err(GeometryError::SparseGrid(grid.rows, grid.cols, cloud.len()));
            }
            let window = GridWindow::new(grid, &valid, k_query, options.depth_jump);
            (
                (0..cloud.len() as u32).collect(),
                window.fits(cloud, &valid, &fit, progress),
            )
        }
    };
    let out = scatter_fits(cloud, &valid, order, &fits, options.orient);
    crate::timing::mark("scatter");
    Ok(out)
}

/// A plane fitted to neighbours relative to the query point (with a
/// scratch buffer), or None.
trait PlaneFit: Fn(&[[f64; 3]], &mut Vec<f64>, Option<[f64; 3]>) -> Option<Plane> + Sync {}
impl<F: Fn(&[[f64; 3]], &mut Vec<f64>, Option<[f64; 3]>) -> Option<Plane> + Sync> PlaneFit for F {}

/// The sensor's position relative to point i, where both are known.
fn view_from(cloud: &PointCloud, i: usize) -> Option<[f64; 3]> {
    let o = cloud.origin.of_point(i)?;
    let p = [*cloud.x.get(i)?, *cloud.y.get(i)?, *cloud.z.get(i)?];
    Some([o[0] - p[0], o[1] - p[1], o[2] - p[2]])
}

/// Fits over the k nearest neighbours of every valid point, in the
/// index's Hilbert order: (cloud index of each fit, fits).
fn fits_over_knn(
    cloud: &PointCloud,
    valid: &[bool],
    (k_query, sorted, frame): (usize, bool, Option<&super::neighbours::Frame>),
    fit: &impl PlaneFit,
    progress: &(dyn Fn(usize) + Sync),
) -> (Vec<u32>, Vec<Option<Fit>>) {
    let index = KnnIndex::build_about(cloud, |i| valid[i], frame);
    const CHUNK: usize = 4096;
    let fits = index.map_knn(
        k_query,
        sorted,
        || Scratch {
            pts: Vec::with_capacity(k_query),
            residuals: Vec::with_capacity(k_query),
        },
        |s, j, ids| {
            s.pts.clear();
            // Relative to the query point, from the index's Hilbert-ordered
            // copy (f32 about the cloud's centre: 0.06 mm at 1 km), which
            // is in cache where the cloud's own arrays are not.
            let p = index.local[j];
            for &q in ids {
                let l = index.local[q as usize];
                s.pts.push([
                    (l[0] - p[0]) as f64,
                    (l[1] - p[1]) as f64,
                    (l[2] - p[2]) as f64,
                ]);
            }
            if j % CHUNK == 0 {
                progress(CHUNK.min(index.len() - j));
            }
            let distinct = s.pts.iter().skip(1).any(|p| *p != s.pts[0]);
            let plane = if distinct {
                let i = index.sorted.get(j).map_or(usize::MAX, |&i| i as usize);
                fit(&s.pts, &mut s.residuals, view_from(cloud, i))
            } else {
                None
            };
            let far = s
                .pts
                .iter()
                .map(|q| q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
            let reach = far.fold(0.0, f64::max).sqrt() as f32;
            plane.map(|p| Fit {
                reach,
                ..Fit::new(&p)
            })
        },
    );
    crate::timing::mark("knn + fits");
    (index.into_order(), fits)
}

/// Neighbours of an organized scan: a row × column window around each
/// point (columns wrap around), cut where the range jumps.
struct GridWindow<'a> {
    grid: &'a crate::cloud::Grid,
    /// The point in each cell (u32::MAX: none), row by row.
    cell: Vec<u32>,
    rows: usize,
    cols: usize,
    /// Cells on each side of the centre.
    half: isize,
    depth_jump: f64,
}

impl<'a> GridWindow<'a> {
    fn new(grid: &'a crate::cloud::Grid, valid: &[bool], k_query: usize, depth_jump: f64) -> Self {
        let (rows, cols) = (grid.rows as usize, grid.cols as usize);
        let mut cell = vec![u32::MAX; rows * cols];
        for (i, _) in valid.iter().enumerate().filter(|(_, v)| **v) {
            let (r, c) = (grid.row[i] as usize, grid.col[i] as usize);
            if r < rows && c < cols {
                cell[r * cols + c] = i as u32;
            }
        }
        let half = ((((k_query as f64).sqrt() - 1.0) / 2.0).ceil() as isize).max(1);
        GridWindow {
            grid,
            cell,
            rows,
            cols,
            half,
            depth_jump,
        }
    }

    /// Point i's neighbours relative to it (itself first, then the nearest
    /// rings of cells first, so fixed-k prefixes are compact).
    fn gather(&self, cloud: &PointCloud, i: usize, pts: &mut Vec<[f64; 3]>) {
        let range = |i: usize| {
            let o = cloud.origin.of_point(i).unwrap_or([0.0; 3]);
            ((cloud.x[i] - o[0]).powi(2)
                + (cloud.y[i] - o[1]).powi(2)
                + (cloud.z[i] - o[2]).powi(2))
            .sqrt()
        };
        let (r0, c0) = (self.grid.row[i] as isize, self.grid.col[i] as isize);
        let rp = range(i);
        pts.clear();
        let p0 = [cloud.x[i], cloud.y[i], cloud.z[i]];
        pts.push([0.0; 3]);
        for ring in 1..=self.half {
            for dr in -ring..=ring {
                for dc in -ring..=ring {
                    if dr.abs() != ring && dc.abs() != ring {
                        continue;
                    }
                    let (r, c) = (r0 + dr, (c0 + dc).rem_euclid(self.cols as isize));
                    if r < 0 || r >= self.rows as isize {
                        continue;
                    }
                    let q = self.cell[r as usize * self.cols + c as usize];
                    if q == u32::MAX {
                        continue;
                    }
                    let q = q as usize;
                    if (range(q) - rp).abs() > self.depth_jump * rp {
                        continue;
                    }
                    pts.push([cloud.x[q] - p0[0], cloud.y[q] - p0[1], cloud.z[q] - p0[2]]);
                }
            }
        }
    }

    /// A fit for every valid point, in the cloud's order.
    fn fits(
        &self,
        cloud: &PointCloud,
        valid: &[bool],
        fit: &impl PlaneFit,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Vec<Option<Fit>> {
        let side = (2 * self.half + 1) as usize;
        let mut fits: Vec<Option<Fit>> = vec![None; cloud.len()];
        fits.par_iter_mut()
            .enumerate()
            .with_min_len(4096)
            .for_each_init(
                || Scratch {
                    pts: Vec::with_capacity(side * side),
                    residuals: Vec::new(),
                },
                |s, (i, slot)| {
                    if !valid[i] {
                        return;
                    }
                    self.gather(cloud, i, &mut s.pts);
                    if i % 4096 == 0 {
                        progress(4096);
                    }
                    let distinct = s.pts.iter().skip(1).any(|p| *p != s.pts[0]);
                    let plane = if distinct && s.pts.len() >= 3 {
                        fit(&s.pts, &mut s.residuals, view_from(cloud, i))
                    } else {
                        None
                    };
                    *slot = plane.map(|p| Fit::new(&p));
                },
            );
        fits
    }
}

/// The fits, in the order `order` gives, scattered into the cloud's order
/// (in parallel), each normal turned toward its scan's sensor if `orient`.
fn scatter_fits(
    cloud: &PointCloud,
    valid: &[bool],
    order: Vec<u32>,
    fits: &[Option<Fit>],
    orient: bool,
) -> Normals {
    let n = cloud.len();
    let mut out = Normals {
        nx: crate::cloud::filled(n, f32::NAN),
        ny: crate::cloud::filled(n, f32::NAN),
        nz: crate::cloud::filled(n, f32::NAN),
        curvature: crate::cloud::filled(n, f32::NAN),
        planarity: crate::cloud::filled(n, f32::NAN),
        k_used: vec![0; n],
        reach: crate::cloud::filled(n, f32::NAN),
        degenerate: 0,
        invalid: valid.iter().filter(|v| !**v).count(),
    };
    // Each point's place in the fit order (u32::MAX: not fitted), then the
    // outputs filled in parallel in the cloud's order.
    // (Relaxed atomics: plain stores, filled in parallel without unsafe.)
    use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
    let place: Vec<AtomicU32> = (0..n)
        .into_par_iter()
        .with_min_len(1 << 14)
        .map(|_| AtomicU32::new(u32::MAX))
        .collect();
    order
        .par_iter()
        .enumerate()
        .with_min_len(1 << 14)
        .for_each(|(j, &i)| place[i as usize].store(j as u32, Relaxed));
    drop(order);
    let degenerate = std::sync::atomic::AtomicUsize::new(0);
    out.nx
        .par_iter_mut()
        .zip(out.ny.par_iter_mut())
        .zip(out.nz.par_iter_mut())
        .zip(out.curvature.par_iter_mut())
        .zip(out.planarity.par_iter_mut())
        .zip(out.k_used.par_iter_mut())
        .zip(out.reach.par_iter_mut())
        .enumerate()
        .with_min_len(4096)
        .for_each(
            |(i, ((((((nx, ny), nz), curvature), planarity), k_used), reach))| {
                let j = place[i].load(Relaxed);
                if j == u32::MAX || !valid[i] {
                    return;
                }
                let Some(fit) = fits.get(j as usize).copied().flatten() else {
                    degenerate.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    return;
                };
                let mut nrm = fit.normal.map(|v| v as f64);
                if orient {
                    if let Some(o) = cloud.origin.of_point(i) {
                        let to_sensor = [o[0] - cloud.x[i], o[1] - cloud.y[i], o[2] - cloud.z[i]];
                        let dot: f64 = (0..3).map(|a| nrm[a] * to_sensor[a]).sum();
                        if dot < 0.0 {
                            nrm = nrm.map(|v| -v);
                        }
                    }
                }
                (*nx, *ny, *nz) = (nrm[0] as f32, nrm[1] as f32, nrm[2] as f32);
                *curvature = fit.curvature;
                *planarity = fit.planarity;
                *k_used = fit.k;
                *reach = fit.reach;
            },
        );
    out.degenerate = degenerate.into_inner();
    out
}

mod bend;
mod coarse;
mod jet;
mod moments;
#[cfg(test)]
mod tests;
