//! `albedo reflectance --model auto`: the scene's own material curves,
//! with no library.
//!
//! One fixed lobe (n = 20) is not a shiny object's: where its highlight
//! sweeps across a curved surface, k_d under the default model drifts with
//! the angle, by a factor of two on a glossy bronze. The data to fix it are
//! in the scan: a curved surface is seen over a wide span of angles, and its
//! points together pin down k_d, k_s and the lobe's shape (eq. 2) where no
//! neighbourhood of twenty points can. So the map is made twice:
//! 1. the default map, grown into regions by k_d and merged where one
//!    fitted model explains the union as well (`albedo segment --method
//!    region --merge-by-model`);
//! 2. each merged segment seen over a wide enough span of angles, and
//!    fitted well by one model, becomes a signature, and the map is made
//!    again with them as with `--materials`: each point is inverted under
//!    the curve that fits its wider neighbourhood best.

use crate::cloud::PointCloud;
use crate::reflectance::kd_map::{MAX_SIGNATURES, UNDER_BASIS};
use crate::reflectance::{
    models::{BlinnPhong, OrenNayar},
    Basis, KdMap, Signature,
};
use crate::segment::{
    fit_segments, merge_by_model, region_grow, segment_medians, ModelMergeOptions, RegionOptions,
    SegmentModel, NO_SEGMENT, ROUGH,
};
use rayon::prelude::*;

/// What makes a segment's model a signature.
#[derive(Clone, Debug)]
pub struct AutoOptions {
    /// Points with a usable sample, at least.
    pub min_points: usize,
    /// The span of incidence angles (5th to 95th percentile, degrees), at
    /// least: below it k_d and the lobe trade off.
    pub min_span_deg: f64,
    /// The robust relative spread (1.4826 MAD) of the segment's samples
    /// about its model, at most; each sample's residual counted beyond what
    /// `normal_error_deg` of error in its angle explains.
    pub max_rms: f64,
    /// The normals' typical error on a small curved surface (degrees): on
    /// a steep lobe a sample's θ that far off moves the curve by more than
    /// the intensity noise (cos³⁰ θ falls 9 % per degree at 10°), so a
    /// shiny object's curve would be refused for its normals' noise.
    pub normal_error_deg: f64,
    /// How closely (the same robust spread) a touching segment must follow
    /// a curve, level included, to adopt it. Looser than `max_rms`: each
    /// point's level is fitted again under the curve, so a close material
    /// that adopts it keeps its own k_d and takes only the angular shape.
    pub adopt_spread: f64,
    /// The lobe's peak k_s / k_d, at least: a weaker lobe is what the
    /// default map fits already.
    pub min_lobe: f64,
    /// The lobe's peak k_s / k_d, at least, where no single scan sees the
    /// segment over `min_span_deg` (two stations, each at about one angle):
    /// the curve then rests on the level difference between the views
    /// alone, which the joint calibration's errors along a plane make too.
    /// At 8 bits a matte wall seen at 3–13° from one station and 24–39°
    /// from the other got k_s / k_d = 0.11 and its views then differed by
    /// a gain; a glossy sign film seen so fits 0.9.
    pub min_lobe_between_views: f64,
    /// Samples seen above this incidence are left out of the curves: at a
    /// curved surface's limb a 1° error of the normal moves cos θ by 5 %.
    pub max_fit_angle_deg: f64,
    /// A rough curve (Oren–Nayar) only for a segment whose r cos θ (on a
    /// plane, its distance from the scanner) spreads by this much at least
    /// (1.4826 MAD over the median).
    pub min_depth_spread: f64,
}

impl Default for AutoOptions {
    fn default() -> Self {
        AutoOptions {
            min_points: 200,
            min_span_deg: 20.0,
            max_rms: 0.05,
            normal_error_deg: 1.0,
            adopt_spread: 0.10,
            min_lobe: 0.1,
            min_lobe_between_views: 0.3,
            max_fit_angle_deg: 70.0,
            min_depth_spread: 0.1,
        }
    }
}

