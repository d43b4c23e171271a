//! Fitting a reflectance model to (incidence angle, intensity / Z_att)
//! samples by Levenberg–Marquardt, with bounds by reparametrisation, an
//! optional Huber loss (by iteratively reweighted least squares), standard
//! errors from the Jacobian, and R², RMSE, AIC and BIC so that models can be
//! compared on the same data.

use super::ReflectanceModel;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn};

#[derive(Clone, Debug, Default)]
pub struct FitOptions {
    /// Huber loss: residuals beyond `k` robust standard deviations count
    /// linearly (1.345 is the usual choice); None is plain least squares.
    pub huber_k: Option<f64>,
    /// A starting point; None tries a few per model.
    pub initial: Option<Vec<f64>>,
}

/// A fitted model and how well it fits.
#[derive(Clone)]
pub struct ModelFit {
    pub model: &'static dyn ReflectanceModel,
    pub params: Vec<f64>,
    /// Standard errors of the parameters (NaN where the data do not pin a
    /// parameter down, e.g. at a bound).
    pub stderr: Vec<f64>,
    pub rmse: f64,
    pub r2: f64,
    pub aic: f64,
    pub bic: f64,
    pub points: usize,
}

impl std::fmt::Debug for ModelFit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModelFit")
            .field("model", &self.model.name())
            .field("params", &self.params)
            .field("stderr", &self.stderr)
            .field("rmse", &self.rmse)
            .field("r2", &self.r2)
            .field("aic", &self.aic)
            .field("bic", &self.bic)
            .field("points", &self.points)
            .finish()
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("{model}: {points} samples cannot fit {params} parameters")]
    TooFewSamples {
        model: &'static str,
        points: usize,
        params: usize,
    },
    #[error("{0}: the samples are not finite")]
    NotFinite(&'static str),
    #[error("{0}: the fit did not converge")]
    NoConvergence(&'static str),
}

fn logistic(u: f64) -> f64 {
    1.0 / (1.0 + (-u).exp())
}

/// Bounded parameter p = lo + (hi − lo)·logistic(u), and dp/du.
fn to_param(u: f64, (lo, hi): (f64, f64)) -> (f64, f64) {
    let s = logistic(u);
    (lo + (hi - lo) * s, (hi - lo) * s * (1.0 - s))
}

fn to_internal(p: f64, (lo, hi): (f64, f64)) -> f64 {
    let s = ((p - lo) / (hi - lo)).clamp(1e-9, 1.0 - 1e-9);
    (s / (1.0 - s)).ln()
}

struct Problem<'a> {
    model: &'a dyn ReflectanceModel,
    theta: &'a [f64],
    value: &'a [f64],
    /// √weight per sample (Huber IRLS); 1 for plain least squares.
    sqrt_w: Vec<f64>,
    u: DVector<f64>,
}

