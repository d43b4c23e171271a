//! Range attenuation Z_att(r) of eq. 1, chosen by name as in
//! `calibration.toml`'s `[attenuation]` table:
//!
//! - `table`: piecewise linear in r through (`range`, `factor`), clamped at the ends;
//! - `power`: a · r^−b;
//! - `polynomial`: c0 + c1·r + c2·r² + … (`coefficients`);
//! - `inverse-square`: a / (r² + near).

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum Attenuation {
    Table { range: Vec<f64>, factor: Vec<f64> },
    Power { a: f64, b: f64 },
    Polynomial { coefficients: Vec<f64> },
    InverseSquare { a: f64, near: f64 },
}

/// Why an attenuation cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AttenuationError {
    #[error("attenuation table: {0}")]
    BadTable(String),
    #[error("attenuation parameter {name} = {value} is not allowed ({why})")]
    BadParameter {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
}

impl Attenuation {
    /// The `model` name.
    pub fn name(&self) -> &'static str {
        match self {
            Attenuation::Table { .. } => "table",
            Attenuation::Power { .. } => "power",
            Attenuation::Polynomial { .. } => "polynomial",
            Attenuation::InverseSquare { .. } => "inverse-square",
        }
    }

    /// Checks what deserialisation cannot: a table has matching, finite,
    /// strictly increasing ranges; parameters are finite and in range.
    pub fn validate(&self) -> Result<(), AttenuationError> {
        let finite = |name: &'static str, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(AttenuationError::BadParameter {
                    name,
                    value,
                    why: "not finite",
                })
            }
        };
        match self {
            Attenuation::Table { range, factor } => {
                if range.is_empty() || range.len() != factor.len() {
                    return Err(AttenuationError::BadTable(format!(
                        "{} ranges and {} factors (need the same, at least one)",
                        range.len(),
                        factor.len()
                    )));
                }
                if range.iter().chain(factor).any(|v| !v.is_finite()) {
                    return Err(AttenuationError::BadTable("values must be finite".into()));
                }
                if range.windows(2).any(|w| w[1] <= w[0]) {
                    return Err(AttenuationError::BadTable(
                        "ranges must increase strictly".into(),
                    ));
                }
                Ok(())
            }
            Attenuation::Power { a, b } => finite("a", *a).and(finite("b", *b)),
            Attenuation::Polynomial { coefficients } => {
                if coefficients.is_empty() {
                    return Err(AttenuationError::BadTable(
                        "a polynomial needs at least c0".into(),
                    ));
                }
                coefficients
                    .iter()
                    .try_for_each(|&c| finite("coefficients", c))
            }
            Attenuation::InverseSquare { a, near } => {
                finite("a", *a)?;
                finite("near", *near)?;
                if *near < 0.0 {
                    return Err(AttenuationError::BadParameter {
                        name: "near",
                        value: *near,
                        why: "must be ≥ 0",
                    });
                }
                Ok(())
            }
        }
    }

    /// Z_att at range `r` (metres).
    pub fn evaluate(&self, r: f64) -> f64 {
        match self {
            Attenuation::Table { range, factor } => interpolate(range, factor, r),
            Attenuation::Power { a, b } => a * r.powf(-b),
            Attenuation::Polynomial { coefficients } => {
                coefficients.iter().rev().fold(0.0, |acc, &c| acc * r + c)
            }
            Attenuation::InverseSquare { a, near } => a / (r * r + near),
        }
    }
}

/// Piecewise-linear interpolation through sorted `xs`, clamped at the ends.
pub(crate) fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let Some((&first, &last)) = xs.first().zip(xs.last()) else {
        return f64::NAN;
    };
    if x.is_nan() {
        return f64::NAN;
    }
    if x <= first {
        return ys[0];
    }
    if x >= last {
        return ys[ys.len() - 1];
    }
    let i = xs.partition_point(|&v| v <= x);
    let (x0, x1, y0, y1) = (xs[i - 1], xs[i], ys[i - 1], ys[i]);
    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_piecewise_linear_and_clamped() {
        let t = Attenuation::Table {
            range: vec![1.6, 4.0, 8.0],
            factor: vec![1.0, 0.8, 0.4],
        };
        t.validate().unwrap();
        assert_eq!(t.evaluate(0.5), 1.0);
        assert_eq!(t.evaluate(20.0), 0.4);
        assert!((t.evaluate(6.0) - 0.6).abs() < 1e-12);
        assert!((t.evaluate(2.8) - 0.9).abs() < 1e-12);
    }

    #[test]
    fn closed_forms() {
        assert!((Attenuation::Power { a: 2.0, b: 2.0 }.evaluate(4.0) - 0.125).abs() < 1e-12);
        let p = Attenuation::Polynomial {
            coefficients: vec![1.0, -0.1, 0.01],
        };
        assert!((p.evaluate(2.0) - (1.0 - 0.2 + 0.04)).abs() < 1e-12);
        assert!(
            (Attenuation::InverseSquare { a: 10.0, near: 1.0 }.evaluate(3.0) - 1.0).abs() < 1e-12
        );
    }

    #[test]
    fn toml_uses_the_calibration_names() {
        let t: Attenuation =
            toml::from_str("model = \"inverse-square\"\na = 2.5\nnear = 0.5\n").unwrap();
        assert_eq!(t, Attenuation::InverseSquare { a: 2.5, near: 0.5 });
        let text = toml::to_string(&Attenuation::Table {
            range: vec![1.0, 2.0],
            factor: vec![1.0, 0.5],
        })
        .unwrap();
        assert!(
            text.contains("model = \"table\"")
                && text.contains("range = [")
                && text.contains("factor = ["),
            "{text}"
        );
        let bad = Attenuation::Table {
            range: vec![2.0, 1.0],
            factor: vec![1.0, 0.5],
        };
        assert!(bad.validate().is_err());
    }
}
