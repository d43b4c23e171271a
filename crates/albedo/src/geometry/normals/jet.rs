//! The normal at the point itself, from a quadric fitted over the chosen
//! neighbourhood (an osculating jet of degree 2, as CGAL's
//! `jet_estimate_normals`).
//!
//! Why: the PCA plane is the best plane through the neighbourhood's
//! centroid, so on a curved surface its normal is the surface's normal
//! averaged over the patch, weighted by where the points are. Near a
//! limb, where the scan samples the surface ever more sparsely towards
//! grazing, the patch reaches mostly back towards the scanner, and the
//! averaged normal leans that way: on a 0.6 m glossy column seen at
//! 60–70° the incidence came out 3–12° low, and the k_d of a surface with
//! a lobe moved with it. The height field w = a u² + b uv + c v² + d u +
//! e v + f over the PCA frame, centred on the point, has its tangent plane
//! at the point in (d, e): the curvature goes into a, b, c instead of into
//! the slope. On a plane it is the PCA normal again (a = b = c = 0 up to
//! the noise; the slope's variance is the same for a neighbourhood
//! symmetric about the point).

use super::moments::{Moments, Plane};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Fewest neighbours for a quadric (six unknowns, with room for the noise).
const MIN_POINTS: usize = 12;
/// A jet normal further than this from the PCA normal is not trusted: the
/// quadric has folded over an edge or a gap rather than bent with the
/// surface.
const MAX_TURN_DEG: f64 = 30.0;
/// The quadric replaces the plane only where its bend is real: the F
/// statistic of its three curvature terms against the tilted plane over
/// the same points (3 and k − 6 degrees of freedom) must pass this. On a
/// flat target the curvature terms are noise, and near the target's edge,
/// where the neighbourhood is one-sided, the slope a quadric extrapolates
/// to the point is much noisier than the plane's: there the PCA normal
/// stays (setup II's swatches had otherwise all come out with lobes).
const MIN_F: f64 = 10.0;
/// Nor where the quadric leaves residuals well above the surface's noise
/// (λ0 of the nearest 20, when known): a crease or a box edge is no
/// quadric, and the slope it extrapolates to the point is then worse
/// than the plane's (the sculpture preset's foundation box, 90th
/// percentile against the truth: PCA 4.3°, the jet 11.1° without this
/// check, 4.4° with it; 4 as for the edge test of `--method auto`).
const MAX_RESIDUAL_OVER_NOISE: f64 = 4.0;

/// The normal at the origin (the query point; `pts` are relative to it,
/// nearest first) of the quadric fitted to the plane's `k` points, with
/// the plane normal's sign; None where it cannot be fitted or is not
/// trusted. `noise`: the surface's noise variance along the normal, when
/// known (λ0 of a small neighbourhood).
pub(super) fn jet_normal(
    pts: &[[f64; 3]],
    plane: &Plane,
    noise: Option<f64>,
) -> Option<Vector3<f64>> {
    jet_fit(pts, plane, noise).map(|(n, _)| n)
}

/// [`jet_normal`] and the quadric's bend a + c (twice its mean curvature
/// in the frame's units, positive where it bends towards `plane.normal`).
fn jet_fit(pts: &[[f64; 3]], plane: &Plane, noise: Option<f64>) -> Option<(Vector3<f64>, f64)> {
    let pts = pts.get(..plane.k)?;
    if pts.len() < MIN_POINTS {
        return None;
    }
    let n = plane.normal;
    let (t1, t2) = tangent_frame(&n);
    let (ata, atw, ww) = normal_equations(pts, plane, &t1, &t2);
    let coef = ata.cholesky()?.solve(&atw);
    let [_, l1, l2] = plane.eigenvalues;
    // The noise in the frame's units (normal_equations divides by √(λ1 + λ2)).
    let noise = noise.map(|v| v / (l1 + l2).max(1e-300));
    if !bend_is_significant(&ata, &atw, ww, &coef, pts.len(), noise) {
        return None;
    }
    let (d, e) = (coef[3], coef[4]);
    if !(d.is_finite() && e.is_finite()) {
        return None;
    }
    let jet = (n - t1 * d - t2 * e).normalize();
    let cos_max = MAX_TURN_DEG.to_radians().cos();
    (jet.dot(&n) >= cos_max).then_some((jet, coef[0] + coef[2]))
}

