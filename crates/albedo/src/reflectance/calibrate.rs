//! Z_att from a distance series (setup I): scans of one target of known
//! diffuse reflectance K at several distances. With R = Z_att(r) · K cos θ
//! (eq. 1, k_s = 0), each point gives an observation Z = R / (K cos θ) at
//! its range; every attenuation model is fitted to them, and the best by
//! AIC is kept unless the caller names one.

use super::Attenuation;
use nalgebra::{DMatrix, DVector};

/// Observations of one scan: ranges (m) and Z = R / (K cos θ).
#[derive(Clone, Debug, Default)]
pub struct DistanceSeries {
    pub range: Vec<f64>,
    pub z: Vec<f64>,
}

/// One fitted attenuation model and its quality on all observations.
#[derive(Clone, Debug, PartialEq)]
pub struct AttenuationFit {
    pub attenuation: Attenuation,
    pub parameters: usize,
    pub rmse: f64,
    pub r2: f64,
    pub aic: f64,
    pub bic: f64,
    pub points: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error("no usable observations (need finite ranges and intensities, cos θ > 0)")]
    NoData,
    #[error("{model}: {distances} distinct distance(s) cannot determine {parameters} parameters")]
    Underdetermined {
        model: &'static str,
        distances: usize,
        parameters: usize,
    },
    #[error("{0}: the fit failed (singular or non-finite)")]
    Failed(&'static str),
}

/// The attenuation model names, in report order.
pub const ATTENUATION_MODELS: [&str; 4] = ["table", "power", "polynomial", "inverse-square"];

/// Mean of the middle half: robust like a median, but it averages across
/// quantisation steps (the median of 8-bit data sits on one step, up to half
/// a step off — 1.7 % of a value of 29 steps).
fn interquartile_mean(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let (a, b) = (v.len() / 4, (3 * v.len()).div_ceil(4).max(v.len() / 4 + 1));
    let mid = &v[a..b.min(v.len())];
    mid.iter().sum::<f64>() / mid.len() as f64
}