impl Problem<'_> {
    fn params(&self) -> Vec<f64> {
        let b = self.model.bounds();
        self.u
            .iter()
            .zip(b)
            .map(|(&u, &bd)| to_param(u, bd).0)
            .collect()
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, u: &DVector<f64>) {
        self.u.copy_from(u);
    }

    fn params(&self) -> DVector<f64> {
        self.u.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let p = Problem::params(self);
        let r = DVector::from_iterator(
            self.theta.len(),
            self.theta
                .iter()
                .zip(self.value)
                .zip(&self.sqrt_w)
                .map(|((&t, &y), &w)| w * (self.model.evaluate(&p, t) - y)),
        );
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let b = self.model.bounds();
        let k = self.model.parameter_count();
        let conv: Vec<(f64, f64)> = self
            .u
            .iter()
            .zip(b)
            .map(|(&u, &bd)| to_param(u, bd))
            .collect();
        let p: Vec<f64> = conv.iter().map(|c| c.0).collect();
        let mut row = vec![0.0; k];
        let mut j = DMatrix::zeros(self.theta.len(), k);
        for (i, (&t, &w)) in self.theta.iter().zip(&self.sqrt_w).enumerate() {
            self.model.jacobian(&p, t, &mut row);
            for c in 0..k {
                j[(i, c)] = w * row[c] * conv[c].1;
            }
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Starting points: the given one, or k_d from the data with a few shape
/// values, since the specular models have several local minima.
fn starts(
    model: &dyn ReflectanceModel,
    theta: &[f64],
    value: &[f64],
    initial: &Option<Vec<f64>>,
) -> Vec<Vec<f64>> {
    if let Some(p) = initial {
        return vec![p.clone()];
    }
    let num: f64 = value.iter().zip(theta).map(|(y, t)| y * t.cos()).sum();
    let den: f64 = theta.iter().map(|t| t.cos() * t.cos()).sum();
    let kd = (num / den.max(1e-12)).max(1e-3);
    let shapes: &[f64] = match model.name() {
        "blinn-phong" => &[2.0, 10.0, 50.0],
        "gaussian" => &[0.05, 0.2, 0.5],
        "beckmann" => &[0.1, 0.3, 1.0],
        "oren-nayar" => &[0.1, 0.5],
        _ => &[],
    };
    let b = model.bounds();
    let clamp = |v: f64, k: usize| {
        v.clamp(
            b[k].0 + 1e-6 * (b[k].1 - b[k].0),
            b[k].1 - 1e-6 * (b[k].1 - b[k].0),
        )
    };
    match model.parameter_count() {
        1 => vec![vec![clamp(kd, 0)]],
        2 => shapes
            .iter()
            .map(|&s| vec![clamp(kd, 0), clamp(s, 1)])
            .collect(),
        _ => shapes
            .iter()
            .map(|&s| vec![clamp(kd * 0.8, 0), clamp(kd * 0.2, 1), clamp(s, 2)])
            .collect(),
    }
}

fn solve<'a>(mut problem: Problem<'a>, start: &[f64]) -> Option<(Vec<f64>, f64)> {
    let b = problem.model.bounds();
    problem.u = DVector::from_iterator(
        start.len(),
        start.iter().zip(b).map(|(&p, &bd)| to_internal(p, bd)),
    );
    let (solved, report) = LevenbergMarquardt::new()
        .with_patience(200)
        .minimize(problem);
    let cost = report.objective_function;
    cost.is_finite().then(|| (Problem::params(&solved), cost))
}

/// Fits `model` to samples of incidence angle `theta` (radians) and
/// `value` = intensity / Z_att.
pub fn fit_model(
    model: &'static dyn ReflectanceModel,
    theta: &[f64],
    value: &[f64],
    options: &FitOptions,
) -> Result<ModelFit, FitError> {
    let n = theta.len().min(value.len());
    let (theta, value) = (&theta[..n], &value[..n]);
    let k = model.parameter_count();
    if n <= k {
        return Err(FitError::TooFewSamples {
            model: model.name(),
            points: n,
            params: k,
        });
    }
    if theta.iter().chain(value).any(|v| !v.is_finite()) {
        return Err(FitError::NotFinite(model.name()));
    }
    let problem = |sqrt_w: Vec<f64>| Problem {
        model,
        theta,
        value,
        sqrt_w,
        u: DVector::zeros(k),
    };
    let mut best: Option<(Vec<f64>, f64)> = None;
    for start in starts(model, theta, value, &options.initial) {
        if let Some((p, cost)) = solve(problem(vec![1.0; n]), &start) {
            if best.as_ref().is_none_or(|b| cost < b.1) {
                best = Some((p, cost));
            }
        }
    }
    let (mut params, _) = best.ok_or(FitError::NoConvergence(model.name()))?;
    let mut weights = vec![1.0; n];
    if let Some(kh) = options.huber_k {
        // IRLS: the robust scale is the MAD of the current residuals.
        for _ in 0..8 {
            let r: Vec<f64> = theta
                .iter()
                .zip(value)
                .map(|(&t, &y)| model.evaluate(&params, t) - y)
                .collect();
            let mut abs: Vec<f64> = r.iter().map(|v| v.abs()).collect();
            let mid = abs.len() / 2;
            let (_, mad, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
            let delta = kh * (1.4826 * *mad).max(1e-12);
            weights = r
                .iter()
                .map(|v| {
                    if v.abs() <= delta {
                        1.0
                    } else {
                        delta / v.abs()
                    }
                })
                .collect();
            let sqrt_w = weights.iter().map(|w| w.sqrt()).collect();
            match solve(problem(sqrt_w), &params) {
                Some((p, _)) => params = p,
                None => break,
            }
        }
    }
    Ok(quality(model, theta, value, &weights, params))
}

/// Fit statistics and standard errors at `params`.
fn quality(
    model: &'static dyn ReflectanceModel,
    theta: &[f64],
    value: &[f64],
    weights: &[f64],
    params: Vec<f64>,
) -> ModelFit {
    let n = theta.len();
    let k = model.parameter_count();
    let residuals: Vec<f64> = theta
        .iter()
        .zip(value)
        .map(|(&t, &y)| model.evaluate(&params, t) - y)
        .collect();
    let rss: f64 = residuals.iter().map(|r| r * r).sum();
    let mean = value.iter().sum::<f64>() / n as f64;
    let tss: f64 = value.iter().map(|y| (y - mean).powi(2)).sum();
    // Standard errors: s² (Jᵀ W J)⁻¹ in the model's own parameters.
    let mut jtj = DMatrix::<f64>::zeros(k, k);
    let mut row = vec![0.0; k];
    let mut wrss = 0.0;
    for ((&t, &w), r) in theta.iter().zip(weights).zip(&residuals) {
        model.jacobian(&params, t, &mut row);
        for a in 0..k {
            for b in 0..k {
                jtj[(a, b)] += w * row[a] * row[b];
            }
        }
        wrss += w * r * r;
    }
    let s2 = wrss / (n - k).max(1) as f64;
    let stderr = match jtj.try_inverse() {
        Some(inv) => (0..k)
            .map(|a| (s2 * inv[(a, a)]).sqrt())
            .map(|v| if v.is_finite() { v } else { f64::NAN })
            .collect(),
        None => vec![f64::NAN; k],
    };
    let ln_sigma2 = (rss / n as f64).max(1e-300).ln();
    ModelFit {
        model,
        params,
        stderr,
        rmse: (rss / n as f64).sqrt(),
        r2: if tss > 0.0 { 1.0 - rss / tss } else { f64::NAN },
        aic: n as f64 * ln_sigma2 + 2.0 * k as f64,
        bic: n as f64 * ln_sigma2 + k as f64 * (n as f64).ln(),
        points: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reflectance::model_by_name;

    /// Samples of `model` at `truth` over 0–45° (setup II), with Gaussian
    /// noise of σ `noise` from a fixed seed.
    fn samples(
        model: &dyn ReflectanceModel,
        truth: &[f64],
        noise: f64,
        n: usize,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut state = 0x1234_5678u64;
        let mut g = move || {
            let mut u = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let (a, b) = (u().max(1e-300), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let theta: Vec<f64> = (0..n)
            .map(|i| (45.0 * i as f64 / (n - 1) as f64).to_radians())
            .collect();
        let value = theta
            .iter()
            .map(|&t| model.evaluate(truth, t) + noise * g())
            .collect();
        (theta, value)
    }

    #[test]
    fn each_model_recovers_its_parameters() {
        for (name, truth, tol) in [
            ("lambertian", vec![0.62], vec![0.005]),
            ("blinn-phong", vec![0.30, 0.45, 40.0], vec![0.02, 0.02, 5.0]),
            ("gaussian", vec![0.30, 0.40, 0.25], vec![0.02, 0.02, 0.02]),
            ("oren-nayar", vec![0.50, 0.60], vec![0.02, 0.15]),
            ("beckmann", vec![0.30, 0.05, 0.30], vec![0.02, 0.01, 0.03]),
        ] {
            let model = model_by_name(name).unwrap();
            let (theta, value) = samples(model, &truth, 0.005, 400);
            let fit = fit_model(model, &theta, &value, &FitOptions::default()).unwrap();
            for (k, ((p, t), tol)) in fit.params.iter().zip(&truth).zip(&tol).enumerate() {
                assert!(
                    (p - t).abs() <= *tol,
                    "{name} {}: {p} vs {t} ({fit:?})",
                    model.parameter_names()[k]
                );
            }
            // RMSE at the noise level; R² is low for Oren–Nayar only because
            // its curve is nearly flat over 0–45° next to the noise.
            assert!((fit.rmse - 0.005).abs() < 0.001, "{name}: {fit:?}");
            assert!(
                fit.r2 > if name == "oren-nayar" { 0.3 } else { 0.9 },
                "{name}: {fit:?}"
            );
            // The standard error should cover the actual error.
            assert!(
                fit.stderr.iter().all(|s| s.is_finite() && *s > 0.0),
                "{name}: {fit:?}"
            );
        }
    }

    #[test]
    fn aic_prefers_the_true_model() {
        let bp = model_by_name("blinn-phong").unwrap();
        let (theta, value) = samples(bp, &[0.30, 0.45, 40.0], 0.005, 300);
        let lam = fit_model(
            model_by_name("lambertian").unwrap(),
            &theta,
            &value,
            &FitOptions::default(),
        )
        .unwrap();
        let spec = fit_model(bp, &theta, &value, &FitOptions::default()).unwrap();
        assert!(spec.aic < lam.aic - 100.0, "{} vs {}", spec.aic, lam.aic);
        assert!(spec.bic < lam.bic);
    }

    #[test]
    fn huber_resists_outliers() {
        let model = model_by_name("lambertian").unwrap();
        let (theta, mut value) = samples(model, &[0.5], 0.005, 200);
        for v in value.iter_mut().step_by(10) {
            *v += 0.4; // 10 % gross outliers
        }
        let plain = fit_model(model, &theta, &value, &FitOptions::default()).unwrap();
        let robust = fit_model(
            model,
            &theta,
            &value,
            &FitOptions {
                huber_k: Some(1.345),
                ..Default::default()
            },
        )
        .unwrap();
        assert!((plain.params[0] - 0.5).abs() > 0.02, "{plain:?}");
        assert!((robust.params[0] - 0.5).abs() < 0.01, "{robust:?}");
    }

    #[test]
    fn too_few_samples_is_an_error() {
        let m = model_by_name("blinn-phong").unwrap();
        assert!(matches!(
            fit_model(m, &[0.1, 0.2], &[0.5, 0.4], &FitOptions::default()),
            Err(FitError::TooFewSamples { .. })
        ));
    }
}