/// The jet over ever larger neighbourhoods (2×, 4×, … the chosen size, up
/// to every point searched) where the chosen size showed no bend it could
/// trust: the smallest whose bend passes the quadric's tests.
///
/// Why: the adaptive rule picks small neighbourhoods where the plane's
/// bias on a bent surface outweighs its noise — at a limb, where the scan
/// samples the surface ever more sparsely, 10–30 points spanning two or
/// three scan columns. Over so few the bend is lost in the range noise
/// (on a 0.35 m cylinder at 11 m, three columns' sagitta is 1.3 mm against
/// 1.7 mm of noise along the normal), so the PCA plane stayed, leaning
/// towards the scanner: at true 80–90° the plaza scene's bronze read 4–8°
/// less, and its k_d half. The quadric over a wider patch resolves the
/// bend and is still evaluated at the point: there the error fell from
/// −3.6° to +0.1° (median), and the 90th percentile of the plaza
/// bronze's normal error above 70° from 7.8° to 1.8°.
///
/// Only where the patch bends away from the sensor (`view`: the sensor's
/// position relative to the point, where known), as at a limb: at a
/// concave junction (a floor at a wall's foot) a quadric over both passes
/// the tests too, and turned the floor's normals there by 6° → 15°
/// (median) on the street corner at 8 bits.
pub(super) fn wider_jet(
    pts: &[[f64; 3]],
    chosen: &Plane,
    noise: Option<f64>,
    view: Option<[f64; 3]>,
) -> Option<Vector3<f64>> {
    let cos_max = WIDER_JET_MAX_TURN_DEG.to_radians().cos();
    let mut k = chosen.k.min(pts.len());
    // Running sums: each size adds only the points beyond the last.
    let mut m = Moments::default();
    pts.get(..k)?.iter().for_each(|p| m.add_unit(*p));
    while k < pts.len() {
        let next = (2 * k).min(pts.len());
        pts.get(k..next)?.iter().for_each(|p| m.add_unit(*p));
        k = next;
        let wide = m.plane(k)?;
        if let Some((n, bend)) = jet_fit(pts, &wide, noise) {
            let towards = view.map(|v| Vector3::from(v).dot(&wide.normal).signum());
            if towards.is_some_and(|s| bend * s >= 0.0) {
                return None;
            }
            let n = if n.dot(&chosen.normal) < 0.0 { -n } else { n };
            return (n.dot(&chosen.normal) >= cos_max).then_some(n);
        }
    }
    None
}

/// A wider jet's normal further than this from the chosen plane's is not
/// taken: a limb's lean is under 10°, while a quadric over a box's two
/// faces passes the tests at 15–45° (30° let the 90th percentile of the
/// box faces' normal error above 70° double on the plaza scene; at 15° it
/// is a little lower than the plane's).
const WIDER_JET_MAX_TURN_DEG: f64 = 15.0;

/// Whether the quadric fits significantly better than the tilted plane
/// w = d u + e v + f (its nested sub-model, from the same sums): an F test
/// of the residual sums of squares; and, with the noise known, fits
/// about to it.
fn bend_is_significant(
    ata: &Matrix6<f64>,
    atw: &Vector6<f64>,
    ww: f64,
    coef: &Vector6<f64>,
    k: usize,
    known_noise: Option<f64>,
) -> bool {
    let lin: Matrix3<f64> = ata.fixed_view::<3, 3>(3, 3).into_owned();
    let rhs = Vector3::new(atw[3], atw[4], atw[5]);
    let Some(c) = lin.cholesky().map(|ch| ch.solve(&rhs)) else {
        return false;
    };
    let rss_plane = (ww - c.dot(&rhs)).max(0.0);
    let rss_quadric = (ww - coef.dot(atw)).max(0.0);
    let gain = (rss_plane - rss_quadric).max(0.0) / 3.0;
    let residual = rss_quadric / (k - 6) as f64;
    let smooth = known_noise.is_none_or(|v| residual <= MAX_RESIDUAL_OVER_NOISE * v);
    // Exact fits (no noise): significant when the bend explains anything.
    smooth && gain > MIN_F * residual && gain > 1e-24 * ww.max(1e-300)
}