/// The scene's signatures, which points take which, and how they were found.
#[derive(Clone, Debug, Default)]
pub struct SceneCurves {
    pub signatures: Vec<Signature>,
    /// Per point, the signature to invert under, or [`UNDER_BASIS`].
    pub assigned: Vec<u16>,
    /// Segments after growing and merging.
    pub segments: usize,
    /// Of them, with their own curve and adopting a touching one's.
    pub own: usize,
    pub adopting: usize,
    /// Segments whose lobe was seen only between views and too weak to
    /// tell from the calibration's errors (`min_lobe_between_views`).
    pub weak_between_views: usize,
}

/// The scene's own curves from a first k_d map (made under `basis`).
pub fn scene_curves(
    cloud: &PointCloud,
    map: &KdMap,
    (range, incidence_deg): (&[f32], &[f32]),
    (basis, angle_response): (&Basis, Option<&AngleResponse>),
    options: &AutoOptions,
) -> SceneCurves {
    let (theta, y) = map_samples(
        map,
        incidence_deg,
        (basis, angle_response),
        options.max_fit_angle_deg,
    );
    let kd = map.kd_of_own_fits(incidence_deg);
    let samples = SceneSamples {
        kd: (&kd, &map.kd_stderr),
        range,
        theta: &theta,
        y: &y,
        scan: None,
    };
    curves_of_samples(cloud, &samples, options)
}

/// What the scene's curves are found from, per point: the first map's
/// k_d and its error (to grow segments), the range, and the map's samples
/// (θ, y) from [`map_samples`]; for several scans pooled, which scan.
pub struct SceneSamples<'a> {
    pub kd: (&'a [f32], &'a [f32]),
    pub range: &'a [f32],
    pub theta: &'a [f64],
    pub y: &'a [f64],
    pub scan: Option<&'a [u16]>,
}

/// [`scene_curves`] from samples already taken: of one scan, or of
/// several scans of one frame pooled into one cloud, so that a surface
/// they all see is one segment with one curve fitted over the angles of
/// every view (a flat glossy sign seen at one angle from each station has
/// no spread of angles in either scan alone).
pub fn curves_of_samples(
    cloud: &PointCloud,
    samples: &SceneSamples,
    options: &AutoOptions,
) -> SceneCurves {
    let (theta, y, range) = (samples.theta, samples.y, samples.range);
    let regions = region_grow(
        cloud,
        samples.kd.0,
        Some(samples.kd.1),
        None,
        &RegionOptions::default(),
    );
    let merged = merge_by_model(
        &regions.segment,
        regions.count,
        (theta, y),
        &regions.adjacency,
        &ModelMergeOptions {
            rough: true,
            ..Default::default()
        },
    );
    let new_id = |s: i32| {
        usize::try_from(s)
            .ok()
            .and_then(|s| merged.remap.get(s).copied())
            .unwrap_or(NO_SEGMENT)
    };
    let segment: Vec<i32> = regions.segment.iter().map(|&s| new_id(s)).collect();
    let count = merged.models.len();
    let models = trimmed_models(&segment, count, (theta, y));
    let spread = angle_tolerant_spreads(&segment, &models, (theta, y, samples.scan), options);
    let spans = angle_spans(&segment, count, (theta, y), samples.scan);
    let depth = depth_spreads(&segment, count, (range, theta), (y, samples.scan));
    // Per segment, its signature's index.
    let mut chosen: Vec<Option<u16>> = vec![None; count];
    let mut signatures: Vec<Signature> = Vec::new();
    let mut weak_between_views = 0;
    for (s, m) in models.iter().enumerate() {
        let lobed = m.kd > 0.0 && m.ks >= options.min_lobe * m.kd;
        // On a plane r cos θ is its distance from the scanner: the angle
        // follows the range, and a rough curve fitted to one plane would
        // take in the range correction's error (a wall seen from two
        // stations then disagrees). A lobe is narrow enough not to.
        let lobed = lobed
            && (m.shape != ROUGH || depth.get(s).is_some_and(|&d| d >= options.min_depth_spread));
        let wide = spans
            .get(s)
            .is_some_and(|d| d.pooled >= options.min_span_deg);
        let close = spread.get(s).is_some_and(|&d| d <= options.max_rms);
        if lobed && wide && close && m.samples >= options.min_points {
            // Seen over enough angles only between the views: the lobe
            // must stand out of what the calibration's errors make.
            let between_views = spans
                .get(s)
                .is_some_and(|d| d.widest_view < options.min_span_deg);
            if between_views && m.ks < options.min_lobe_between_views * m.kd {
                weak_between_views += 1;
                continue;
            }
            if signatures.len() >= MAX_SIGNATURES {
                break;
            }
            if let Some(c) = chosen.get_mut(s) {
                *c = Some(signatures.len() as u16);
                signatures.push(signature_of(s, m));
            }
        }
    }
    let own = signatures.len();
    let touching: Vec<(usize, usize)> = regions
        .adjacency
        .iter()
        .filter_map(|&(a, b, _)| {
            let (a, b) = (
                usize::try_from(new_id(a)).ok()?,
                usize::try_from(new_id(b)).ok()?,
            );
            (a != b).then_some((a, b))
        })
        .collect();
    let adopting = adopt_touching_curves(
        (&segment, theta, y),
        &touching,
        (&signatures, &mut chosen),
        (options.adopt_spread, options.normal_error_deg),
    );
    let assigned = segment
        .iter()
        .map(|&s| {
            usize::try_from(s)
                .ok()
                .and_then(|s| chosen.get(s).copied().flatten())
                .unwrap_or(UNDER_BASIS)
        })
        .collect();
    SceneCurves {
        signatures,
        assigned,
        segments: count,
        own,
        adopting,
        weak_between_views,
    }
}

