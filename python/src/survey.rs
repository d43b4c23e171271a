//! The three steps of a survey on a cluster (`albedo.dask`): each input's
//! samples for the joint self-calibration (map), the solve (reduce), each
//! input's k_d map under it (map).

use crate::{read_options, run, to_python, UsageError};
use albedo::pipeline::reflectance::{CalibrationSource, ReflectanceJob};
use albedo::pipeline::{self, selfcal::SelfCalibrateOptions};
use albedo::reflectance::selfcal::ScanSamples;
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
    model="blinn-phong", shape=None, grazing_limit=80.0, to=None))]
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
) -> PyResult<PyObject> {
    let write = albedo::io::WriteOptions {
        format: match to {
            Some(f) => Some(
                albedo::io::Format::from_name(f)
                    .ok_or_else(|| UsageError::new_err(format!("to={f}: unknown format")))?,
            ),
            None => None,
        },
        encoding: None,
    };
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
            ..Default::default()
        },
        ..Default::default()
    };
    let report = run(py, move |log| pipeline::survey::run(&job, log))?;
    to_python(py, &report.inputs)
}
