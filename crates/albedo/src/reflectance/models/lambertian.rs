//! Lambertian diffuse reflection: `R / Z_att = k_d cos θ` (eq. 1 with k_s = 0).

use crate::reflectance::ReflectanceModel;

pub struct Lambertian;

impl ReflectanceModel for Lambertian {
    fn name(&self) -> &'static str {
        "lambertian"
    }

    fn parameter_names(&self) -> &'static [&'static str] {
        &["kd"]
    }

    fn bounds(&self) -> &'static [(f64, f64)] {
        &[(0.0, 10.0)]
    }

    fn evaluate(&self, p: &[f64], theta: f64) -> f64 {
        p[0] * theta.cos()
    }

    fn jacobian(&self, _p: &[f64], theta: f64, out: &mut [f64]) {
        out[0] = theta.cos();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_at_sixty_degrees() {
        assert!((Lambertian.evaluate(&[0.8], 60f64.to_radians()) - 0.4).abs() < 1e-12);
        assert_eq!(Lambertian.evaluate(&[0.8], 0.0), 0.8);
    }
}