/// A segment without a curve of its own (seen over too few angles: the
/// highlight's core on a shiny object) takes a touching segment's where
/// that curve, level included, follows its samples within `max_spread`
/// (each residual beyond what its normal's error explains, as for the
/// own curves): the
/// best such, in rounds until none changes. Returns how many adopted.
fn adopt_touching_curves(
    (segment, theta, y): (&[i32], &[f64], &[f64]),
    touching: &[(usize, usize)],
    (signatures, chosen): (&[Signature], &mut [Option<u16>]),
    (max_spread, normal_error_deg): (f64, f64),
) -> usize {
    let sigma_theta = normal_error_deg.to_radians();
    let mut adopted = 0;
    loop {
        // Per (segment without a curve, candidate curve): the samples'
        // relative misfits.
        let mut candidates: std::collections::BTreeMap<(usize, u16), Vec<f32>> = Default::default();
        for &(a, b) in touching {
            for (x, o) in [(a, b), (b, a)] {
                if let (None, Some(Some(c))) = (chosen.get(x).copied().flatten(), chosen.get(o)) {
                    candidates.entry((x, *c)).or_default();
                }
            }
        }
        if candidates.is_empty() {
            return adopted;
        }
        for ((&s, &t), &v) in segment.iter().zip(theta).zip(y) {
            let Ok(s) = usize::try_from(s) else { continue };
            if !(t.is_finite() && v.is_finite() && v > 0.0) {
                continue;
            }
            for ((_, c), acc) in candidates.range_mut((s, 0)..=(s, u16::MAX)) {
                let Some(sig) = signatures.get(*c as usize) else {
                    continue;
                };
                let p = sig.predict(t).max(1e-9);
                let tolerance = angle_tolerance(sig, t, sigma_theta, max_spread);
                acc.push((((v - p) / p) / tolerance).abs() as f32);
            }
        }
        let mut best: std::collections::BTreeMap<usize, (f64, u16)> = Default::default();
        for ((s, c), mut misfit) in candidates {
            // Robust (1.4826 × the median): a few wrong normals at an edge
            // must not keep a segment off its surface's curve.
            let Some(m) = median(&mut misfit) else {
                continue;
            };
            let spread = 1.4826 * m;
            if spread <= max_spread && best.get(&s).is_none_or(|b| spread < b.0) {
                best.insert(s, (spread, c));
            }
        }
        if best.is_empty() {
            return adopted;
        }
        for (s, (_, c)) in best {
            if let Some(slot) = chosen.get_mut(s) {
                *slot = Some(c);
                adopted += 1;
            }
        }
    }
}

