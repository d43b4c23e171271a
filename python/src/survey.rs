//! The steps of a survey on a cluster (`albedo.dask`): each input's
//! samples for the joint self-calibration (map), the solve (reduce), each
//! input's k_d map under it (map); with `model="auto"` over several
//! inputs, between the last two, each input's share of the pooled curve
//! search (map) and the search (reduce).

use crate::{jet_mode, read_options, run, to_python, write_options, UsageError};
use albedo::pipeline::reflectance::{
    CalibrationSource, GivenCurves, ReflectanceJob, DEFAULT_MODEL,
};
use albedo::pipeline::survey::CurveSamples;
use albedo::pipeline::{self, selfcal::SelfCalibrateOptions};
use albedo::reflectance::selfcal::ScanSamples;
use albedo::reflectance::{model_by_name, Basis, Signature};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// A cluster's map step: one input's share of a joint self-calibration
/// (its patched points), as a dict of arrays that pickles cheaply.
#[pyfunction]
#[pyo3(signature = (path, *, format=None, intensity_field=None, origin=None, k_normals=None))]
pub(crate) fn survey_samples<'py>(
    py: Python<'py>,
    path: PathBuf,
    format: Option<&str>,
    intensity_field: Option<String>,
    origin: Option<(f64, f64, f64)>,
    k_normals: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let read = read_options(format, intensity_field, origin, false)?;
    let job = ReflectanceJob {
        k_normals,
        ..Default::default()
    };
    let p = path.clone();
    let (s, has_ring_field) = run(py, move |log| {
        pipeline::survey::input_samples(&job, &p, &read, log)
    })?;
    let d = PyDict::new(py);
    d.set_item("name", pipeline::selfcal::scan_name(&path))?;
    d.set_item("has_ring_field", has_ring_field)?;
    d.set_item("x", PyArray1::from_vec(py, s.x))?;
    d.set_item("y", PyArray1::from_vec(py, s.y))?;
    d.set_item("z", PyArray1::from_vec(py, s.z))?;
    let [nx, ny, nz] = s.normals;
    for (k, v) in [
        ("nx", nx),
        ("ny", ny),
        ("nz", nz),
        ("range", s.range),
        ("incidence_deg", s.incidence_deg),
    ] {
        d.set_item(k, PyArray1::from_vec(py, v))?;
    }
    d.set_item("log_i", PyArray1::from_vec(py, s.log_i))?;
    d.set_item("ring", s.ring.map(|r| PyArray1::from_vec(py, r)))?;
    d.set_item("patch", PyArray1::from_vec(py, s.patch))?;
    Ok(d)
}

fn vec_of<'py, T: numpy::Element + Copy>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Vec<T>> {
    let item = d
        .get_item(key)?
        .ok_or_else(|| UsageError::new_err(format!("samples without '{key}'")))?;
    let a: PyReadonlyArray1<'py, T> = item.extract()?;
    Ok(a.as_slice()?.to_vec())
}

fn samples_of(d: &Bound<'_, PyDict>) -> PyResult<(ScanSamples, String, bool)> {
    let ring = match d.get_item("ring")? {
        Some(r) if !r.is_none() => Some(r.extract::<PyReadonlyArray1<u32>>()?.as_slice()?.to_vec()),
        _ => None,
    };
    let name: String = d
        .get_item("name")?
        .ok_or_else(|| UsageError::new_err("samples without 'name'"))?
        .extract()?;
    let has_ring_field: bool = d
        .get_item("has_ring_field")?
        .map_or(Ok(false), |v| v.extract())?;
    let s = ScanSamples {
        x: vec_of(d, "x")?,
        y: vec_of(d, "y")?,
        z: vec_of(d, "z")?,
        normals: [vec_of(d, "nx")?, vec_of(d, "ny")?, vec_of(d, "nz")?],
        range: vec_of(d, "range")?,
        incidence_deg: vec_of(d, "incidence_deg")?,
        log_i: vec_of(d, "log_i")?,
        ring,
        patch: vec_of(d, "patch")?,
    };
    let n = s.patch.len();
    let lengths = [
        s.x.len(),
        s.y.len(),
        s.z.len(),
        s.range.len(),
        s.incidence_deg.len(),
        s.log_i.len(),
    ];
    if lengths.iter().any(|&l| l != n) || s.normals.iter().any(|v| v.len() != n) {
        return Err(UsageError::new_err(format!(
            "{name}: samples of unequal lengths"
        )));
    }
    Ok((s, name, has_ring_field))
}

