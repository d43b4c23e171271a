//! Beckmann micro-facet distribution (eq. 5): `R / Z_att = k_d cos θ +
//! k_s exp(−tan²β / B²) / (π B² cos⁴β)`, with β = θ for a LiDAR.

use crate::reflectance::ReflectanceModel;

pub struct Beckmann;

impl ReflectanceModel for Beckmann {
    fn name(&self) -> &'static str {
        "beckmann"
    }

    fn parameter_names(&self) -> &'static [&'static str] {
        &["kd", "ks", "B"]
    }

    /// The paper's best aluminium fit used B = 300, so the bound is wide.
    fn bounds(&self) -> &'static [(f64, f64)] {
        &[(0.0, 10.0), (0.0, 1.0e6), (1e-3, 1000.0)]
    }

    fn evaluate(&self, p: &[f64], theta: f64) -> f64 {
        p[0] * theta.cos() + p[1] * distribution(theta, p[2])
    }

    fn jacobian(&self, p: &[f64], theta: f64, out: &mut [f64]) {
        let d = distribution(theta, p[2]);
        let b = p[2];
        let t2 = theta.tan().powi(2);
        out[0] = theta.cos();
        out[1] = d;
        // D = exp(−t²/B²)/(π B² c⁴): dD/dB = D (2t²/B³ − 2/B)
        out[2] = p[1] * d * (2.0 * t2 / b.powi(3) - 2.0 / b);
    }
}

/// The Beckmann distribution at angle θ with roughness B.
fn distribution(theta: f64, b: f64) -> f64 {
    let c = theta.cos();
    (-(theta.tan() / b).powi(2)).exp() / (std::f64::consts::PI * b * b * c.powi(4))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_value() {
        let b: f64 = 0.3;
        let want = 0.2 + 1.0 / (std::f64::consts::PI * b * b);
        assert!((Beckmann.evaluate(&[0.2, 1.0, b], 0.0) - want).abs() < 1e-12);
    }
}
