//! `--model auto` over several inputs of one frame: the scene's curves
//! found once over all of them pooled, so that a surface two stations see
//! is one segment whose curve is fitted over the angles of both views
//! (each scan alone may see it over too few: a flat glossy sign, seen at
//! one angle from each station), then every input mapped again under them.
//!
//! Three steps, so that a cluster can run them where the data lie
//! (`albedo.dask`): each input's [`CurveSamples`] from its first map
//! (map), [`pooled_curves`] over all of them (reduce), each input mapped
//! under its share of the curves (map, [`GivenCurves`]).

use super::super::auto_model::{
    curves_of_samples, map_samples, plot_scene_curves, AutoOptions, SceneSamples,
};
use super::super::reflectance::{
    finish_map, first_map, remap_under, FirstMap, GivenCurves, PreparedScan, ReflectanceJob,
    ReflectanceSummary,
};
use super::super::selfcal::Response;
use super::super::Log;
use crate::cloud::PointCloud;
use crate::error::Result;
use crate::reflectance::Signature;
use std::path::{Path, PathBuf};

/// Each scan's k_d map under the curves of all of them pooled (each under
/// its own calibration `responses[k]`), added to its cloud; their summaries.
pub(super) fn map_with_pooled_curves(
    job: &ReflectanceJob,
    scans: &mut [PreparedScan],
    responses: Option<&[Response]>,
    outputs: &[PathBuf],
    log: &mut Log,
) -> Result<Vec<ReflectanceSummary>> {
    let mut firsts = Vec::with_capacity(scans.len());
    let mut samples = Vec::with_capacity(scans.len());
    for (k, scan) in scans.iter().enumerate() {
        let response = responses.and_then(|r| r.get(k));
        let first = first_map(job, scan, (response, None, None), log)?;
        samples.push(curve_samples(scan, &first));
        firsts.push(first);
    }
    let curves = pooled_curves(&samples, log);
    if let (Some(path), Some(first)) = (plot_path(outputs), firsts.first()) {
        plot_pooled(&path, (&samples, &curves), first, log)?;
    }
    drop(samples);
    let mut summaries = Vec::with_capacity(scans.len());
    for (k, ((scan, mut first), given)) in scans.iter_mut().zip(firsts).zip(curves).enumerate() {
        remap_under(scan, &mut first, &given, log)?;
        let out = outputs.get(k).map_or(Path::new(""), |p| p.as_path());
        summaries.push(finish_map(job, scan, first, out, log)?);
    }
    Ok(summaries)
}

/// Where the pooled curves are drawn: beside the output when every input
/// is written to one file (the groups of one input), else in the outputs'
/// folder; none without outputs.
fn plot_path(outputs: &[PathBuf]) -> Option<PathBuf> {
    let first = outputs.first().filter(|p| !p.as_os_str().is_empty())?;
    if outputs.iter().all(|p| p == first) {
        return Some(super::super::beside(first, "auto_curves"));
    }
    Some(first.with_file_name("auto_curves.png"))
}

/// The pooled curves (none found: no picture) over every input's samples.
fn plot_pooled(
    path: &Path,
    (samples, curves): (&[CurveSamples], &[GivenCurves]),
    first: &FirstMap,
    log: &mut Log,
) -> Result<()> {
    let Some(signatures) = curves.first().map(|c| &c.signatures[..]) else {
        return Ok(());
    };
    if signatures.is_empty() {
        return Ok(());
    }
    let assigned: Vec<u16> = curves
        .iter()
        .flat_map(|c| c.assigned.iter().copied())
        .collect();
    let theta: Vec<f64> = samples
        .iter()
        .flat_map(|s| s.theta.iter().copied())
        .collect();
    let ratio: Vec<f64> = samples
        .iter()
        .flat_map(|s| s.ratio.iter().copied())
        .collect();
    let o = &first.setup.options;
    plot_scene_curves(
        path,
        signatures,
        &assigned,
        (&theta, &ratio),
        (&o.basis, o.angle_response.as_ref()),
    )?;
    log.info(format!(
        "wrote {} (each surface's own curve)",
        path.display()
    ));
    Ok(())
}

/// One input's share of the pooled curve search, per point in its order:
/// its position (NaN where the point is no measurement), its first map's
/// k_d and error, its range, and the map's samples (θ, y) of
/// [`map_samples`].
#[derive(Clone, Debug, Default)]
pub struct CurveSamples {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub kd: Vec<f32>,
    pub kd_stderr: Vec<f32>,
    pub range: Vec<f32>,
    pub theta: Vec<f64>,
    pub ratio: Vec<f64>,
}

impl CurveSamples {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Whether every column has one value per point.
    pub fn is_consistent(&self) -> bool {
        let n = self.len();
        [
            self.y.len(),
            self.z.len(),
            self.theta.len(),
            self.ratio.len(),
        ]
        .into_iter()
        .chain([self.kd.len(), self.kd_stderr.len(), self.range.len()])
        .all(|l| l == n)
    }
}