/// Two unit tangents completing `n` to a right-handed frame.
fn tangent_frame(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    // The axis least aligned with n keeps the cross product well away from 0.
    let a = if n.x.abs() <= n.y.abs() && n.x.abs() <= n.z.abs() {
        Vector3::x()
    } else if n.y.abs() <= n.z.abs() {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let t1 = n.cross(&a).normalize();
    (t1, n.cross(&t1))
}

/// AᵀA, Aᵀw and wᵀw of the least-squares quadric w(u, v) over the points, the
/// columns of A being u², uv, v², u, v, 1, with u, v, w in units of the
/// patch's spread (√(λ1 + λ2)) so the matrix is well scaled whatever the
/// spacing. AᵀA holds only the 15 distinct monomials of degree ≤ 4, so
/// each point costs 21 sums, not 36.
fn normal_equations(
    pts: &[[f64; 3]],
    plane: &Plane,
    t1: &Vector3<f64>,
    t2: &Vector3<f64>,
) -> (Matrix6<f64>, Vector6<f64>, f64) {
    let [_, l1, l2] = plane.eigenvalues;
    let inv = 1.0 / (l1 + l2).sqrt().max(1e-12);
    let n = plane.normal;
    let (t1, t2, n) = (t1 * inv, t2 * inv, n * inv);
    // s: 1 u v uu uv vv uuu uuv uvv vvv u⁴ u³v u²v² uv³ v⁴; r: w uw vw uuw uvw vvw.
    let mut s = [0.0f64; 15];
    let mut r = [0.0f64; 6];
    let mut ww = 0.0;
    for p in pts {
        let p = Vector3::new(p[0], p[1], p[2]);
        let (u, v, w) = (p.dot(&t1), p.dot(&t2), p.dot(&n));
        let (uu, uv, vv) = (u * u, u * v, v * v);
        let terms = [
            1.0,
            u,
            v,
            uu,
            uv,
            vv,
            uu * u,
            uu * v,
            uv * v,
            vv * v,
            uu * uu,
            uu * uv,
            uu * vv,
            uv * vv,
            vv * vv,
        ];
        for (s, t) in s.iter_mut().zip(terms) {
            *s += t;
        }
        for (r, t) in r.iter_mut().zip([1.0, u, v, uu, uv, vv]) {
            *r += t * w;
        }
        ww += w * w;
    }
    // Columns u², uv, v², u, v, 1 as indices into s.
    const PRODUCT: [[usize; 6]; 6] = [
        [10, 11, 12, 6, 7, 3],
        [11, 12, 13, 7, 8, 4],
        [12, 13, 14, 8, 9, 5],
        [6, 7, 8, 3, 4, 1],
        [7, 8, 9, 4, 5, 2],
        [3, 4, 5, 1, 2, 0],
    ];
    let ata = Matrix6::from_fn(|i, j| s[PRODUCT[i][j]]);
    let atw = Vector6::new(r[3], r[4], r[5], r[1], r[2], r[0]);
    (ata, atw, ww)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane_of(pts: &[[f64; 3]]) -> Plane {
        let mut m = super::super::moments::Moments::default();
        for p in pts {
            m.add_unit(*p);
        }
        m.plane(pts.len()).unwrap()
    }

    /// Points of a cylinder of radius `r` about the z axis, sampled on one
    /// side of the query point only (as near a limb), relative to it.
    fn one_sided_cylinder(r: f64, at_deg: f64) -> Vec<[f64; 3]> {
        let a0 = at_deg.to_radians();
        let q = [r * a0.cos(), r * a0.sin(), 0.0];
        let mut pts = vec![[0.0; 3]];
        for i in 0..12 {
            for j in -4..=4 {
                let a = a0 - (i as f64 + 1.0) * 0.02;
                let z = j as f64 * 0.02;
                pts.push([r * a.cos() - q[0], r * a.sin() - q[1], z]);
            }
        }
        pts
    }

    #[test]
    fn on_a_one_sided_patch_of_a_cylinder_the_jet_finds_the_point_s_normal() {
        let at = 30.0f64;
        let pts = one_sided_cylinder(0.6, at);
        let plane = plane_of(&pts);
        let truth = Vector3::new(at.to_radians().cos(), at.to_radians().sin(), 0.0);
        let pca_err = plane.normal.dot(&truth).abs().min(1.0).acos().to_degrees();
        let jet = jet_normal(&pts, &plane, None).unwrap();
        let jet_err = jet.dot(&truth).abs().min(1.0).acos().to_degrees();
        assert!(pca_err > 5.0, "the PCA normal leans: {pca_err}°");
        assert!(jet_err < 0.1, "jet {jet_err}° (PCA {pca_err}°)");
        assert!(jet.dot(&plane.normal) > 0.0, "the PCA normal's sign kept");
    }

    /// Deterministic uniform noise of full width `width` (an LCG).
    fn uniform_noise(seed: u64, width: f64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * width
        }
    }

    #[test]
    fn on_a_noisy_plane_and_with_too_few_points_the_pca_normal_stays() {
        let mut noise = uniform_noise(12345, 0.004);
        let mut pts = vec![[0.0; 3]];
        for i in 0..12 {
            for j in -6..=6 {
                if (i, j) != (0, 0) {
                    // One-sided, as at a target's edge.
                    let (x, y) = (i as f64 * 0.01, j as f64 * 0.01);
                    pts.push([x, y, 0.3 * x - 0.2 * y + noise()]);
                }
            }
        }
        let plane = plane_of(&pts);
        assert!(jet_normal(&pts, &plane, None).is_none());
        let few = plane_of(&pts[..9]);
        assert!(jet_normal(&pts[..9], &few, None).is_none());
    }

    /// A limb of a 0.35 m cylinder: the query point on the outermost of
    /// columns 2 cm apart in arc along the view (as a scan 11 m away
    /// samples it), rows 2 cm apart, 1.5 mm of noise along the normal;
    /// nearest first.
    fn noisy_limb() -> (Vec<[f64; 3]>, Vector3<f64>) {
        let (r, at) = (0.35f64, 70f64.to_radians());
        let mut noise = uniform_noise(99, 0.0052);
        let q = [r * at.cos(), r * at.sin(), 0.0];
        let mut pts = Vec::new();
        for c in 0..12 {
            // Columns evenly spaced across the line of sight (along y).
            let y = r * at.sin() - c as f64 * 0.021;
            let a = (y / r).asin();
            for row in -10i32..=10 {
                let e = if (c, row) == (0, 0) { 0.0 } else { noise() };
                let p = [(r + e) * a.cos(), (r + e) * a.sin(), row as f64 * 0.021];
                pts.push([p[0] - q[0], p[1] - q[1], p[2]]);
            }
        }
        let d = |p: &[f64; 3]| p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
        pts.sort_by(|a, b| d(a).total_cmp(&d(b)));
        (pts, Vector3::new(at.cos(), at.sin(), 0.0))
    }

    #[test]
    fn at_a_noisy_limb_a_wider_jet_finds_the_normal_the_chosen_size_cannot() {
        let (pts, truth) = noisy_limb();
        let chosen = plane_of(&pts[..20]);
        let err = |n: &Vector3<f64>| n.dot(&truth).abs().min(1.0).acos().to_degrees();
        assert!(
            err(&chosen.normal) > 3.0,
            "the plane leans: {}°",
            err(&chosen.normal)
        );
        assert!(
            jet_normal(&pts, &chosen, Some(1.5e-6)).is_none(),
            "no bend over 20"
        );
        let wide = wider_jet(&pts, &chosen, Some(1.5e-6), Some([1.0, 0.0, 0.0])).unwrap();
        assert!(
            err(&wide) < 2.5 && err(&wide) < err(&chosen.normal) / 3.0,
            "wider jet {}° (plane {}°)",
            err(&wide),
            err(&chosen.normal)
        );
        assert!(wide.dot(&chosen.normal) > 0.0, "the plane's sign kept");
    }

    #[test]
    fn across_a_box_edge_no_wider_jet_is_taken() {
        // One face's points nearest, then the other face's beyond the edge.
        let mut pts = Vec::new();
        for i in 0..10 {
            for j in -6..=6 {
                pts.push([i as f64 * 0.01, j as f64 * 0.01, 0.0]);
            }
        }
        for i in 1..20 {
            for j in -6..=6 {
                pts.push([0.09, j as f64 * 0.01, i as f64 * 0.01]);
            }
        }
        let chosen = plane_of(&pts[..60]);
        let wide = wider_jet(&pts, &chosen, Some(1e-8), None);
        let turn = wide.map(|n| n.dot(&chosen.normal).abs().min(1.0).acos().to_degrees());
        assert!(turn.is_none_or(|t| t <= WIDER_JET_MAX_TURN_DEG), "{turn:?}");
    }
}
