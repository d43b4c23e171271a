//! The per-point k_d map (section V): eq. 1 inverted with the calibrated
//! Z_att and each point's incidence angle, by weighted least squares over its
//! neighbourhood.
//!
//! A single return is noisy, so point i's k_d (and k_s where the data allow)
//! comes from its k nearest neighbours `j`, each weighted by
//! - distance: `exp(−½ (d_ij / h)²)`, h half the distance to the k-th neighbour;
//! - intensity similarity (bilateral): `exp(−½ (δ_j / 2.5 s)²)` with `δ_j` the
//!   relative difference of neighbour j's single-point k_d estimate from the
//!   neighbourhood's median and `s` the scan's typical relative k_d noise,
//!   so a neighbour across a material boundary gets almost no weight (for
//!   a crease point, whose normal is poor, the median of its neighbours
//!   on a surface through which it passes: [`crease`]).
//!
//! Where those weights leave a highlight steeper than the default lobe
//! unfitted, the neighbours are fitted once more under a steeper one
//! ([`lobe`]).
//!
//! The model is `y = I / Z_att(r) = k_d f_d(θ) + k_s f_s(θ)` (eq. 1–5), linear
//! in (k_d, k_s) once the shape parameter (n, m, B or σ) is fixed. k_s is
//! fitted only where the neighbourhood spans enough incidence angles for
//! f_d and f_s to differ; elsewhere it is NaN and k_d is fitted alone.
//!
//! With material signatures (a `materials.toml`), each point first takes the
//! signature whose whole curve `f_m(θ)` best matches its neighbourhood, and
//! k_d is then fitted under that material's model, using only the neighbours
//! that chose the same material.

use super::angle_table::{AngleStep, AngleTable};
use super::materials::MaterialEntry;
use super::{Attenuation, ReflectanceModel};
use crate::geometry::neighbours::KnnIndex;
use crate::PointCloud;
use rayon::prelude::*;

/// The angular shape of eq. 1's bracket: a model with its shape parameters.
#[derive(Clone)]
pub struct Basis {
    pub model: &'static dyn ReflectanceModel,
    /// Every parameter of the model; k_d and k_s are ignored.
    pub params: Vec<f64>,
}

impl std::fmt::Debug for Basis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}{:?}", self.model.name(), self.params)
    }
}

impl Basis {
    /// The model with these shape parameters (after k_d and k_s).
    pub fn new(model: &'static dyn ReflectanceModel, shape: &[f64]) -> Basis {
        let names = model.parameter_names();
        let mut params = vec![0.0; names.len()];
        let first_shape = names.iter().filter(|n| **n == "kd" || **n == "ks").count();
        for (p, v) in params[first_shape..].iter_mut().zip(shape) {
            *p = *v;
        }
        Basis { model, params }
    }

    pub fn has_specular(&self) -> bool {
        self.model.parameter_names().get(1) == Some(&"ks")
    }

    /// (f_d(θ), f_s(θ)): the bracket for k_d = 1, k_s = 0 and for k_d = 0, k_s = 1.
    pub fn terms(&self, theta: f64) -> (f64, f64) {
        // On the stack: this runs for every neighbour of every point.
        let mut buf = [0.0f64; 8];
        let p = &mut buf[..self.params.len().min(8)];
        p.copy_from_slice(&self.params[..p.len()]);
        p[0] = 1.0;
        if self.has_specular() {
            p[1] = 0.0;
            let fd = self.model.evaluate(p, theta);
            p[0] = 0.0;
            p[1] = 1.0;
            (fd, self.model.evaluate(p, theta))
        } else {
            (self.model.evaluate(p, theta), 0.0)
        }
    }
}

/// A basis tabulated over 0…90° ([`AngleTable`]): the fit evaluates it
/// for every neighbour of every point.
struct Table {
    fd: AngleTable,
    fs: AngleTable,
}

impl Table {
    fn new(basis: &Basis) -> Table {
        Table::from_fn(|theta| basis.terms(theta))
    }

