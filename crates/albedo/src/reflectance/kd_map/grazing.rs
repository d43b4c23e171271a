//! Points seen above the grazing limit. Their own return says little of
//! k_d (d ln k_d / dθ = tan θ: at 85° a 1° error of the normal moves k_d by
//! 17 %), so they enter no fit. But the surface they lie on is mapped
//! beside them, and a hole there is a hole in every map and segmentation
//! after it: a curved object's limb (1.5 % of a cylinder's points, 3 % of a
//! sphere's lie above 80°) or the edge of a floor. So each takes the fit of
//! its nearest mapped neighbours about its own position, where those lie
//! about as close around it as they lie around each other; deeper into a
//! grazing region (a far floor whose mapped points are metres away) it
//! stays NaN. Only neighbours that may lie on its surface count: their
//! normals within [`SAME_SURFACE_DEG`] of its own (where the cloud has
//! normals; else seen at an incidence that close, which two normals that
//! far apart differ by at least), so that a floor's edge at a wall's foot
//! does not take the wall's k_d; and returning a k_d no brighter than
//! [`SAME_SURFACE_BRIGHTER`] times, no darker than [`SAME_SURFACE_DARKER`]
//! times what its own return says (another material on the same surface).

use super::{median, Fitted, KdMap, Pass, Returns, Scratch};
use crate::PointCloud;
use rayon::prelude::*;

/// A grazing point takes its mapped neighbours' fit when the farthest of
/// them is at most this many times their own neighbourhoods' typical reach.
const FILL_REACH: f64 = 2.0;

/// A neighbour seen at an incidence further than this from the grazing
/// point's (degrees) is on another surface: at a curved object's limb the
/// mapped points beside it are seen 5–25° less obliquely.
const SAME_SURFACE_DEG: f32 = 30.0;

/// A neighbour whose single-return k_d is more than this many times the
/// grazing point's own is on another material. Loose, since the grazing
/// return's own k_d is poor: a limb's normal that leans 7° off halves it.
const SAME_SURFACE_BRIGHTER: f32 = 3.0;

/// A neighbour whose single-return k_d is less than the grazing point's own
/// by more than this factor is on another material. Looser than
/// [`SAME_SURFACE_BRIGHTER`]: a grazing return reads high far more often
/// than low, since whatever else its footprint meets (the surface behind a
/// limb, the less oblique side of a curved patch) is seen less obliquely.
/// On the plaza scene's bronze, where a cylinder's limb lies across the
/// sphere behind it, the grazing points' own k_d read 5–20× their
/// neighbours'; at 3× they all stayed NaN.
const SAME_SURFACE_DARKER: f32 = 10.0;

/// Neighbours on the grazing point's surface needed for its fit.
const MIN_SAME_SURFACE: usize = 5;

/// Fits each grazing point (flag 1) from its mapped neighbours where they
/// are close, writing into `out`; returns how many were filled.
pub(super) fn fill(
    pass: &Pass,
    (cloud, flags, returns): (&PointCloud, &[u8], &Returns),
    fits: &[Fitted],
    out: &mut KdMap,
) -> usize {
    let grazing: Vec<usize> = flags
        .iter()
        .enumerate()
        .filter_map(|(i, &f)| (f == 1).then_some(i))
        .collect();
    if grazing.is_empty() || pass.index.is_empty() {
        return 0;
    }
    let normals = Normals::of(cloud);
    let filled: Vec<Option<(Fitted, u16)>> = grazing
        .par_iter()
        .map_init(Scratch::default, |s, &i| {
            fill_one(pass, s, (cloud, returns, normals.as_ref()), fits, i)
        })
        .collect();
    let mut count = 0;
    for (&i, f) in grazing.iter().zip(&filled) {
        let Some((f, sig)) = f else { continue };
        if let (Some(kd), Some(se), Some(ks), Some(signature)) = (
            out.kd.get_mut(i),
            out.kd_stderr.get_mut(i),
            out.ks.get_mut(i),
            out.signature.get_mut(i),
        ) {
            (*kd, *se, *ks, *signature) = (f.kd, f.se, f.ks, *sig);
            count += usize::from(f.kd.is_finite());
        }
    }
    count
}

/// One grazing point's fit from its mapped neighbours, and the signature it
/// was fitted under; None where they are not close around it.
fn fill_one(
    pass: &Pass,
    s: &mut Scratch,
    (cloud, returns, normals): (&PointCloud, &Returns, Option<&Normals>),
    fits: &[Fitted],
    i: usize,
) -> Option<(Fitted, u16)> {
    let index = pass.index;
    let at = [*cloud.x.get(i)?, *cloud.y.get(i)?, *cloud.z.get(i)?];
    let mut ids = std::mem::take(&mut s.ids);
    index.nearest_to(at, pass.k, &mut ids);
    same_surface(pass, (returns, normals), i, &mut ids);
    let result = close_around(index, &ids, at, fits).and_then(|p| {
        let sig = signature_of(pass, i, &ids);
        let f = pass.fit_at(s, (sig, p), &ids);
        f.kd.is_finite().then_some((f, sig))
    });
    s.ids = ids;
    result
}