/// A measured angle response g(θ): degrees and factors (a
/// self-calibration's `[angle]`).
pub type AngleResponse = (Vec<f64>, Vec<f64>);

/// What the map says each point returns, y = k_d f_d(θ) + k_s f_s(θ) (I/Z
/// smoothed over its neighbourhood), and θ in radians. f_d is the one the
/// map was made with: the basis's, or a self-calibration's g(θ), so that
/// y is the map's own prediction and a segment's curve is fitted to it
/// afresh (a glossy paint falls as cos θ under its lobe, not as the
/// scene's average g). NaN above `max_deg`.
pub fn map_samples(
    map: &KdMap,
    incidence_deg: &[f32],
    (basis, angle_response): (&Basis, Option<&AngleResponse>),
    max_deg: f64,
) -> (Vec<f64>, Vec<f64>) {
    map.kd
        .iter()
        .zip(&map.ks)
        .zip(incidence_deg)
        .map(|((&kd, &ks), &inc)| {
            let t = (inc as f64).to_radians();
            if inc.is_nan() || inc as f64 > max_deg {
                return (t, f64::NAN);
            }
            let (mut fd, fs) = basis.terms(t);
            if let Some((deg, factor)) = angle_response {
                fd = crate::reflectance::attenuation::interpolate(deg, factor, inc as f64);
            }
            let s = if ks.is_finite() { ks as f64 } else { 0.0 };
            (t, kd as f64 * fd + s * fs)
        })
        .unzip()
}

/// The scene's curves as a picture: each curve over its k_d (its shape:
/// how I/Z falls with the angle on that surface), the samples of the
/// points that take one (I/Z predicted by the first map, over the curve's
/// k_d), and the scene's own diffuse term beside them (g(θ) under a
/// self-calibration, else the default model's cos θ): where a curve
/// leaves that one, the surface is shiny or rough.
pub fn plot_scene_curves(
    path: &std::path::Path,
    signatures: &[Signature],
    assigned: &[u16],
    (theta, y): (&[f64], &[f64]),
    (basis, angle_response): (&Basis, Option<&AngleResponse>),
) -> crate::error::Result<()> {
    let degrees: Vec<f64> = (0..=85).map(f64::from).collect();
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = signatures
        .iter()
        .map(|s| {
            let kd = s.kd.max(f64::MIN_POSITIVE);
            let pts = degrees
                .iter()
                .map(|&d| (d, s.predict(d.to_radians()) / kd))
                .collect();
            (s.name.clone(), pts)
        })
        .collect();
    let scene = degrees
        .iter()
        .map(|&d| match angle_response {
            Some((deg, factor)) => (
                d,
                crate::reflectance::attenuation::interpolate(deg, factor, d),
            ),
            None => (d, basis.terms(d.to_radians()).0),
        })
        .collect();
    curves.push(("the scene's diffuse term (the default map's)".into(), scene));
    // A few thousand samples per curve show its spread; drawing every
    // point of a large scan would cost more than the rest of the plot.
    let mut per = vec![0usize; signatures.len()];
    for &a in assigned {
        if let Some(c) = per.get_mut(a as usize) {
            *c += 1;
        }
    }
    let stride: Vec<usize> = per.iter().map(|&c| (c / 2_000).max(1)).collect();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    let mut seen = vec![0usize; signatures.len()];
    for ((&a, &t), &v) in assigned.iter().zip(theta).zip(y) {
        let (Some(s), Some(k), Some(&step)) = (
            signatures.get(a as usize),
            seen.get_mut(a as usize),
            stride.get(a as usize),
        ) else {
            continue;
        };
        *k += 1;
        if *k % step == 0 {
            xs.push(t.to_degrees());
            ys.push(v / s.kd.max(f64::MIN_POSITIVE));
        }
    }
    crate::render::plots::scatter_with_curves(
        path,
        "--model auto: each surface's own curve",
        "incidence θ (°)",
        "I / Z over the curve's k_d",
        &xs,
        &ys,
        &curves,
    )
    .map_err(|e| crate::error::Error::Usage(format!("{}: {e}", path.display())))
}