    fn from_fn(f: impl Fn(f64) -> (f64, f64)) -> Table {
        Table {
            fd: AngleTable::from_fn(|t| f(t).0),
            fs: AngleTable::from_fn(|t| f(t).1),
        }
    }

    #[inline]
    fn terms(&self, theta: f64) -> (f64, f64) {
        let s = AngleStep::at(theta);
        (self.fd.at(s), self.fs.at(s))
    }
}

/// A known material: its name and full curve (eq. 1 bracket with its k_d, k_s).
#[derive(Clone, Debug)]
pub struct Signature {
    pub name: String,
    pub basis: Basis,
    pub kd: f64,
    pub ks: f64,
}

impl Signature {
    /// The signature of a `materials.toml` entry, if its model is known.
    pub fn from_entry(e: &MaterialEntry) -> Option<Signature> {
        let model = super::model_by_name(&e.model)?;
        let params = e.params()?;
        let has_ks = model.parameter_names().get(1) == Some(&"ks");
        Some(Signature {
            name: e.name.clone(),
            kd: params[0],
            ks: if has_ks { params[1] } else { 0.0 },
            basis: Basis { model, params },
        })
    }

    /// The predicted `I / Z_att` at incidence θ (radians).
    pub fn predict(&self, theta: f64) -> f64 {
        let (fd, fs) = self.basis.terms(theta);
        self.kd * fd + self.ks * fs
    }
}

#[derive(Clone, Debug)]
pub struct KdOptions {
    /// Neighbourhood size of the weighted fit.
    pub k: usize,
    /// Neighbourhood size for choosing a point's material: wider than the
    /// fit's, because at steep angles the curves of several materials come
    /// close and only a wider spread of angles tells them apart.
    pub select_k: usize,
    /// Points seen at a larger incidence angle enter no fit; each takes
    /// its mapped neighbours' fit where they lie close around it, and is
    /// NaN elsewhere ([`grazing`]).
    pub grazing_limit_deg: f64,
    /// The model fitted when no signatures are given.
    pub basis: Basis,
    /// Known materials: each point is inverted under the best-matching one
    /// (at most [`MAX_SIGNATURES`]; later ones are not considered).
    pub signatures: Vec<Signature>,
    /// Weight neighbours by intensity similarity as well as distance.
    pub bilateral: bool,
    /// k_s is fitted only where the neighbours' incidence angles span this much.
    pub min_ks_spread_deg: f64,
    /// A measured angle response g(θ) (degrees, factor) to use as f_d
    /// instead of `basis`'s (a self-calibration's). `basis`'s lobe stays the
    /// specular term: g is the scene's average response, and a shiny
    /// surface's highlight on top of it is fitted where the angles allow.
    pub angle_response: Option<(Vec<f64>, Vec<f64>)>,
    /// Per-point gain dividing the intensity (a ring's, from a self-calibration).
    pub gain: Option<Vec<f32>>,
    /// Per point, the signature to invert under (e.g. its segment's material
    /// from `albedo segment --method materials`); `u16::MAX` or None: chosen
    /// per point; [`UNDER_BASIS`]: none, the point is fitted under `basis`
    /// as without signatures.
    pub assigned: Option<Vec<u16>>,
    /// The bilateral scale when it is known (a tiled run's, from the noise
    /// sample of every tile); None: estimated from the cloud's own sample.
    pub noise: Option<f64>,
    /// The frame of the neighbour search (default: the cloud's own); a
    /// tiled run gives every tile the whole cloud's, so that their
    /// neighbours are the whole cloud's.
    pub frame: Option<crate::geometry::neighbours::Frame>,
}

impl Default for KdOptions {
    fn default() -> Self {
        KdOptions {
            k: 20,
            select_k: 60,
            grazing_limit_deg: 80.0,
            basis: Basis::new(&super::models::BlinnPhong, &[20.0]),
            signatures: Vec::new(),
            bilateral: true,
            min_ks_spread_deg: 4.0,
            assigned: None,
            angle_response: None,
            gain: None,
            noise: None,
            frame: None,
        }
    }
}

