//! `materials.toml`: one `[[material]]` table for each fitted (material,
//! model) pair, with its parameters (`kd`, `ks` — k_BP for Blinn–Phong —
//! and the shape parameter `n`, `m`, `B` or `sigma`), a matching `_stderr`
//! for each, the fit quality (`rmse`, `r2`, `aic`, `bic`, `points`) and
//! `best = true` on the best model (by BIC) of each material.

use super::fit::ModelFit;
use super::ReflectanceModel;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MaterialEntry {
    pub name: String,
    pub model: String,
    pub kd: f64,
    pub kd_stderr: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ks: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ks_stderr: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_stderr: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub m_stderr: Option<f64>,
    #[serde(default, rename = "B", skip_serializing_if = "Option::is_none")]
    pub b: Option<f64>,
    #[serde(default, rename = "B_stderr", skip_serializing_if = "Option::is_none")]
    pub b_stderr: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_stderr: Option<f64>,
    pub rmse: f64,
    pub r2: f64,
    pub aic: f64,
    /// Schwarz's criterion; files written before it was stored get it from
    /// `aic`, `points` and the model's parameter count ([`MaterialEntry::bic`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bic: Option<f64>,
    pub points: usize,
    #[serde(default)]
    pub best: bool,
}

impl MaterialEntry {
    pub fn from_fit(name: &str, fit: &ModelFit) -> MaterialEntry {
        let mut e = MaterialEntry {
            name: name.to_string(),
            model: fit.model.name().to_string(),
            rmse: fit.rmse,
            r2: fit.r2,
            aic: fit.aic,
            bic: Some(fit.bic),
            points: fit.points,
            ..Default::default()
        };
        e.set_params(fit.model, &fit.params, &fit.stderr);
        e
    }

    /// A material known exactly (a simulator's truth): its parameters with
    /// zero standard errors, a perfect fit, `best`.
    pub fn exact(name: &str, model: &dyn ReflectanceModel, params: &[f64]) -> MaterialEntry {
        let mut e = MaterialEntry {
            name: name.to_string(),
            model: model.name().to_string(),
            r2: 1.0,
            best: true,
            ..Default::default()
        };
        e.set_params(model, params, &vec![0.0; params.len()]);
        e
    }

    fn set_params(&mut self, model: &dyn ReflectanceModel, params: &[f64], stderr: &[f64]) {
        let e = self;
        for ((p, v), s) in model.parameter_names().iter().zip(params).zip(stderr) {
            let (v, s) = (*v, *s);
            match *p {
                "kd" => (e.kd, e.kd_stderr) = (v, s),
                "ks" => (e.ks, e.ks_stderr) = (Some(v), Some(s)),
                "n" => (e.n, e.n_stderr) = (Some(v), Some(s)),
                "m" => (e.m, e.m_stderr) = (Some(v), Some(s)),
                "B" => (e.b, e.b_stderr) = (Some(v), Some(s)),
                "sigma" => (e.sigma, e.sigma_stderr) = (Some(v), Some(s)),
                _ => {}
            }
        }
    }