/// A scan's [`CurveSamples`] from its first map.
pub(crate) fn curve_samples(scan: &PreparedScan, first: &FirstMap) -> CurveSamples {
    let o = &first.setup.options;
    let (theta, ratio) = map_samples(
        &first.map,
        &scan.geometry.incidence_deg,
        (&o.basis, o.angle_response.as_ref()),
        AutoOptions::default().max_fit_angle_deg,
    );
    let c = &scan.cloud;
    let at = |v: &[f64], i: usize| {
        v.get(i)
            .copied()
            .filter(|_| c.is_valid(i))
            .unwrap_or(f64::NAN)
    };
    CurveSamples {
        x: (0..c.len()).map(|i| at(&c.x, i)).collect(),
        y: (0..c.len()).map(|i| at(&c.y, i)).collect(),
        z: (0..c.len()).map(|i| at(&c.z, i)).collect(),
        kd: first.map.kd_of_own_fits(&scan.geometry.incidence_deg),
        kd_stderr: first.map.kd_stderr.clone(),
        range: scan.geometry.range.clone(),
        theta,
        ratio,
    }
}

/// The curves found over all inputs' samples pooled, and per input the
/// points' share of them (in the inputs' order).
pub fn pooled_curves(samples: &[CurveSamples], log: &mut Log) -> Vec<GivenCurves> {
    let options = AutoOptions::default();
    let pooled = Pooled::of(samples);
    let curves = curves_of_samples(&pooled.cloud, &pooled.samples(), &options);
    log.info(format!(
        "--model auto over {} inputs pooled: {} segments; {} shiny or rough (and no plane), seen over 20° or more and fitted within 5 % (beyond 1° of normal error), give their own curve; {} touching ones follow one of those; {} seen over enough angles only between the inputs, with a lobe under 0.3 k_d (what the calibration's errors between them also make), keep the scene's",
        samples.len(),
        curves.segments,
        curves.own,
        curves.adopting,
        curves.weak_between_views
    ));
    if curves.signatures.is_empty() {
        log.warn(
            "--model auto found no shiny or rough segment seen over enough angles to fit its own curve: the default model's maps are kept",
        );
    }
    split_among(samples, curves.signatures, &curves.assigned)
}

/// Each input's share of the pooled points' assignments.
fn split_among(
    samples: &[CurveSamples],
    signatures: Vec<Signature>,
    assigned: &[u16],
) -> Vec<GivenCurves> {
    let mut start = 0;
    samples
        .iter()
        .map(|s| {
            let end = start + s.len();
            let share = if signatures.is_empty() {
                Vec::new()
            } else {
                assigned.get(start..end).unwrap_or_default().to_vec()
            };
            start = end;
            GivenCurves {
                signatures: signatures.clone(),
                assigned: share,
            }
        })
        .collect()
}

/// The inputs' points one after the other.
struct Pooled {
    cloud: PointCloud,
    columns: CurveSamples,
    scan: Vec<u16>,
}

impl Pooled {
    fn of(samples: &[CurveSamples]) -> Pooled {
        let n: usize = samples.iter().map(CurveSamples::len).sum();
        let mut cloud = PointCloud::default();
        let mut columns = CurveSamples::default();
        let mut scan = Vec::with_capacity(n);
        for (k, s) in samples.iter().enumerate() {
            cloud.x.extend_from_slice(&s.x);
            cloud.y.extend_from_slice(&s.y);
            cloud.z.extend_from_slice(&s.z);
            columns.kd.extend_from_slice(&s.kd);
            columns.kd_stderr.extend_from_slice(&s.kd_stderr);
            columns.range.extend_from_slice(&s.range);
            columns.theta.extend_from_slice(&s.theta);
            columns.ratio.extend_from_slice(&s.ratio);
            scan.extend(std::iter::repeat_n(k as u16, s.len()));
        }
        Pooled {
            cloud,
            columns,
            scan,
        }
    }

    fn samples(&self) -> SceneSamples<'_> {
        let c = &self.columns;
        SceneSamples {
            kd: (&c.kd, &c.kd_stderr),
            range: &c.range,
            theta: &c.theta,
            y: &c.ratio,
            scan: Some(&self.scan),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reflectance::{model_by_name, Basis};

    fn samples(n: usize) -> CurveSamples {
        CurveSamples {
            x: vec![0.0; n],
            y: vec![0.0; n],
            z: vec![0.0; n],
            kd: vec![0.3; n],
            kd_stderr: vec![0.01; n],
            range: vec![5.0; n],
            theta: vec![0.1; n],
            ratio: vec![0.3; n],
        }
    }

    #[test]
    fn each_input_gets_its_own_points_share_in_order() {
        let inputs = [samples(3), samples(2)];
        let Some(model) = model_by_name("blinn-phong") else {
            panic!("no blinn-phong");
        };
        let curve = Signature {
            name: "segment 0".into(),
            basis: Basis::new(model, &[40.0]),
            kd: 0.3,
            ks: 0.2,
        };
        let shares = split_among(&inputs, vec![curve], &[0, 1, 2, 3, 4]);
        assert_eq!(shares.len(), 2);
        assert_eq!(shares[0].assigned, [0, 1, 2]);
        assert_eq!(shares[1].assigned, [3, 4]);
        assert!(shares.iter().all(|s| s.signatures.len() == 1));
        // No curves: nothing assigned, the default map kept.
        let none = split_among(&inputs, Vec::new(), &[0; 5]);
        assert!(none
            .iter()
            .all(|s| s.signatures.is_empty() && s.assigned.is_empty()));
        // The pooled cloud knows which input each point came from.
        let pooled = Pooled::of(&inputs);
        assert_eq!(pooled.scan, [0, 0, 0, 1, 1]);
        assert_eq!(pooled.cloud.len(), 5);
        let mut bad = samples(3);
        bad.ratio.pop();
        assert!(!bad.is_consistent() && inputs[0].is_consistent());
    }
}