fn median(v: &mut [f64]) -> f64 {
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// Linear least squares by SVD: the x minimising |A x − b|.
fn lstsq(a: DMatrix<f64>, b: DVector<f64>) -> Option<DVector<f64>> {
    let x = a.svd(true, true).solve(&b, 1e-12).ok()?;
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Each scan summarised by its median range and the interquartile mean of
/// Z (robust to speckle and outliers), scans at the same distance merged
/// (median): one (r, Z) per distance, by range.
fn distance_points(series: &[DistanceSeries]) -> Vec<(f64, f64)> {
    let mut groups: Vec<(f64, f64)> = series
        .iter()
        .filter_map(|s| {
            let (mut r, mut z): (Vec<f64>, Vec<f64>) = s
                .range
                .iter()
                .zip(&s.z)
                .filter(|(r, z)| r.is_finite() && z.is_finite() && **r > 0.0)
                .map(|(r, z)| (*r, *z))
                .unzip();
            (!r.is_empty()).then(|| (median(&mut r), interquartile_mean(&mut z)))
        })
        .collect();
    groups.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, Vec<f64>)> = Vec::new();
    for (r, z) in groups {
        match merged.last_mut() {
            Some((r0, zs)) if (r - *r0).abs() < 1e-3 * r.max(1.0) => zs.push(z),
            _ => merged.push((r, vec![z])),
        }
    }
    merged
        .into_iter()
        .map(|(r, mut zs)| (r, median(&mut zs)))
        .collect()
}

/// The model `name` with `k` parameters through the points (r, Z).
fn solve_model(
    name: &'static str,
    k: usize,
    r: &[f64],
    z: &[f64],
) -> Result<Attenuation, CalibrationError> {
    let d = r.len();
    Ok(match name {
        "table" => Attenuation::Table {
            range: r.to_vec(),
            factor: z.to_vec(),
        },
        "power" => {
            // ln Z = ln a − b ln r.
            if z.iter().any(|v| *v <= 0.0) {
                return Err(CalibrationError::Failed("power"));
            }
            let a = DMatrix::from_fn(d, 2, |i, j| if j == 0 { 1.0 } else { r[i].ln() });
            let x = lstsq(a, DVector::from_iterator(d, z.iter().map(|v| v.ln())))
                .ok_or(CalibrationError::Failed("power"))?;
            Attenuation::Power {
                a: x[0].exp(),
                b: -x[1],
            }
        }
        "polynomial" => {
            let a = DMatrix::from_fn(d, k, |i, j| r[i].powi(j as i32));
            let x = lstsq(a, DVector::from_vec(z.to_vec()))
                .ok_or(CalibrationError::Failed("polynomial"))?;
            Attenuation::Polynomial {
                coefficients: x.iter().copied().collect(),
            }
        }
        _ => {
            // 1/Z = r²/a + near/a, linear in r².
            if z.iter().any(|v| *v <= 0.0) {
                return Err(CalibrationError::Failed("inverse-square"));
            }
            let a = DMatrix::from_fn(d, 2, |i, j| if j == 0 { r[i] * r[i] } else { 1.0 });
            let x = lstsq(a, DVector::from_iterator(d, z.iter().map(|v| 1.0 / v)))
                .ok_or(CalibrationError::Failed("inverse-square"))?;
            if x[0] <= 0.0 {
                return Err(CalibrationError::Failed("inverse-square"));
            }
            let a = 1.0 / x[0];
            Attenuation::InverseSquare {
                a,
                near: (x[1] * a).max(0.0),
            }
        }
    })
}

/// The fit's quality on every observation, not only the medians.
fn quality_of(
    attenuation: Attenuation,
    series: &[DistanceSeries],
    parameters: usize,
    k: usize,
) -> AttenuationFit {
    let (mut rss, mut n, mut sum, mut sum2) = (0.0, 0usize, 0.0, 0.0);
    for s in series {
        for (&ri, &zi) in s.range.iter().zip(&s.z) {
            if ri.is_finite() && zi.is_finite() && ri > 0.0 {
                let e = attenuation.evaluate(ri) - zi;
                rss += e * e;
                sum += zi;
                sum2 += zi * zi;
                n += 1;
            }
        }
    }
    let nf = n as f64;
    let tss = sum2 - sum * sum / nf;
    let ln_s2 = (rss / nf).max(1e-300).ln();
    AttenuationFit {
        attenuation,
        parameters,
        rmse: (rss / nf).sqrt(),
        r2: if tss > 0.0 { 1.0 - rss / tss } else { f64::NAN },
        aic: nf * ln_s2 + 2.0 * k as f64,
        bic: nf * ln_s2 + k as f64 * nf.ln(),
        points: n,
    }
}

/// Fits one attenuation model. Each scan is summarised by its median range
/// and the interquartile mean of Z (robust to speckle and outliers), so
/// every distance weighs the same however many points it has.
pub fn fit_attenuation(
    model: &str,
    series: &[DistanceSeries],
) -> Result<AttenuationFit, CalibrationError> {
    let points = distance_points(series);
    if points.is_empty() {
        return Err(CalibrationError::NoData);
    }
    let d = points.len();
    let (name, k): (&'static str, usize) = match model {
        "table" => ("table", d),
        "power" => ("power", 2),
        "polynomial" => ("polynomial", (d - 1).clamp(1, 3) + 1),
        "inverse-square" => ("inverse-square", 2),
        _ => return Err(CalibrationError::Failed("unknown model")),
    };
    if d < k || (name != "table" && d < 2) {
        return Err(CalibrationError::Underdetermined {
            model: name,
            distances: d,
            parameters: k.max(2),
        });
    }
    let r: Vec<f64> = points.iter().map(|p| p.0).collect();
    let z: Vec<f64> = points.iter().map(|p| p.1).collect();
    let attenuation = solve_model(name, k, &r, &z)?;
    attenuation
        .validate()
        .map_err(|_| CalibrationError::Failed(name))?;
    let parameters = if name == "table" { 2 * d } else { k };
    Ok(quality_of(attenuation, series, parameters, k))
}

/// Every model that can be fitted, best (lowest AIC) first, and why the
/// others could not.
pub fn fit_all(series: &[DistanceSeries]) -> (Vec<AttenuationFit>, Vec<CalibrationError>) {
    let (mut fits, mut errors) = (Vec::new(), Vec::new());
    for m in ATTENUATION_MODELS {
        match fit_attenuation(m, series) {
            Ok(f) => fits.push(f),
            Err(e) => errors.push(e),
        }
    }
    fits.sort_by(|a, b| a.aic.total_cmp(&b.aic));
    (fits, errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(att: &Attenuation, distances: &[f64]) -> Vec<DistanceSeries> {
        distances
            .iter()
            .map(|&d| {
                let range: Vec<f64> = (0..50)
                    .map(|i| d * (1.0 + 0.002 * (i as f64 - 25.0) / 25.0))
                    .collect();
                let z = range.iter().map(|&r| att.evaluate(r)).collect();
                DistanceSeries { range, z }
            })
            .collect()
    }

    #[test]
    fn closed_forms_are_recovered_exactly() {
        let d = [1.6, 4.0, 6.4, 8.0, 12.0, 20.0];
        let power = Attenuation::Power { a: 3.0, b: 1.7 };
        let f = fit_attenuation("power", &series(&power, &d)).unwrap();
        let Attenuation::Power { a, b } = f.attenuation else {
            panic!()
        };
        assert!((a - 3.0).abs() < 1e-3 && (b - 1.7).abs() < 1e-3, "{a} {b}");
        let inv = Attenuation::InverseSquare {
            a: 40.0,
            near: 20.0,
        };
        let f = fit_attenuation("inverse-square", &series(&inv, &d)).unwrap();
        for r in [2.0, 5.0, 10.0, 18.0] {
            assert!((f.attenuation.evaluate(r) / inv.evaluate(r) - 1.0).abs() < 1e-3);
        }
        let (fits, _) = fit_all(&series(&inv, &d));
        assert!(
            matches!(
                fits[0].attenuation,
                Attenuation::InverseSquare { .. } | Attenuation::Table { .. }
            ),
            "{fits:?}"
        );
    }

    #[test]
    fn one_distance_cannot_fit_a_curve() {
        let s = series(&Attenuation::Power { a: 1.0, b: 2.0 }, &[6.0]);
        assert!(matches!(
            fit_attenuation("power", &s),
            Err(CalibrationError::Underdetermined { .. })
        ));
        assert!(matches!(
            fit_attenuation("inverse-square", &s),
            Err(CalibrationError::Underdetermined { .. })
        ));
        assert!(
            fit_attenuation("table", &s).is_ok(),
            "a one-row table is a constant"
        );
        assert_eq!(fit_attenuation("power", &[]), Err(CalibrationError::NoData));
    }
}

/// `calibration.toml`: the chosen `[attenuation]`, its quality, and every
/// candidate model's quality for comparison.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationFile {
    pub attenuation: Attenuation,
    /// How the attenuation was fitted; absent in a hand-written file.
    #[serde(default)]
    pub quality: Quality,
    #[serde(default, rename = "candidate")]
    pub candidates: Vec<Quality>,
    /// g(θ) from a self-calibration: the angle response, 1 at 0°.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<AngleResponse>,
    /// Per-beam gains from a self-calibration (index = ring id).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beams: Option<BeamGains>,
    /// Per-scan gains of a joint self-calibration over several inputs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scans: Option<ScanGains>,
    /// How a self-calibration went and what it could not pin down.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub self_calibration: Option<SelfCalibrationReport>,
}

/// `[angle]`: g at `degrees`, piecewise linear, clamped.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AngleResponse {
    pub degrees: Vec<f64>,
    pub factor: Vec<f64>,
}