    /// The parameters in the order of its model's `parameter_names`, or None
    /// when the model is unknown or a parameter is missing.
    pub fn params(&self) -> Option<Vec<f64>> {
        let model = super::model_by_name(&self.model)?;
        model
            .parameter_names()
            .iter()
            .map(|p| match *p {
                "kd" => Some(self.kd),
                "ks" => self.ks,
                "n" => self.n,
                "m" => self.m,
                "B" => self.b,
                "sigma" => self.sigma,
                _ => None,
            })
            .collect()
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MaterialsFile {
    #[serde(default, rename = "material")]
    pub materials: Vec<MaterialEntry>,
}

impl MaterialsFile {
    pub fn parse(text: &str) -> Result<MaterialsFile, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Adds `other`; a (name, model) pair already present is replaced, and
    /// `best` is recomputed per material.
    pub fn merge(&mut self, other: MaterialsFile) {
        for e in other.materials {
            match self
                .materials
                .iter_mut()
                .find(|x| x.name == e.name && x.model == e.model)
            {
                Some(x) => *x = e,
                None => self.materials.push(e),
            }
        }
        self.mark_best();
    }

    /// `best = true` on one model of each material: the one with the fewest
    /// parameters among those within 2 of the lowest BIC, the lowest BIC
    /// among those. BIC, not AIC: a material is fitted to thousands of
    /// returns, and AIC's penalty of 2 per parameter is exactly what a
    /// parameter that explains nothing costs, so a model with one
    /// parameter too many sits on the edge of the rule and the choice flips
    /// with the noise. (Concrete, a true Oren–Nayar surface: Beckmann's
    /// k_d + a lobe as wide as the diffuse term fits it as well, AIC lower
    /// by 1.9 in one run and 2.4 in another, k_d 0.35 split into 0.21 +
    /// 0.21. BIC's ln n ≈ 9.6 per parameter keeps Oren–Nayar by 5 or more.)
    pub fn mark_best(&mut self) {
        let names: Vec<String> = self.materials.iter().map(|e| e.name.clone()).collect();
        let size = |e: &MaterialEntry| {
            super::model_by_name(&e.model).map_or(usize::MAX, |m| m.parameter_count())
        };
        for name in names {
            let min_bic = self
                .materials
                .iter()
                .filter(|e| e.name == name)
                .map(MaterialEntry::bic)
                .fold(f64::INFINITY, f64::min);
            let best = self
                .materials
                .iter()
                .enumerate()
                .filter(|(_, e)| e.name == name && e.bic() <= min_bic + 2.0)
                .min_by(|a, b| {
                    size(a.1)
                        .cmp(&size(b.1))
                        .then(a.1.bic().total_cmp(&b.1.bic()))
                })
                .map(|(i, _)| i);
            for (i, e) in self.materials.iter_mut().enumerate() {
                if e.name == name {
                    e.best = Some(i) == best;
                }
            }
        }
    }
}

impl MaterialEntry {
    /// BIC as stored, or from AIC where the file predates it: both are
    /// `n ln σ̂² + penalty`, with penalties 2k and k ln n.
    pub fn bic(&self) -> f64 {
        if let Some(b) = self.bic.filter(|b| b.is_finite()) {
            return b;
        }
        let k = super::model_by_name(&self.model).map_or(0, |m| m.parameter_count()) as f64;
        let n = (self.points.max(1)) as f64;
        self.aic + k * (n.ln() - 2.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_replaces_pairs_and_marks_one_best_per_material() {
        let entry = |name: &str, model: &str, aic: f64| MaterialEntry {
            name: name.into(),
            model: model.into(),
            aic,
            points: 14_105,
            ..Default::default()
        };
        let mut a = MaterialsFile {
            materials: vec![
                entry("foam", "lambertian", -10.0),
                entry("foam", "gaussian", -5.0),
            ],
        };
        a.merge(MaterialsFile {
            materials: vec![
                entry("foam", "gaussian", -40.0),
                entry("steel", "beckmann", 1.0),
            ],
        });
        assert_eq!(a.materials.len(), 3);
        let best: Vec<(&str, &str)> = a
            .materials
            .iter()
            .filter(|e| e.best)
            .map(|e| (e.name.as_str(), e.model.as_str()))
            .collect();
        assert_eq!(best, vec![("foam", "gaussian"), ("steel", "beckmann")]);
        // Within 2 of the lowest BIC, the model with fewer parameters wins.
        let mut c = MaterialsFile {
            materials: vec![
                entry("stone", "beckmann", -100.0),
                entry("stone", "oren-nayar", -98.5),
            ],
        };
        c.mark_best();
        assert!(c.materials[1].best && !c.materials[0].best);
        // By BIC: a parameter that buys AIC 2.4 over thousands of returns
        // is still no evidence (the demo's concrete flipped on that edge).
        let mut d = MaterialsFile {
            materials: vec![
                entry("concrete", "beckmann", -127_049.7),
                entry("concrete", "oren-nayar", -127_047.3),
            ],
        };
        d.mark_best();
        assert!(d.materials[1].best && !d.materials[0].best);
        // A stored BIC is used as it is.
        d.materials[0].bic = Some(-200_000.0);
        d.mark_best();
        assert!(d.materials[0].best);
        let text = a.to_toml();
        assert!(
            text.contains("[[material]]") && text.contains("best = true"),
            "{text}"
        );
        assert_eq!(MaterialsFile::parse(&text).unwrap(), a);
    }
}