/// Each segment's model refitted without the samples its first fit
/// misses by more than three robust spreads (a least-squares fit bends
/// its lobe to reach a few outliers), and the robust spread (1.4826 MAD
/// of the relative residuals) of the refit.
fn trimmed_models(
    segment: &[i32],
    count: usize,
    (theta, y): (&[f64], &[f64]),
) -> Vec<SegmentModel> {
    let spread_of = |models: &[SegmentModel]| -> (Vec<f64>, Vec<f64>) {
        // Each segment's curve once (a name and a basis table: made per
        // sample they had been a tenth of `--model auto`'s time).
        let curves: Vec<Signature> = models
            .iter()
            .enumerate()
            .map(|(k, m)| signature_of(k, m))
            .collect();
        let residual: Vec<f64> = segment
            .iter()
            .zip(theta.iter().zip(y))
            .map(|(&s, (&t, &v))| {
                let curve = usize::try_from(s).ok().and_then(|s| curves.get(s));
                match curve {
                    Some(c) if v.is_finite() => {
                        let p = c.predict(t).max(1e-9);
                        (v - p) / p
                    }
                    _ => f64::NAN,
                }
            })
            .collect();
        let mut per: Vec<Vec<f32>> = vec![Vec::new(); count];
        for (&s, &r) in segment.iter().zip(&residual) {
            if let Some(p) = usize::try_from(s).ok().and_then(|s| per.get_mut(s)) {
                if r.is_finite() {
                    p.push(r.abs() as f32);
                }
            }
        }
        let spread = per
            .iter_mut()
            .map(|v| median(v).map_or(f64::INFINITY, |m| 1.4826 * m))
            .collect();
        (residual, spread)
    };
    // Weights are 1/y²: a few samples far below their segment's level (a
    // wrong normal at a box's edge) would steer the first fit. Those go first.
    let level = segment_medians(segment, count, y);
    let keep: Vec<bool> = segment
        .iter()
        .zip(y)
        .map(|(&s, &v)| {
            usize::try_from(s)
                .ok()
                .and_then(|s| level.get(s))
                .is_some_and(|&l| v >= 0.3 * l)
        })
        .collect();
    let mut models = fit_segments(segment, count, (theta, y), (&keep, true));
    // Three rounds of trimming at three robust spreads: each fit is closer
    // to the bulk, and so is the next spread.
    for _ in 0..3 {
        let (residual, spread) = spread_of(&models);
        let keep: Vec<bool> = segment
            .iter()
            .zip(&residual)
            .map(|(&s, &r)| {
                let limit = usize::try_from(s)
                    .ok()
                    .and_then(|s| spread.get(s))
                    .map_or(0.0, |&d| (3.0 * d).max(0.02));
                r.abs() <= limit
            })
            .collect();
        models = fit_segments(segment, count, (theta, y), (&keep, true));
    }
    models
}