/// `[beams]`: the gain of ring i is `gain[i]`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BeamGains {
    pub gain: Vec<f64>,
}

/// `[scans]`: the gain of the input whose file stem is `names[i]` is
/// `gain[i]` (geometric mean 1): what differs between the receivers'
/// settings of scans calibrated together.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScanGains {
    pub names: Vec<String>,
    pub gain: Vec<f64>,
}

impl ScanGains {
    /// The gain of the scan named `name`, if it is one of them.
    pub fn of(&self, name: &str) -> Option<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .and_then(|i| self.gain.get(i).copied())
    }
}

/// `[self_calibration]`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SelfCalibrationReport {
    pub patches: usize,
    pub points: usize,
    pub reference_range: f64,
    /// Robust σ of the log residuals.
    pub residual_sigma: f64,
    /// Range knots (m) with too few points to be pinned down.
    pub unpinned_ranges: Vec<f64>,
    /// Z_att held flat below this range (m): no pinned knot below it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_flat_below: Option<f64>,
    /// Z_att held at r⁻² above this range (m): no pinned knot above it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_inverse_square_above: Option<f64>,
    /// Angle knots (degrees) that could not be told from range.
    pub unpinned_angles: Vec<f64>,
    /// The held-out error changed by less than 1 % (this share) from the
    /// roughest Z to the smoothest: the data did not choose Z's shape.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range_undecided_cv_spread: Option<f64>,
    /// Then the largest factor between the roughest and the smoothest Z over
    /// the pinned ranges: how far k_d across ranges rests on that choice.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range_undecided_factor: Option<f64>,
    /// Joint calibration: patches of one input tied to the same surface in another.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub tie_patches: usize,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// Fit quality of one attenuation model.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Quality {
    pub model: String,
    pub rmse: f64,
    pub r2: f64,
    pub aic: f64,
    pub bic: f64,
    pub points: usize,
    /// The target's diffuse reflectance K, and the scans it came from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflectance: Option<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<String>,
}

impl Quality {
    pub fn of(fit: &AttenuationFit) -> Quality {
        Quality {
            model: fit.attenuation.name().to_string(),
            rmse: fit.rmse,
            r2: fit.r2,
            aic: fit.aic,
            bic: fit.bic,
            points: fit.points,
            reflectance: None,
            files: Vec::new(),
        }
    }
}

impl CalibrationFile {
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Parses and validates a calibration file's text.
    pub fn parse(text: &str) -> Result<CalibrationFile, String> {
        let c: CalibrationFile = toml::from_str(text).map_err(|e| e.to_string())?;
        c.attenuation.validate().map_err(|e| e.to_string())?;
        Ok(c)
    }
}