/// A cluster's reduce step: ties and one solve over every input's samples,
/// written as `calibration` (calibration.toml, with its plots).
#[pyfunction]
#[pyo3(signature = (samples, calibration, *, per_ring=false, no_per_ring=false))]
pub(crate) fn survey_solve(
    py: Python<'_>,
    samples: Vec<Bound<'_, PyDict>>,
    calibration: PathBuf,
    per_ring: bool,
    no_per_ring: bool,
) -> PyResult<PyObject> {
    let mut all = Vec::with_capacity(samples.len());
    let (mut names, mut any_ring) = (Vec::new(), false);
    for d in &samples {
        let (s, name, ring) = samples_of(d)?;
        all.push(s);
        names.push(name);
        any_ring |= ring;
    }
    let options = SelfCalibrateOptions {
        per_ring,
        no_per_ring,
        write_calibration: None,
        range_smoothness: None,
    };
    let joint = run(py, move |log| {
        pipeline::survey::solve_samples(&all, (&names, any_ring), &calibration, &options, log)
    })?;
    let d = PyDict::new(py);
    d.set_item("tie_patches", joint.tie_patches)?;
    d.set_item("tied_points", joint.tied_points)?;
    d.set_item("untied_inputs", joint.untied_scans.clone())?;
    d.set_item("patches", joint.calibration.patches)?;
    d.set_item("points", joint.calibration.points_used)?;
    d.set_item("residual_sigma", joint.calibration.residual_sigma)?;
    d.set_item("input_gain", joint.calibration.scan_gain.clone())?;
    Ok(d.into_any().unbind())
}

/// A cluster's last map step: one input's k_d map under a calibration
/// (each input's own gain by its stem), written to DIR/<stem>.<ext>.
#[pyfunction]
#[pyo3(signature = (path, out_dir, *, calibration=None, origin=None, k_normals=None, k=20,
    model="blinn-phong", shape=None, grazing_limit=80.0, to=None, curves=None, assigned=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn survey_apply(
    py: Python<'_>,
    path: PathBuf,
    out_dir: PathBuf,
    calibration: Option<PathBuf>,
    origin: Option<(f64, f64, f64)>,
    k_normals: Option<usize>,
    k: usize,
    model: &str,
    shape: Option<f64>,
    grazing_limit: f64,
    to: Option<&str>,
    curves: Option<Vec<Bound<'_, PyDict>>>,
    assigned: Option<PyReadonlyArray1<'_, u16>>,
) -> PyResult<PyObject> {
    let curves = given_curves(curves, assigned)?;
    let write = write_options(to)?;
    let job = pipeline::survey::SurveyJob {
        inputs: vec![path],
        out_dir,
        origins: Vec::new(),
        job: ReflectanceJob {
            read: read_options(None, None, origin, false)?,
            write,
            calibration: calibration.map_or(CalibrationSource::None, CalibrationSource::File),
            k,
            k_normals,
            model: model.to_string(),
            shape,
            grazing_limit_deg: grazing_limit,
            curves,
            ..Default::default()
        },
        ..Default::default()
    };
    let report = run(py, move |log| pipeline::survey::run(&job, log))?;
    to_python(py, &report.inputs)
}