/// The k_d map, in the cloud's point order.
#[derive(Clone, Debug, Default)]
pub struct KdMap {
    pub kd: Vec<f32>,
    pub kd_stderr: Vec<f32>,
    /// NaN where the neighbourhood cannot tell k_s from k_d.
    pub ks: Vec<f32>,
    /// Index into `signatures` of the material each point was inverted under
    /// (`u16::MAX` where none, or when no signatures were given).
    pub signature: Vec<u16>,
    /// Points above the grazing limit…
    pub grazing: usize,
    /// …and those of them that took their mapped neighbours' fit
    /// ([`grazing`]): the rest have none close around them and stay NaN.
    pub grazing_filled: usize,
    /// The limit the map was made with (degrees).
    pub grazing_limit_deg: f64,
    /// Points without intensity, range or incidence angle (no normal).
    pub no_geometry: usize,
    pub with_kd: usize,
    pub with_ks: usize,
    /// The typical relative noise of a single point's k_d (the bilateral scale).
    pub relative_noise: f64,
}

impl KdMap {
    /// k_d where the point's own neighbourhood was fitted: NaN where a
    /// grazing point took its neighbours' fit instead. `--model auto`
    /// grows its segments from these, so that a band of filled points at
    /// a floor's edge does not join a segment whose curve, fitted below
    /// 70°, says nothing of 80° and beyond.
    pub fn kd_of_own_fits(&self, incidence_deg: &[f32]) -> Vec<f32> {
        if self.grazing_filled == 0 {
            return self.kd.clone();
        }
        without_grazing(self.kd.clone(), incidence_deg, self.grazing_limit_deg).0
    }
}

/// `kd` with NaN where the point is seen above `limit` (degrees): the
/// points' own fits only, and how many finite values were set aside.
pub fn without_grazing(mut kd: Vec<f32>, incidence_deg: &[f32], limit: f64) -> (Vec<f32>, usize) {
    let mut set_aside = 0;
    for (v, &t) in kd.iter_mut().zip(incidence_deg) {
        if t as f64 > limit && v.is_finite() {
            *v = f32::NAN;
            set_aside += 1;
        }
    }
    (kd, set_aside)
}

/// Material signatures a k_d map can choose among.
pub const MAX_SIGNATURES: usize = 64;

/// In [`KdOptions::assigned`]: no signature, the options' basis.
pub const UNDER_BASIS: u16 = u16::MAX - 1;

/// Per-point inputs in the index's (Hilbert) order.
struct Samples {
    y: Vec<f32>,
    theta: Vec<f32>,
    /// Single-point k_d under the default basis: y / f_d(θ).
    q: Vec<f32>,
    /// Whether the point's neighbourhood is no plane (a crease: planarity
    /// under [`CREASE_PLANARITY`]), so its normal, and its k_d, are poor.
    crease: Vec<bool>,
}

/// Per-worker buffers.
#[derive(Default)]
struct Scratch {
    tmp: Vec<f32>,
    ids: Vec<u32>,
}

/// One neighbourhood's fit: k_d, its standard error, k_s (NaN where the
/// angles cannot tell it), and the distance to the farthest neighbour.
#[derive(Clone, Copy, Default)]
struct Fitted {
    kd: f32,
    se: f32,
    ks: f32,
    reach: f32,
}

/// Median of `v` (reordered in place); NaN when empty.
fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    let m = v.len() / 2;
    let (_, x, _) = v.select_nth_unstable_by(m, f32::total_cmp);
    *x
}

