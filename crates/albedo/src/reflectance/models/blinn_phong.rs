//! Blinn–Phong (eq. 2): `R / Z_att = k_d cos θ + k_BP cosⁿ α`, with α = θ for
//! a LiDAR, whose light and view directions coincide (eq. 3).

use crate::reflectance::ReflectanceModel;

pub struct BlinnPhong;

impl ReflectanceModel for BlinnPhong {
    fn name(&self) -> &'static str {
        "blinn-phong"
    }

    /// `ks` is k_BP.
    fn parameter_names(&self) -> &'static [&'static str] {
        &["kd", "ks", "n"]
    }

    fn bounds(&self) -> &'static [(f64, f64)] {
        &[(0.0, 10.0), (0.0, 10.0), (0.1, 2000.0)]
    }

    fn evaluate(&self, p: &[f64], theta: f64) -> f64 {
        let c = theta.cos();
        p[0] * c + p[1] * c.powf(p[2])
    }

    fn jacobian(&self, p: &[f64], theta: f64, out: &mut [f64]) {
        let c = theta.cos();
        let cn = c.powf(p[2]);
        out[0] = c;
        out[1] = cn;
        out[2] = if c > 0.0 { p[1] * cn * c.ln() } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specular_peak_at_normal_incidence() {
        assert!((BlinnPhong.evaluate(&[0.5, 0.3, 2.0], 0.0) - 0.8).abs() < 1e-12);
        // n = 2 (the paper's Fig. 8): cos² 60° = 1/4.
        let r = BlinnPhong.evaluate(&[0.5, 0.4, 2.0], 60f64.to_radians());
        assert!((r - (0.25 + 0.1)).abs() < 1e-12);
    }
}