/// Per segment, the robust spread (1.4826 MAD) of its samples' relative
/// residuals about its curve, each divided by √(1 + (σ_θ · d ln f/dθ / s)²)
/// with σ_θ = `normal_error_deg` and s = `max_rms`: the effective-variance
/// residual of a fit with errors in both coordinates (Orear 1982), so that
/// where the curve is steep a sample is not held to account for the part
/// of its miss that its normal's error explains; where the curve is flat
/// it is the plain relative residual. The curve is judged by its shape:
/// each scan's samples are taken about their own level (the median ratio
/// to the curve), because every point's level is fitted again under the
/// curve, and two stations see one surface at two ranges, where the
/// calibration's errors differ. ∞ for a segment with no samples.
fn angle_tolerant_spreads(
    segment: &[i32],
    models: &[SegmentModel],
    (theta, y, scan): (&[f64], &[f64], Option<&[u16]>),
    options: &AutoOptions,
) -> Vec<f64> {
    let curves: Vec<Signature> = models
        .iter()
        .enumerate()
        .map(|(k, m)| signature_of(k, m))
        .collect();
    let sigma_theta = options.normal_error_deg.to_radians();
    let scans = scan.map_or(1, |s| s.iter().map(|&k| k as usize + 1).max().unwrap_or(1));
    // Per sample: its (segment, scan) slot, its ratio to the curve, and the
    // tolerance its curve's slope gives it.
    let samples: Vec<(usize, f64, f64)> = (0..segment.len())
        .into_par_iter()
        .filter_map(|i| {
            let s = usize::try_from(*segment.get(i)?).ok()?;
            let (t, v) = (*theta.get(i)?, *y.get(i)?);
            let c = curves.get(s)?;
            if !(v.is_finite() && t.is_finite()) {
                return None;
            }
            let p = c.predict(t).max(1e-9);
            let tolerance = angle_tolerance(c, t, sigma_theta, options.max_rms);
            let k = scan.and_then(|c| c.get(i)).map_or(0, |&k| k as usize);
            Some((s * scans + k, v / p, tolerance))
        })
        .collect();
    let mut ratios: Vec<Vec<f32>> = vec![Vec::new(); models.len() * scans];
    for &(slot, ratio, _) in &samples {
        if let Some(r) = ratios.get_mut(slot) {
            r.push(ratio as f32);
        }
    }
    let level: Vec<f64> = ratios
        .iter_mut()
        .map(|r| median(r).unwrap_or(1.0))
        .collect();
    let mut per: Vec<Vec<f32>> = vec![Vec::new(); models.len()];
    for (slot, ratio, tolerance) in samples {
        let l = level.get(slot).copied().filter(|l| *l > 0.0).unwrap_or(1.0);
        if let Some(p) = per.get_mut(slot / scans) {
            p.push(((ratio / l - 1.0) / tolerance).abs() as f32);
        }
    }
    per.iter_mut()
        .map(|v| median(v).map_or(f64::INFINITY, |m| 1.4826 * m))
        .collect()
}

/// √(1 + (σ_θ · d ln f/dθ / s)²) for `curve` at θ: how much more a sample
/// may miss it where it is steep, for its normal's error σ_θ (radians),
/// against the relative spread s a gate allows.
fn angle_tolerance(curve: &Signature, t: f64, sigma_theta: f64, scale: f64) -> f64 {
    let h = 0.25f64.to_radians();
    let (lo, hi) = ((t - h).max(0.0), t + h);
    let slope = (curve.predict(hi).max(1e-9).ln() - curve.predict(lo).max(1e-9).ln()) / (hi - lo);
    (1.0 + (sigma_theta * slope / scale.max(1e-6)).powi(2)).sqrt()
}

/// The median of `v` (reordered), if any.
fn median(v: &mut [f32]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*m as f64)
}

/// Per segment, the robust relative spread of r cos θ (1.4826 MAD over
/// the median; 0 on a plane, whatever the angles; ∞ with no samples).
fn depth_spreads(
    segment: &[i32],
    count: usize,
    (range, theta): (&[f32], &[f64]),
    (y, scan): (&[f64], Option<&[u16]>),
) -> Vec<f64> {
    // Per (segment, scan): a plane seen from two stations has two depths,
    // one per station, and is still a plane.
    let scans = scan.map_or(1, |s| s.iter().map(|&k| k as usize + 1).max().unwrap_or(1));
    let mut per: Vec<Vec<f64>> = vec![Vec::new(); count * scans];
    for (i, (((&s, &r), &t), &v)) in segment.iter().zip(range).zip(theta).zip(y).enumerate() {
        let k = scan.and_then(|c| c.get(i)).map_or(0, |&k| k as usize);
        let slot = usize::try_from(s).ok().map(|s| s * scans + k);
        if let Some(p) = slot.and_then(|s| per.get_mut(s)) {
            let d = r as f64 * t.cos();
            if v.is_finite() && d.is_finite() && d > 0.0 {
                p.push(d);
            }
        }
    }
    per.chunks_mut(scans)
        .map(|views| {
            // The scan that sees most of the segment.
            let Some(v) = views.iter_mut().max_by_key(|v| v.len()) else {
                return f64::INFINITY;
            };
            relative_spread(v)
        })
        .collect()
}