/// `I / Z_att(r)` and the incidence angle (radians) per point, as the
/// signature comparisons use them: NaN without intensity or geometry, and
/// θ NaN above `grazing_limit_deg`.
pub fn returns(
    cloud: &PointCloud,
    range: &[f32],
    incidence_deg: &[f32],
    attenuation: &Attenuation,
    grazing_limit_deg: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = cloud.len();
    let Some(intensity) = &cloud.intensity else {
        return (vec![f64::NAN; n], vec![f64::NAN; n]);
    };
    (0..n)
        .into_par_iter()
        .map(|i| {
            let y = intensity.values[i] as f64 / attenuation.evaluate(range[i] as f64);
            let t = incidence_deg[i] as f64;
            let theta = if t <= grazing_limit_deg {
                t.to_radians()
            } else {
                f64::NAN
            };
            (y, theta)
        })
        .unzip()
}

/// Computes the k_d map. `range` (m) and `incidence_deg` are per point (NaN
/// where unknown); `progress` gets the number of points done since its last call.
pub fn kd_map(
    cloud: &PointCloud,
    range: &[f32],
    incidence_deg: &[f32],
    attenuation: &Attenuation,
    options: &KdOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> KdMap {
    let n = cloud.len();
    let mut out = KdMap {
        kd: vec![f32::NAN; n],
        kd_stderr: vec![f32::NAN; n],
        ks: vec![f32::NAN; n],
        signature: vec![u16::MAX; n],
        grazing_limit_deg: options.grazing_limit_deg,
        ..Default::default()
    };
    let Some(intensity) = &cloud.intensity else {
        out.no_geometry = n;
        return out;
    };
    let Prepared {
        flags,
        index,
        default_table,
        sig_tables,
        samples,
    } = Prepared::new(
        cloud,
        (range, incidence_deg),
        &intensity.values,
        attenuation,
        options,
    );
    out.no_geometry = flags.iter().filter(|f| **f == 0).count();
    out.grazing = flags.iter().filter(|f| **f == 1).count();
    if index.is_empty() {
        return out;
    }
    let stride = noise_stride(n);
    let mut pass = Pass {
        index: &index,
        samples: &samples,
        options,
        tables: &sig_tables,
        default_table: &default_table,
        k: options.k.max(3),
        pass1: Vec::new(),
        noise: 0.0,
        all_assigned: all_assigned(options, n),
        normals: grazing::Normals::of(cloud),
    };
    // Each point's misfit to each curve serves only to choose its curve.
    let misfits = if pass.all_assigned {
        Vec::new()
    } else {
        signature_misfits(&samples, options, &sig_tables)
    };
    let estimate = options.noise.is_none();
    pass.pass1 = pass.first_pass(&misfits, &|i| {
        estimate && i < n && in_noise_sample(cloud.x[i], cloud.y[i], cloud.z[i], stride)
    });
    pass.noise = match options.noise {
        Some(v) if !pass.selecting() => v,
        _ => noise_of(&mut pass.pass1.iter().map(|p| p.0).collect()),
    };
    out.relative_noise = pass.noise;
    const CHUNK: usize = 4096;
    let m = index.len();
    let fits: Vec<Fitted> = index.map_knn(pass.k, true, Scratch::default, |s, j, ids| {
        if j % CHUNK == 0 {
            progress(CHUNK.min(m - j));
        }
        pass.fit(s, j, ids)
    });
    for (j, f) in fits.iter().enumerate() {
        let i = index.sorted[j] as usize;
        out.kd[i] = f.kd;
        out.kd_stderr[i] = f.se;
        out.ks[i] = f.ks;
        out.signature[i] = pass.choice(j);
    }
    let returns = Returns {
        range,
        incidence_deg,
        intensity: &intensity.values,
        attenuation,
    };
    out.grazing_filled = grazing::fill(&pass, (cloud, &flags, &returns), &fits, &mut out);
    out.with_kd = out.kd.iter().filter(|v| v.is_finite()).count();
    out.with_ks = out.ks.iter().filter(|v| v.is_finite()).count();
    out
}

/// Whether `options` give each of the `n` points its signature (or none).
fn all_assigned(options: &KdOptions, n: usize) -> bool {
    let ns = options.signatures.len();
    options.assigned.as_ref().is_some_and(|a| {
        a.len() == n && a.par_iter().all(|&v| (v as usize) < ns || v == UNDER_BASIS)
    })
}

/// Per point: 0 without a usable geometry or intensity, 1 grazing (above
/// the limit), 2 mapped.
fn point_flags(
    cloud: &PointCloud,
    range: &[f32],
    incidence_deg: &[f32],
    intensity: &[f32],
    options: &KdOptions,
) -> Vec<u8> {
    let limit = options.grazing_limit_deg;
    let usable = |i: usize| {
        let (r, t, v) = (range[i], incidence_deg[i], intensity[i]);
        cloud.is_valid(i) && r.is_finite() && r > 0.0 && t.is_finite() && v.is_finite()
    };
    (0..cloud.len())
        .into_par_iter()
        .map(|i| {
            if !usable(i) {
                0
            } else if incidence_deg[i] as f64 > limit {
                1
            } else {
                2
            }
        })
        .collect()
}

/// What each point returned, and the range correction.
struct Returns<'a> {
    range: &'a [f32],
    incidence_deg: &'a [f32],
    intensity: &'a [f32],
    attenuation: &'a Attenuation,
}

