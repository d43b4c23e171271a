//! The trait every reflectance model implements, so that a new model is one
//! new file in `models/`.

use super::models::{Beckmann, BlinnPhong, Gaussian, Lambertian, OrenNayar};

/// A reflectance model: `R / Z_att = f(θ; p)` with named, bounded
/// parameters and an analytic Jacobian (for Levenberg–Marquardt fitting).
pub trait ReflectanceModel: Send + Sync {
    /// The name used in `materials.toml` (`lambertian`, `blinn-phong`, ...).
    fn name(&self) -> &'static str;

    /// Parameter names in order, as `materials.toml` writes them
    /// (`kd`, `ks`, and the shape parameter `n`, `m`, `B` or `sigma`).
    fn parameter_names(&self) -> &'static [&'static str];

    /// Lower and upper bound of each parameter.
    fn bounds(&self) -> &'static [(f64, f64)];

    /// `R / Z_att` at incidence `theta` (radians, 0 ≤ θ < π/2).
    fn evaluate(&self, params: &[f64], theta: f64) -> f64;

    /// ∂(R / Z_att)/∂p for each parameter, written into `out`.
    fn jacobian(&self, params: &[f64], theta: f64, out: &mut [f64]);

    /// Number of parameters.
    fn parameter_count(&self) -> usize {
        self.parameter_names().len()
    }
}

/// Every model, in the order reports list them.
pub static MODELS: [&dyn ReflectanceModel; 5] =
    [&Lambertian, &BlinnPhong, &Gaussian, &Beckmann, &OrenNayar];

/// The model with this `materials.toml` name.
pub fn model_by_name(name: &str) -> Option<&'static dyn ReflectanceModel> {
    MODELS.iter().copied().find(|m| m.name() == name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Central finite difference of the model in parameter j.
    fn numeric(model: &dyn ReflectanceModel, p: &[f64], theta: f64, j: usize) -> f64 {
        let h = 1e-6 * p[j].abs().max(1e-3);
        let (mut a, mut b) = (p.to_vec(), p.to_vec());
        a[j] += h;
        b[j] -= h;
        (model.evaluate(&a, theta) - model.evaluate(&b, theta)) / (2.0 * h)
    }

    proptest! {
        /// Every model's analytic Jacobian matches finite differences inside
        /// its bounds.
        #[test]
        fn jacobians_match_finite_differences(which in 0usize..5, theta in 0.0f64..1.3, u in proptest::collection::vec(0.05f64..0.95, 3)) {
            let model = MODELS[which];
            let p: Vec<f64> = model
                .bounds()
                .iter()
                .zip(&u)
                .map(|((lo, hi), t)| lo + t * (hi.min(lo + 50.0) - lo))
                .collect();
            let mut jac = vec![0.0; model.parameter_count()];
            model.jacobian(&p, theta, &mut jac);
            for (j, &analytic) in jac.iter().enumerate() {
                let num = numeric(model, &p, theta, j);
                let tol = 1e-5 * (1.0 + num.abs());
                prop_assert!(
                    (analytic - num).abs() <= tol,
                    "{} d/d{}: {} vs {} at θ {} p {:?}",
                    model.name(),
                    model.parameter_names()[j],
                    analytic,
                    num,
                    theta,
                    p
                );
            }
        }
    }

    #[test]
    fn names_are_the_materials_toml_names() {
        let names: Vec<&str> = MODELS.iter().map(|m| m.name()).collect();
        assert_eq!(
            names,
            [
                "lambertian",
                "blinn-phong",
                "gaussian",
                "beckmann",
                "oren-nayar"
            ]
        );
        assert_eq!(
            model_by_name("beckmann").map(|m| m.parameter_names()),
            Some(&["kd", "ks", "B"][..])
        );
        for m in MODELS {
            assert_eq!(m.bounds().len(), m.parameter_count(), "{}", m.name());
        }
    }
}
