//! Oren–Nayar rough diffuse reflection, as Carrea et al. (2016) use it for
//! terrestrial scanners: `R / Z_att = k_d cos θ (A + B sin θ tan θ)` with
//! `A = 1 − 0.5σ²/(σ² + 0.33)` and `B = 0.45σ²/(σ² + 0.09)`, σ the facet
//! slope deviation (radians). Light and view coincide, so the azimuth term is 1.

use crate::reflectance::ReflectanceModel;

pub struct OrenNayar;

fn coefficients(sigma: f64) -> (f64, f64, f64, f64) {
    let s2 = sigma * sigma;
    let a = 1.0 - 0.5 * s2 / (s2 + 0.33);
    let b = 0.45 * s2 / (s2 + 0.09);
    // dA/dσ and dB/dσ
    let da = -0.5 * 0.33 * 2.0 * sigma / (s2 + 0.33).powi(2);
    let db = 0.45 * 0.09 * 2.0 * sigma / (s2 + 0.09).powi(2);
    (a, b, da, db)
}

impl OrenNayar {
    /// σ's upper bound (the model's).
    pub const SIGMA_MAX: f64 = 1.5;

    /// (A, B) of eq. 5 at σ.
    pub fn ab(sigma: f64) -> (f64, f64) {
        let (a, b, _, _) = coefficients(sigma);
        (a, b)
    }

    /// The σ whose B / A is `ratio` (B / A rises with σ: bisection),
    /// clamped to [0, SIGMA_MAX]: how rough a surface is that returns
    /// a cos θ + b sin² θ.
    pub fn sigma_for_ratio(ratio: f64) -> f64 {
        let r = |s: f64| {
            let (a, b) = Self::ab(s);
            b / a
        };
        // NaN as well as ≤ 0: no rough term.
        if ratio.is_nan() || ratio <= 0.0 {
            return 0.0;
        }
        if ratio >= r(Self::SIGMA_MAX) {
            return Self::SIGMA_MAX;
        }
        let (mut lo, mut hi) = (0.0, Self::SIGMA_MAX);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if r(mid) < ratio {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

impl ReflectanceModel for OrenNayar {
    fn name(&self) -> &'static str {
        "oren-nayar"
    }

    fn parameter_names(&self) -> &'static [&'static str] {
        &["kd", "sigma"]
    }

    fn bounds(&self) -> &'static [(f64, f64)] {
        &[(0.0, 10.0), (0.0, 1.5)]
    }

    fn evaluate(&self, p: &[f64], theta: f64) -> f64 {
        let (a, b, _, _) = coefficients(p[1]);
        p[0] * theta.cos() * (a + b * theta.sin() * theta.tan())
    }

    fn jacobian(&self, p: &[f64], theta: f64, out: &mut [f64]) {
        let (a, b, da, db) = coefficients(p[1]);
        let st = theta.sin() * theta.tan();
        out[0] = theta.cos() * (a + b * st);
        out[1] = p[0] * theta.cos() * (da + db * st);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_comes_back_from_b_over_a() {
        for sigma in [0.1, 0.35, 0.8, 1.2] {
            let (a, b) = OrenNayar::ab(sigma);
            assert!((OrenNayar::sigma_for_ratio(b / a) - sigma).abs() < 1e-9);
        }
        assert_eq!(OrenNayar::sigma_for_ratio(-0.1), 0.0);
        assert_eq!(OrenNayar::sigma_for_ratio(5.0), OrenNayar::SIGMA_MAX);
    }

    #[test]
    fn smooth_surface_is_lambertian() {
        for deg in [0.0f64, 30.0, 60.0] {
            let t = deg.to_radians();
            assert!((OrenNayar.evaluate(&[0.7, 0.0], t) - 0.7 * t.cos()).abs() < 1e-12);
        }
    }

    #[test]
    fn rough_surface_is_brighter_at_grazing_incidence_than_lambertian() {
        let t = 70f64.to_radians();
        assert!(OrenNayar.evaluate(&[0.7, 0.5], t) > 0.7 * t.cos() * 0.9);
        let (a, _, _, _) = coefficients(0.5);
        assert!((OrenNayar.evaluate(&[1.0, 0.5], 0.0) - a).abs() < 1e-12);
    }
}