/// y = I / (Z(r) · gain), θ and single-point k_d, in the index's order.
fn samples_of(
    index: &KnnIndex,
    r: &Returns,
    options: &KdOptions,
    default_table: &Table,
    planarity: Option<&crate::cloud::FieldData>,
) -> Samples {
    let m = index.len();
    let mut s = Samples {
        y: vec![0.0; m],
        theta: vec![0.0; m],
        q: vec![0.0; m],
        crease: vec![false; m],
    };
    if let Some(p) = planarity {
        s.crease.par_iter_mut().enumerate().for_each(|(j, c)| {
            let i = index.sorted[j] as usize;
            *c = i < p.len() && (p.get_f64(i) as f32) < CREASE_PLANARITY;
        });
    }
    s.y.par_iter_mut()
        .zip(s.theta.par_iter_mut())
        .zip(s.q.par_iter_mut())
        .enumerate()
        .for_each(|(j, ((y, t), q))| {
            let i = index.sorted[j] as usize;
            let theta = (r.incidence_deg[i] as f64).to_radians();
            let z = r.attenuation.evaluate(r.range[i] as f64);
            let gain = options.gain.as_ref().map_or(1.0, |g| g[i] as f64);
            let v = r.intensity[i] as f64 / (z * gain);
            *y = v as f32;
            *t = theta as f32;
            let (fd, _) = default_table.terms(theta);
            *q = (v / fd.max(1e-6)) as f32;
        });
    s
}

/// Per point and signature, |relative misfit| (capped at 1) in 1/255
/// steps: the selection sums these over each neighbourhood, so the curves
/// are evaluated once per point instead of once per neighbour.
fn signature_misfits(samples: &Samples, options: &KdOptions, tables: &[Table]) -> Vec<u8> {
    let ns = options.signatures.len().min(MAX_SIGNATURES);
    let mut misfit = vec![0u8; samples.y.len() * ns];
    if ns > 0 {
        misfit.par_chunks_mut(ns).enumerate().for_each(|(j, row)| {
            let (theta, y) = (samples.theta[j] as f64, samples.y[j] as f64);
            for ((v, sig), table) in row.iter_mut().zip(&options.signatures).zip(tables) {
                let (fd, fs) = table.terms(theta);
                let p = (sig.kd * fd + sig.ks * fs).max(1e-6);
                *v = (((y - p) / p).abs().min(1.0) * 255.0).round() as u8;
            }
        });
    }
    misfit
}

/// Neighbours of the bilateral centre: the median single-point k_d of
/// this many nearest neighbours that chose the same material.
const BILATERAL_CENTRE: usize = 7;