/// 1.4826 × the median absolute deviation over the median (∞ when empty).
fn relative_spread(v: &mut [f64]) -> f64 {
    let median = |v: &mut [f64]| {
        let mid = v.len() / 2;
        *v.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    if v.is_empty() {
        return f64::INFINITY;
    }
    let m = median(v);
    let mut dev: Vec<f64> = v.iter().map(|d| (d - m).abs()).collect();
    1.4826 * median(&mut dev) / m
}

/// A segment's span of incidence angles (5th to 95th percentile,
/// degrees): over all its samples, and the widest that one scan alone sees.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Spans {
    pooled: f64,
    widest_view: f64,
}

/// Each segment's [`Spans`]; without `scan` (one scan) the widest view is
/// the whole.
fn angle_spans(
    segment: &[i32],
    count: usize,
    (theta, y): (&[f64], &[f64]),
    scan: Option<&[u16]>,
) -> Vec<Spans> {
    // Degrees per (segment, scan); the pooled span from all of a segment's.
    let mut per: std::collections::BTreeMap<(usize, u16), Vec<f32>> = Default::default();
    for (i, ((&s, &t), &v)) in segment.iter().zip(theta).zip(y).enumerate() {
        let Ok(s) = usize::try_from(s) else { continue };
        if s < count && t.is_finite() && v.is_finite() {
            let view = scan.and_then(|k| k.get(i).copied()).unwrap_or(0);
            per.entry((s, view))
                .or_default()
                .push(t.to_degrees() as f32);
        }
    }
    let mut spans = vec![
        Spans {
            pooled: 0.0,
            widest_view: 0.0
        };
        count
    ];
    let mut pooled: Vec<f32> = Vec::new();
    let mut views = per.into_iter().peekable();
    while let Some(((s, _), mut first)) = views.next() {
        let mut widest = span_5_95(&mut first);
        pooled.clear();
        pooled.extend_from_slice(&first);
        while let Some(((_, _), mut more)) = views.next_if(|((t, _), _)| *t == s) {
            widest = widest.max(span_5_95(&mut more));
            pooled.extend_from_slice(&more);
        }
        if let Some(out) = spans.get_mut(s) {
            *out = Spans {
                pooled: span_5_95(&mut pooled),
                widest_view: widest,
            };
        }
    }
    spans
}

/// The 5th to 95th percentile span of `v` (sorted in place); 0 for fewer
/// than two values.
fn span_5_95(v: &mut [f32]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    v.sort_by(f32::total_cmp);
    let at = |q: f64| {
        v.get(((v.len() - 1) as f64 * q).round() as usize)
            .map_or(0.0, |&x| x as f64)
    };
    at(0.95) - at(0.05)
}

/// A segment's model as a signature (a lobe-less one with the usual n,
/// which its k_s = 0 makes irrelevant). A rough fit, k_d cos θ + k_s sin² θ,
/// is Oren–Nayar with B / A = k_s / k_d.
fn signature_of(segment: usize, m: &SegmentModel) -> Signature {
    if m.shape == ROUGH && m.ks > 0.0 && m.kd > 0.0 {
        let sigma = OrenNayar::sigma_for_ratio(m.ks / m.kd);
        let (a, _) = OrenNayar::ab(sigma);
        return Signature {
            name: format!(
                "segment {segment}: kd {:.3} sigma {sigma:.2} (rough)",
                m.kd / a
            ),
            basis: Basis::new(&OrenNayar, &[sigma]),
            kd: m.kd / a,
            ks: 0.0,
        };
    }
    let n = if m.shape.is_finite() { m.shape } else { 20.0 };
    let name = if m.ks > 0.0 {
        format!(
            "segment {segment}: kd {:.3} ks {:.3} n {:.1}",
            m.kd, m.ks, n
        )
    } else {
        format!("segment {segment}: kd {:.3}", m.kd)
    };
    Signature {
        name,
        basis: Basis::new(&BlinnPhong, &[n]),
        kd: m.kd,
        ks: m.ks.max(0.0),
    }
}

#[cfg(test)]
mod tests;