/// A cluster's map step of `model="auto"` over several inputs: one input
/// mapped under `calibration` with the default model, and its share of
/// the pooled curve search, as a dict of arrays.
#[pyfunction]
#[pyo3(signature = (path, *, calibration=None, origin=None, k_normals=None, k=20, shape=None,
    grazing_limit=80.0))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn survey_curve_samples<'py>(
    py: Python<'py>,
    path: PathBuf,
    calibration: Option<PathBuf>,
    origin: Option<(f64, f64, f64)>,
    k_normals: Option<usize>,
    k: usize,
    shape: Option<f64>,
    grazing_limit: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let read = read_options(None, None, origin, false)?;
    let job = ReflectanceJob {
        calibration: calibration
            .clone()
            .map_or(CalibrationSource::None, CalibrationSource::File),
        k,
        k_normals,
        shape,
        grazing_limit_deg: grazing_limit,
        ..Default::default()
    };
    let s = run(py, move |log| {
        pipeline::survey::input_curve_samples(&job, &path, &read, calibration.as_deref(), log)
    })?;
    let d = PyDict::new(py);
    for (key, v) in [
        ("x", s.x),
        ("y", s.y),
        ("z", s.z),
        ("theta", s.theta),
        ("ratio", s.ratio),
    ] {
        d.set_item(key, PyArray1::from_vec(py, v))?;
    }
    for (key, v) in [("kd", s.kd), ("kd_stderr", s.kd_stderr), ("range", s.range)] {
        d.set_item(key, PyArray1::from_vec(py, v))?;
    }
    Ok(d)
}

fn curve_samples_of(d: &Bound<'_, PyDict>) -> PyResult<CurveSamples> {
    let s = CurveSamples {
        x: vec_of(d, "x")?,
        y: vec_of(d, "y")?,
        z: vec_of(d, "z")?,
        kd: vec_of(d, "kd")?,
        kd_stderr: vec_of(d, "kd_stderr")?,
        range: vec_of(d, "range")?,
        theta: vec_of(d, "theta")?,
        ratio: vec_of(d, "ratio")?,
    };
    if !s.is_consistent() {
        return Err(UsageError::new_err("curve samples of unequal lengths"));
    }
    Ok(s)
}