/// Keeps the neighbours that may lie on the grazing point `i`'s surface;
/// none where fewer than [`MIN_SAME_SURFACE`] do.
fn same_surface(
    pass: &Pass,
    (r, normals): (&Returns, Option<&Normals>),
    i: usize,
    ids: &mut Vec<u32>,
) {
    let Some(own) = own_kd(pass, r, i) else {
        ids.clear();
        return;
    };
    let normal = normals.and_then(|n| n.at(i));
    let cos_max = (SAME_SURFACE_DEG as f64).to_radians().cos();
    let (samples, sorted) = (pass.samples, &pass.index.sorted);
    let incidence = r.incidence_deg.get(i).copied().unwrap_or(f32::NAN);
    ids.retain(|&q| {
        let q = q as usize;
        let (Some(tq), Some(kq)) = (samples.theta.get(q), samples.q.get(q)) else {
            return false;
        };
        let along = match (normal, normals, sorted.get(q)) {
            (Some(n), Some(all), Some(&c)) => {
                // |cos|: normals read from a file may not be oriented.
                all.at(c as usize)
                    .is_some_and(|m| dot(n, m).abs() >= cos_max)
            }
            _ => (tq.to_degrees() - incidence).abs() <= SAME_SURFACE_DEG,
        };
        let ratio = kq / own;
        along && (1.0 / SAME_SURFACE_DARKER..=SAME_SURFACE_BRIGHTER).contains(&ratio)
    });
    if ids.len() < MIN_SAME_SURFACE {
        ids.clear();
    }
}

/// The grazing point's own single-return k_d under the default basis.
fn own_kd(pass: &Pass, r: &Returns, i: usize) -> Option<f32> {
    let (Some(&t), Some(&range), Some(&v)) =
        (r.incidence_deg.get(i), r.range.get(i), r.intensity.get(i))
    else {
        return None;
    };
    let theta = (t as f64).to_radians();
    let gain = pass
        .options
        .gain
        .as_ref()
        .and_then(|g| g.get(i))
        .map_or(1.0, |&g| g as f64);
    let y = v as f64 / (r.attenuation.evaluate(range as f64) * gain);
    Some((y / pass.default_table.terms(theta).0.max(1e-6)) as f32)
}

/// The cloud's normals (`nx ny nz`, as the geometry stage adds them), read
/// in place.
pub(super) struct Normals<'a>([&'a crate::cloud::FieldData; 3]);

impl<'a> Normals<'a> {
    pub(super) fn of(cloud: &'a PointCloud) -> Option<Normals<'a>> {
        use crate::cloud::names::{NX, NY, NZ};
        let n = cloud.len();
        let column = |name| cloud.field(name).map(|f| &f.data).filter(|d| d.len() == n);
        Some(Normals([column(NX)?, column(NY)?, column(NZ)?]))
    }

    /// Point i's normal, where it has a finite one.
    pub(super) fn at(&self, i: usize) -> Option<[f64; 3]> {
        let [x, y, z] = self.0;
        if i >= x.len().min(y.len()).min(z.len()) {
            return None;
        }
        let n = [x.get_f64(i), y.get_f64(i), z.get_f64(i)];
        n.iter().all(|v| v.is_finite()).then_some(n)
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `at` in the index's local coordinates, where its neighbours `ids` lie
/// within [`FILL_REACH`] times the median reach of their own fits.
fn close_around(
    index: &crate::geometry::neighbours::KnnIndex,
    ids: &[u32],
    at: [f64; 3],
    fits: &[Fitted],
) -> Option<[f32; 3]> {
    if ids.len() < 3 {
        return None;
    }
    let p = [
        (at[0] - index.centre[0]) as f32,
        (at[1] - index.centre[1]) as f32,
        (at[2] - index.centre[2]) as f32,
    ];
    let far = ids
        .iter()
        .filter_map(|&q| index.local.get(q as usize))
        .map(|l| super::dist(l, &p))
        .fold(0.0, f64::max);
    let mut reach: Vec<f32> = ids
        .iter()
        .filter_map(|&q| fits.get(q as usize))
        .map(|f| f.reach)
        .filter(|r| r.is_finite() && *r > 0.0)
        .collect();
    let typical = median(&mut reach) as f64;
    (typical > 0.0 && far <= FILL_REACH * typical).then_some(p)
}

/// The signature a grazing point is fitted under: the one assigned to it,
/// else its nearest neighbour's. A grazing point is in no segment of
/// `--model auto`'s (their k_d came from its own fits,
/// [`KdMap::kd_of_own_fits`]), so it is assigned the basis even where it
/// lies on a segment with its own curve: its surface's is the one to fit.
fn signature_of(pass: &Pass, i: usize, ids: &[u32]) -> u16 {
    let options = pass.options;
    let given = options
        .assigned
        .as_ref()
        .and_then(|a| a.get(i).copied())
        .unwrap_or(u16::MAX);
    if (given as usize) < options.signatures.len() {
        return given;
    }
    if !pass.selecting() {
        return u16::MAX;
    }
    ids.first().map_or(u16::MAX, |&q| pass.choice(q as usize))
}