/// The two passes over the neighbourhoods.
struct Pass<'a> {
    index: &'a KnnIndex,
    samples: &'a Samples,
    options: &'a KdOptions,
    tables: &'a [Table],
    default_table: &'a Table,
    k: usize,
    /// Per point: the spread of single-point k_d and the chosen signature.
    pass1: Vec<(f32, u16)>,
    /// The scan's relative k_d noise (the bilateral scale).
    noise: f64,
    /// Whether every point's signature is given (one of them, or none:
    /// [`UNDER_BASIS`]), so that none is chosen per point.
    all_assigned: bool,
    /// The cloud's normals, where it has them (a crease point's centre is
    /// taken over the neighbours on whose surface it lies).
    normals: Option<grazing::Normals<'a>>,
}

impl Pass<'_> {
    fn selecting(&self) -> bool {
        !self.options.signatures.is_empty()
    }

    fn choice(&self, j: usize) -> u16 {
        if self.selecting() {
            self.pass1[j].1
        } else {
            u16::MAX
        }
    }

    /// The relative spread of single-point k_d in a neighbourhood (robust:
    /// 1.4826 MAD / median), whose median over the scan is the bilateral scale.
    fn spread(&self, tmp: &mut Vec<f32>, ids: &[u32]) -> f32 {
        tmp.clear();
        tmp.extend(ids.iter().take(self.k).map(|&q| self.samples.q[q as usize]));
        let med = median(tmp);
        for v in tmp.iter_mut() {
            *v = (*v - med).abs();
        }
        let mad = median(tmp);
        if med > 0.0 {
            1.4826 * mad / med
        } else {
            f32::NAN
        }
    }

    /// The signature whose curve fits the neighbourhood best (least mean
    /// squared relative misfit), or the one assigned to the point.
    fn best_signature(&self, j: usize, ids: &[u32], misfit: &[u8]) -> u16 {
        let options = self.options;
        let given = options
            .assigned
            .as_ref()
            .and_then(|a| {
                let i = *self.index.sorted.get(j)? as usize;
                a.get(i).copied()
            })
            .unwrap_or(u16::MAX);
        if (given as usize) < options.signatures.len() {
            return given;
        }
        if given == UNDER_BASIS {
            return u16::MAX;
        }
        let ns = options.signatures.len();
        let mut e = [0u32; MAX_SIGNATURES];
        for &q in ids {
            let row = &misfit[q as usize * ns..(q as usize + 1) * ns];
            for (acc, &v) in e.iter_mut().zip(row) {
                *acc += (v as u32) * (v as u32);
            }
        }
        e[..ns]
            .iter()
            .enumerate()
            .min_by_key(|(_, v)| **v)
            .map_or(u16::MAX, |(c, _)| c as u16)
    }

    /// Pass 1, with signatures: each point's material (the curve that fits
    /// its wider neighbourhood best) and its spread. Without, the spread of
    /// the points `sampled` (by cloud index) is enough for the scale.
    fn first_pass(
        &self,
        misfit: &[u8],
        sampled: &(dyn Fn(usize) -> bool + Sync),
    ) -> Vec<(f32, u16)> {
        let (k, m) = (self.k, self.index.len());
        if self.selecting() {
            // The wider neighbourhood is for choosing a material; where
            // every point's is given, only the spread over the k nearest
            // is needed (the same set either way: it is a median).
            let k1 = if self.all_assigned {
                k
            } else {
                self.options.select_k.max(k)
            };
            return self
                .index
                .map_knn(k1, k1 > k, Scratch::default, |s, j, ids| {
                    (
                        self.spread(&mut s.tmp, ids),
                        self.best_signature(j, ids, misfit),
                    )
                });
        }
        (0..m)
            .into_par_iter()
            .filter(|&j| {
                self.index
                    .sorted
                    .get(j)
                    .is_some_and(|&i| sampled(i as usize))
            })
            .map_init(
                || (Vec::with_capacity(k), Vec::with_capacity(k)),
                |(ids, tmp), j| {
                    self.index.nearest(j, k, ids);
                    (self.spread(tmp, ids), u16::MAX)
                },
            )
            .collect()
    }

    /// Pass 2: the weighted fit of eq. 1 over the j-th point's
    /// neighbourhood; where the default lobe leaves a highlight unfitted,
    /// a steeper one ([`lobe`]).
    fn fit(&self, s: &mut Scratch, j: usize, ids: &[u32]) -> Fitted {
        let crease = self.samples.crease.get(j).copied().unwrap_or(false);
        let fitted = self.fit_about(s, (self.choice(j), self.index.local[j]), ids, crease);
        let default_lobe = !self.selecting() && self.options.basis.has_specular();
        if fitted.kd.is_finite() || !default_lobe || !self.options.bilateral {
            return fitted;
        }
        self.under_steeper_lobe(j, ids, fitted.reach)
            .unwrap_or(fitted)
    }

    /// The weighted fit of eq. 1 about `p` (index-local coordinates) over
    /// the neighbours `ids`, under signature `sig`.
    fn fit_at(&self, s: &mut Scratch, at: (u16, [f32; 3]), ids: &[u32]) -> Fitted {
        self.fit_about(s, at, ids, false)
    }

    /// [`fit_at`](Self::fit_at), the bilateral centre taken over the
    /// neighbours on a surface where `on_surface` (a crease point's).
    fn fit_about(
        &self,
        s: &mut Scratch,
        (sig, p): (u16, [f32; 3]),
        ids: &[u32],
        on_surface: bool,
    ) -> Fitted {
        let (options, samples, index) = (self.options, self.samples, self.index);
        let table = self.tables.get(sig as usize).unwrap_or(self.default_table);
        let centre = self.bilateral_centre(s, (sig, p), ids, on_surface);
        let far = ids
            .iter()
            .map(|&q| dist(&index.local[q as usize], &p))
            .fold(0.0, f64::max);
        let h = (far / 2.0).max(1e-6);
        let mut sums = Sums::new();
        // The scale of a signature's whole curve, for when k_s cannot be
        // told apart: y = k_d (f_d + (k_s,m / k_d,m) f_s).
        let signature = options.signatures.get(sig as usize);
        let ratio = signature.map_or(0.0, |s| s.ks / s.kd.max(1e-9));
        let mut whole = Sums::new();
        for &q in ids {
            let q = q as usize;
            if self.choice(q) != sig {
                continue;
            }
            let d = dist(&index.local[q], &p) / h;
            let mut w = (-0.5 * d * d).exp();
            if options.bilateral && centre > 0.0 {
                let delta = (samples.q[q] as f64 - centre) / centre / (2.5 * self.noise);
                w *= (-0.5 * delta * delta).exp();
            }
            let theta = samples.theta[q] as f64;
            let (fd, fs) = table.terms(theta);
            sums.add(w, samples.y[q] as f64, fd, fs, theta);
            whole.add(w, samples.y[q] as f64, fd + ratio * fs, 0.0, theta);
        }
        let has_specular = match signature {
            Some(s) => s.basis.has_specular(),
            None => options.basis.has_specular(),
        };
        let both = has_specular
            .then(|| sums.solve_both(options.min_ks_spread_deg.to_radians()))
            .flatten();
        let (kd, se, ks) = match both {
            Some((kd, se, ks)) => (kd as f32, se as f32, ks as f32),
            None => match if signature.is_some() {
                whole.solve_kd()
            } else {
                sums.solve_kd()
            } {
                Some((kd, se)) => (kd as f32, se as f32, f32::NAN),
                None => (f32::NAN, f32::NAN, f32::NAN),
            },
        };
        Fitted {
            kd,
            se,
            ks,
            reach: far as f32,
        }
    }
}

#[inline]
fn dist(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    let d = [
        (a[0] - b[0]) as f64,
        (a[1] - b[1]) as f64,
        (a[2] - b[2]) as f64,
    ];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

mod crease;
mod grazing;
mod lobe;
pub use crease::CREASE_PLANARITY;
mod noise;
mod sums;
use noise::Prepared;
pub use noise::{in_noise_sample, noise_of, noise_spreads, noise_stride};
use sums::Sums;
#[cfg(test)]
mod tests;
