//! The adaptive rule's second term: the normal's bias on a bent surface.
//!
//! The PCA plane is the surface's normal under the neighbourhood's
//! centroid. Where the scan samples one side of a curved patch more densely
//! (towards the scanner: density ∝ cos θ), the centroid lies off the point,
//! and so does the normal the plane gives; the variance of the normal alone
//! keeps falling with the size there, so it would take the largest
//! neighbourhood.

use super::moments::Moments;

/// λ0 must have grown past this multiple of its value at the probe size
/// before the growth is read as a bend: a 20-point probe reads a plane's
/// noise low by chance (its smallest eigenvalue is biased low), and below
/// 3× the planes of the accuracy table lost accuracy (at 1.5 and 2).
const BEND_GROWTH: f64 = 3.0;
/// The probe must resolve the surface: its λ0 (the noise) at most this
/// share of its λ1. Where the noise is as wide as the probe — a target at
/// 1.6 m with 1 mm spacing and 4 mm noise — λ0 grows with the size only
/// because the ball fills the noise's slab, and that is no bend.
const BEND_PROBE_NOISE: f64 = 0.1;
/// The probe must be a disc, its λ1 at least this share of its λ2: a strip
/// (a spinning scanner's beam, 20 points along one ring) says nothing of
/// the surface across it.
const BEND_PROBE_DISC: f64 = 0.5;
/// λ0 may grow from one candidate size to the next by at most this factor
/// times (k / k_prev)², a smooth bend's fastest growth (λ0 ∝ ρ⁴ ∝ k²);
/// faster is a step — the next beam of a spinning scanner, offset by its
/// own calibration, or an edge — and the bend's bias is not weighed.
pub(super) const BEND_STEP: f64 = 1.5;

/// The eigenvalues λ0 ≤ λ1 ≤ λ2 of a neighbourhood's moments.
pub(super) fn all_eigenvalues(m: &Moments) -> Option<[f64; 3]> {
    let [l0, l1] = m.low_eigenvalues()?;
    let c = m.covariance();
    Some([l0, l1, (c[0] + c[3] + c[5] - l0 - l1).max(l1)])
}

/// The squared tilt (rad²) between the plane's normal — the normal of the
/// surface under the neighbourhood's centroid — and the normal at the
/// point, on a bent surface: (κ d)², with κ² ≈ 4 (λ0 − λ0,probe) / λ1² (a
/// cylinder's sagitta over a disc of in-plane variance λ1) and d the
/// centroid's offset from the point. The variance alone keeps falling with
/// the size on a curved surface (λ0 grows as k λ1 does), so there the
/// largest neighbourhood won, and where the scan samples one side of it
/// more densely (towards the sensor: density ∝ cos θ) its centroid, and so
/// its normal, lies off the point: on a 0.3 m bronze column at 8 m the
/// incidence read 6–9° low at 40–70°.
pub(super) fn bend_bias(m: &Moments, ev: &[f64; 2], probe: [f64; 3], point: [f64; 3]) -> f64 {
    let [noise, spread, length] = probe;
    if noise > BEND_PROBE_NOISE * spread || spread < BEND_PROBE_DISC * length {
        return 0.0;
    }
    let excess = ev[0] - BEND_GROWTH * noise;
    if excess <= 0.0 || ev[1] <= 0.0 {
        return 0.0;
    }
    let c = m.centroid();
    let d2 = (c[0] - point[0]).powi(2) + (c[1] - point[1]).powi(2) + (c[2] - point[2]).powi(2);
    4.0 * excess / (ev[1] * ev[1]) * d2
}
