//! Gaussian micro-facet specular term (eq. 4): `R / Z_att = k_d cos θ +
//! k_s exp(−(β/m)²)`, with β = θ (radians) for a LiDAR and m the texture.

use crate::reflectance::ReflectanceModel;

pub struct Gaussian;

impl ReflectanceModel for Gaussian {
    fn name(&self) -> &'static str {
        "gaussian"
    }

    fn parameter_names(&self) -> &'static [&'static str] {
        &["kd", "ks", "m"]
    }

    fn bounds(&self) -> &'static [(f64, f64)] {
        &[(0.0, 10.0), (0.0, 10.0), (1e-3, 1.0)]
    }

    fn evaluate(&self, p: &[f64], theta: f64) -> f64 {
        p[0] * theta.cos() + p[1] * (-(theta / p[2]).powi(2)).exp()
    }

    fn jacobian(&self, p: &[f64], theta: f64, out: &mut [f64]) {
        let e = (-(theta / p[2]).powi(2)).exp();
        out[0] = theta.cos();
        out[1] = e;
        // d/dm exp(−θ²/m²) = exp(·) · 2θ²/m³
        out[2] = p[1] * e * 2.0 * theta * theta / p[2].powi(3);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn falls_to_1_over_e_at_m() {
        // The paper's best fit for aluminium used m = 0.04.
        let m = 0.04;
        let r = Gaussian.evaluate(&[0.0, 1.0, m], m);
        assert!((r - (-1.0f64).exp()).abs() < 1e-12);
        assert_eq!(Gaussian.evaluate(&[0.3, 0.2, m], 0.0), 0.5);
    }
}