/// A cluster's reduce step of `model="auto"` over several inputs: the
/// scene's curves over every input's samples pooled. Returns
/// `{"curves": [{name, model, params, kd, ks}], "assigned": [u16 array
/// per input]}`, to pass to `survey_apply` as `curves=`, `assigned=`.
#[pyfunction]
pub(crate) fn survey_pooled_curves<'py>(
    py: Python<'py>,
    samples: Vec<Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let all = samples
        .iter()
        .map(curve_samples_of)
        .collect::<PyResult<Vec<_>>>()?;
    let shares = run(py, move |log| {
        Ok(pipeline::survey::pooled_curves(&all, log))
    })?;
    let d = PyDict::new(py);
    let signatures = shares
        .first()
        .map(|g| g.signatures.as_slice())
        .unwrap_or_default();
    let curves = signatures
        .iter()
        .map(|s| {
            let c = PyDict::new(py);
            c.set_item("name", &s.name)?;
            c.set_item("model", s.basis.model.name())?;
            c.set_item("params", s.basis.params.clone())?;
            c.set_item("kd", s.kd)?;
            c.set_item("ks", s.ks)?;
            Ok(c)
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("curves", curves)?;
    let assigned = shares
        .into_iter()
        .map(|g| PyArray1::from_vec(py, g.assigned))
        .collect::<Vec<_>>();
    d.set_item("assigned", assigned)?;
    Ok(d)
}

/// The curves and one input's share of them, as `survey_pooled_curves`
/// returned them.
fn given_curves(
    curves: Option<Vec<Bound<'_, PyDict>>>,
    assigned: Option<PyReadonlyArray1<'_, u16>>,
) -> PyResult<Option<GivenCurves>> {
    let Some(curves) = curves else {
        return match assigned {
            None => Ok(None),
            Some(_) => Err(UsageError::new_err("assigned= without curves=")),
        };
    };
    let signatures = curves
        .iter()
        .map(signature_of)
        .collect::<PyResult<Vec<_>>>()?;
    let assigned = match assigned {
        Some(a) => a.as_slice()?.to_vec(),
        None if signatures.is_empty() => Vec::new(),
        None => return Err(UsageError::new_err("curves= without assigned=")),
    };
    Ok(Some(GivenCurves {
        signatures,
        assigned,
    }))
}

fn signature_of(d: &Bound<'_, PyDict>) -> PyResult<Signature> {
    let item = |key: &str| {
        d.get_item(key)?
            .ok_or_else(|| UsageError::new_err(format!("a curve without '{key}'")))
    };
    let model_name: String = item("model")?.extract()?;
    let model = model_by_name(&model_name)
        .ok_or_else(|| UsageError::new_err(format!("a curve of unknown model '{model_name}'")))?;
    let params: Vec<f64> = item("params")?.extract()?;
    if params.len() != model.parameter_names().len() {
        return Err(UsageError::new_err(format!(
            "a {model_name} curve with {} parameters (it has {})",
            params.len(),
            model.parameter_names().len()
        )));
    }
    Ok(Signature {
        name: item("name")?.extract()?,
        basis: Basis { model, params },
        kd: item("kd")?.extract()?,
        ks: item("ks")?.extract()?,
    })
}

/// `albedo reflectance IN1 IN2 ... --out-dir DIR` in this process: every
/// input mapped (with `self_calibrate=True`, calibrated together: one
/// Z(r), one g(θ), ring gains and a gain per input, written to
/// DIR/calibration.toml; several inputs then map with `model="auto"`
/// unless a model is given), each written to DIR/<stem>.<ext>. Returns
/// `{"inputs": [summary per input], "calibrations": [path], "joint": bool}`.
#[pyfunction]
#[pyo3(signature = (paths, out_dir, *, self_calibrate=false, calibration=None, origin=None,
    origins=None, k=20, k_normals=None, model=None, shape=None, grazing_limit=80.0, to=None,
    by=None, per_ring=false, no_per_ring=false, range_smoothness=None, jet=None,
    no_halos=false))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn survey(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    out_dir: PathBuf,
    self_calibrate: bool,
    calibration: Option<PathBuf>,
    origin: Option<(f64, f64, f64)>,
    origins: Option<Vec<(f64, f64, f64)>>,
    k: usize,
    k_normals: Option<usize>,
    model: Option<String>,
    shape: Option<f64>,
    grazing_limit: f64,
    to: Option<&str>,
    by: Option<String>,
    per_ring: bool,
    no_per_ring: bool,
    range_smoothness: Option<f64>,
    jet: Option<bool>,
    no_halos: bool,
) -> PyResult<PyObject> {
    let calibration = match (calibration, self_calibrate) {
        (Some(_), true) => {
            return Err(UsageError::new_err(
                "give calibration= or self_calibrate=True, not both",
            ))
        }
        (_, true) => CalibrationSource::SelfCalibrate(SelfCalibrateOptions {
            per_ring,
            no_per_ring,
            write_calibration: None,
            range_smoothness,
        }),
        (Some(p), false) => CalibrationSource::File(p),
        (None, false) => CalibrationSource::None,
    };
    let job = pipeline::survey::SurveyJob {
        inputs: paths,
        out_dir,
        origins: origins
            .unwrap_or_default()
            .into_iter()
            .map(|(x, y, z)| [x, y, z])
            .collect(),
        job: ReflectanceJob {
            read: read_options(None, None, origin, false)?,
            write: write_options(to)?,
            calibration,
            k,
            k_normals,
            jet: jet_mode(jet),
            model: model.clone().unwrap_or_else(|| DEFAULT_MODEL.to_string()),
            shape,
            grazing_limit_deg: grazing_limit,
            ..Default::default()
        },
        by,
        output: None,
        no_halos,
        model_named: model.is_some(),
    };
    let report = run(py, move |log| pipeline::survey::run(&job, log))?;
    to_python(py, &report)
}
