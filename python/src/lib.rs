//! `albedo._albedo`: the albedo library's pipeline for Python. Each function
//! runs the same library code as the `albedo` program (the typed jobs of
//! `albedo::pipeline`), with the GIL released while it works; errors become
//! `AlbedoError`s that name the file, warnings become Python warnings.

use albedo::cloud::{FieldData, PointCloud, SensorOrigin};
use albedo::pipeline::reflectance::{
    check_model, map_kd, prepare_cloud, CalibrationSource, ReflectanceJob,
};
use albedo::pipeline::selfcal::{self_calibrate_scan, stored_response, SelfCalibrateOptions};
use albedo::pipeline::{self, Level, Log, Quiet};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyError, PyUserWarning};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

mod survey;

create_exception!(
    _albedo,
    AlbedoError,
    PyException,
    "Base of every error albedo raises."
);
create_exception!(
    _albedo,
    BadInputError,
    AlbedoError,
    "A file cannot be read or written as asked: the message names it and the problem."
);
create_exception!(
    _albedo,
    UsageError,
    AlbedoError,
    "The request cannot be met (an unknown format, a missing field, a bad option)."
);

/// The error with its causes, as the CLI prints it (a cause the message
/// already ends with is not said twice).
fn message_of(e: &albedo::Error) -> String {
    let mut text = e.to_string();
    let mut source = std::error::Error::source(e);
    while let Some(s) = source {
        let part = s.to_string();
        if !text.ends_with(&part) {
            text = format!("{text}: {part}");
        }
        source = s.source();
    }
    text
}

fn to_py(e: albedo::Error) -> PyErr {
    let mut root = &e;
    while let albedo::Error::Context { source, .. } = root {
        root = source;
    }
    let message = message_of(&e);
    match root {
        albedo::Error::Usage(_) => UsageError::new_err(message),
        _ => BadInputError::new_err(message),
    }
}

/// Runs `work` without the GIL, then raises its error or says its warnings.
pub(crate) fn run<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&mut Log) -> albedo::Result<T> + Send,
) -> PyResult<T> {
    let (result, messages) = py.allow_threads(|| {
        let mut log = Log::new(&Quiet);
        let r = work(&mut log);
        (r, log.into_messages())
    });
    for m in messages.iter().filter(|m| m.level == Level::Warning) {
        PyErr::warn(
            py,
            &py.get_type::<PyUserWarning>(),
            &std::ffi::CString::new(m.text.clone()).unwrap_or_default(),
            1,
        )?;
    }
    result.map_err(to_py)
}

/// A serialisable report as Python objects (through JSON).
pub(crate) fn to_python<T: serde::Serialize>(py: Python<'_>, value: &T) -> PyResult<PyObject> {
    let text = serde_json::to_string(value).map_err(|e| AlbedoError::new_err(e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

/// A point cloud read by albedo: coordinates, intensity and every field.
#[pyclass(module = "albedo._albedo", name = "Cloud", frozen)]
struct Cloud {
    inner: PointCloud,
    path: PathBuf,
}

fn field_array<'py>(py: Python<'py>, data: &FieldData) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, (0..data.len()).map(|i| data.get_f64(i)).collect())
}

#[pymethods]
impl Cloud {
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<albedo.Cloud {} points, fields {} from {}>",
            self.inner.len(),
            self.inner.field_names().join(" "),
            self.path.display()
        )
    }

    /// x, y and z (float64 arrays; copies).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.x)
    }
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.y)
    }
    #[getter]
    fn z<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.z)
    }

    /// The intensity, normalised to [0, 1] (float32), or None.
    #[getter]
    fn intensity<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f32>>> {
        self.inner
            .intensity
            .as_ref()
            .map(|i| PyArray1::from_slice(py, &i.values))
    }

    /// The file's name of the intensity channel (intensity, signal, ...), or None.
    #[getter]
    fn intensity_source(&self) -> Option<String> {
        self.inner.intensity.as_ref().map(|i| i.source_name.clone())
    }

    /// The sensor position (x, y, z) when the file or the caller gave one.
    #[getter]
    fn origin(&self) -> Option<(f64, f64, f64)> {
        match &self.inner.origin {
            SensorOrigin::Single(o) => Some((o[0], o[1], o[2])),
            _ => None,
        }
    }

    /// (rows, columns) of an organized scan, or None.
    #[getter]
    fn grid(&self) -> Option<(usize, usize)> {
        self.inner
            .grid
            .as_ref()
            .map(|g| (g.rows as usize, g.cols as usize))
    }

    /// The file it was read from.
    #[getter]
    fn path(&self) -> String {
        self.path.display().to_string()
    }

    /// The names of its fields besides x, y, z and intensity.
    fn field_names(&self) -> Vec<String> {
        self.inner.fields.iter().map(|f| f.name.clone()).collect()
    }

    /// The points at `indices` (in that order), with every field.
    fn select(&self, indices: PyReadonlyArray1<'_, i64>) -> PyResult<Cloud> {
        let n = self.inner.len() as i64;
        let idx: Vec<usize> = indices
            .as_slice()?
            .iter()
            .map(|&i| {
                if (0..n).contains(&i) {
                    Ok(i as usize)
                } else {
                    Err(UsageError::new_err(format!("index {i} out of 0..{n}")))
                }
            })
            .collect::<PyResult<_>>()?;
        Ok(Cloud {
            inner: self.inner.select(&idx),
            path: self.path.clone(),
        })
    }

    /// Every field besides x, y, z and intensity, as float64 arrays.
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        all_fields(py, &self.inner)
    }

    fn __contains__(&self, name: &str) -> bool {
        matches!(name, "x" | "y" | "z") && !self.inner.is_empty()
            || (name == "intensity" && self.inner.intensity.is_some())
            || self
                .inner
                .intensity
                .as_ref()
                .is_some_and(|i| i.source_name == name)
            || self.inner.field(name).is_some()
    }

    /// A field (or x, y, z, intensity) as a float64 array.
    fn __getitem__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let coord = |v: &[f64]| PyArray1::from_slice(py, v);
        match name {
            "x" => return Ok(coord(&self.inner.x)),
            "y" => return Ok(coord(&self.inner.y)),
            "z" => return Ok(coord(&self.inner.z)),
            _ => {}
        }
        if let Some(f) = self.inner.field(name) {
            return Ok(field_array(py, &f.data));
        }
        if let (Some(i), "intensity") = (&self.inner.intensity, name) {
            return Ok(PyArray1::from_vec(
                py,
                i.values.iter().map(|&v| v as f64).collect(),
            ));
        }
        // The channel taken as intensity (`signal`, `remission`, ...): its
        // values in the file's own units, as the file holds them.
        if let Some(i) = self
            .inner
            .intensity
            .as_ref()
            .filter(|i| i.source_name == name)
        {
            return Ok(field_array(py, &i.to_raw()));
        }
        Err(PyKeyError::new_err(format!(
            "{}: no field '{name}' (fields: {})",
            self.path.display(),
            self.inner.field_names().join(", ")
        )))
    }
}

pub(crate) fn read_options(
    format: Option<&str>,
    intensity_field: Option<String>,
    origin: Option<(f64, f64, f64)>,
    strict: bool,
) -> PyResult<albedo::io::ReadOptions> {
    Ok(albedo::io::ReadOptions {
        format: format_named(format, |f| format!("format {f}: unknown"))?,
        intensity_field,
        origin: origin.map(|o| [o.0, o.1, o.2]),
        strict,
        ..Default::default()
    })
}

/// The write options of a `to=` format name (None: from the file name).
pub(crate) fn write_options(to: Option<&str>) -> PyResult<albedo::io::WriteOptions> {
    Ok(albedo::io::WriteOptions {
        format: format_named(to, |f| format!("to={f}: unknown format"))?,
        encoding: None,
    })
}

/// A format by name (None: from the file name); an unknown name is a
/// UsageError worded by `unknown`.
fn format_named(
    name: Option<&str>,
    unknown: impl Fn(&str) -> String,
) -> PyResult<Option<albedo::io::Format>> {
    name.map(|f| albedo::io::Format::from_name(f).ok_or_else(|| UsageError::new_err(unknown(f))))
        .transpose()
}

/// Reads a point cloud (LAS/LAZ, E57, PLY, PCD, KITTI .bin, nuScenes, CSV).
#[pyfunction]
#[pyo3(signature = (path, *, format=None, intensity_field=None, origin=None, strict=false,
    trajectory=None))]
fn read(
    py: Python<'_>,
    path: PathBuf,
    format: Option<&str>,
    intensity_field: Option<String>,
    origin: Option<(f64, f64, f64)>,
    strict: bool,
    trajectory: Option<PathBuf>,
) -> PyResult<Cloud> {
    if origin.is_some() && trajectory.is_some() {
        return Err(UsageError::new_err("give origin or trajectory, not both"));
    }
    let options = albedo::io::ReadOptions {
        trajectory,
        ..read_options(format, intensity_field, origin, strict)?
    };
    let p = path.clone();
    let inner = run(py, move |log| {
        Ok(pipeline::inputs::read_cloud(&p, &options, log)?.cloud)
    })?;
    Ok(Cloud { inner, path })
}

/// A cloud from arrays (laspy's, Open3D's `np.asarray(pcd.points)`, ...):
/// x, y, z; intensity raw in its own units (normalised as a reader would:
/// by the type's full scale for 8- and 16-bit integers, else by the data);
/// other fields by name.
#[pyfunction]
#[pyo3(signature = (x, y, z, *, intensity=None, fields=None, origin=None, name="arrays"))]
fn from_arrays(
    x: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray1<'_, f64>,
    z: PyReadonlyArray1<'_, f64>,
    intensity: Option<Bound<'_, PyAny>>,
    fields: Option<Bound<'_, PyDict>>,
    origin: Option<(f64, f64, f64)>,
    name: &str,
) -> PyResult<Cloud> {
    let (x, y, z) = (x.as_slice()?, y.as_slice()?, z.as_slice()?);
    let n = x.len();
    if y.len() != n || z.len() != n {
        return Err(UsageError::new_err(format!(
            "x, y, z have {}, {}, {} values",
            n,
            y.len(),
            z.len()
        )));
    }
    let mut cloud = PointCloud {
        x: x.to_vec(),
        y: y.to_vec(),
        z: z.to_vec(),
        origin: origin.map_or(SensorOrigin::Unknown, |o| {
            SensorOrigin::Single([o.0, o.1, o.2])
        }),
        ..Default::default()
    };
    if let Some(i) = intensity {
        let raw = column_of(&i, n, "intensity")?;
        cloud.intensity = Some(albedo::cloud::Intensity::from_raw("intensity", &raw));
    }
    for (k, v) in fields.iter().flat_map(|d| d.iter()) {
        let key: String = k.extract()?;
        let data = column_of(&v, n, &key)?;
        cloud.set_field(&key, data);
    }
    Ok(Cloud {
        inner: cloud,
        path: PathBuf::from(name),
    })
}

/// A numpy column as a field of its own type (u8, u16, u32, i32, f32; any
/// other as f64), checked against the point count.
fn column_of(v: &Bound<'_, PyAny>, n: usize, name: &str) -> PyResult<FieldData> {
    let data = if let Ok(a) = v.extract::<PyReadonlyArray1<u8>>() {
        FieldData::U8(a.as_slice()?.to_vec())
    } else if let Ok(a) = v.extract::<PyReadonlyArray1<u16>>() {
        FieldData::U16(a.as_slice()?.to_vec())
    } else if let Ok(a) = v.extract::<PyReadonlyArray1<u32>>() {
        FieldData::U32(a.as_slice()?.to_vec())
    } else if let Ok(a) = v.extract::<PyReadonlyArray1<i32>>() {
        FieldData::I32(a.as_slice()?.to_vec())
    } else if let Ok(a) = v.extract::<PyReadonlyArray1<f32>>() {
        FieldData::F32(a.as_slice()?.to_vec())
    } else {
        let np = v.py().import("numpy")?;
        let a = np.call_method1("ascontiguousarray", (v, "float64"))?;
        FieldData::F64(a.extract::<PyReadonlyArray1<f64>>()?.as_slice()?.to_vec())
    };
    if data.len() != n {
        return Err(UsageError::new_err(format!(
            "{name} has {} values for {n} points",
            data.len()
        )));
    }
    Ok(data)
}

/// Writes a cloud (the format from the extension unless `to`), atomically.
#[pyfunction]
#[pyo3(signature = (cloud, path, *, to=None))]
fn write(py: Python<'_>, cloud: &Cloud, path: PathBuf, to: Option<&str>) -> PyResult<Vec<String>> {
    let options = write_options(to)?;
    let inner = &cloud.inner;
    run(py, move |log| {
        pipeline::check_output(&path)?;
        pipeline::write_cloud(&path, inner, &options, log)
    })
}

/// The cloud's fields (not x, y, z, intensity) as a dict of float64 arrays.
fn all_fields<'py>(py: Python<'py>, cloud: &PointCloud) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for f in &cloud.fields {
        out.set_item(&f.name, field_array(py, &f.data))?;
    }
    Ok(out)
}

/// Normals, curvature, range and incidence (the geometry stage);
/// `jet=True` is `albedo normals --jet`, `jet=False` `--no-jet`, and the
/// default None the CLI's default (the jet with the adaptive size, not on
/// spinning frames).
#[pyfunction]
#[pyo3(signature = (cloud, *, k=None, jet=None))]
fn normals<'py>(
    py: Python<'py>,
    cloud: &Cloud,
    k: Option<usize>,
    jet: Option<bool>,
) -> PyResult<Bound<'py, PyDict>> {
    let jet = jet_mode(jet);
    let (inner, path) = (&cloud.inner, &cloud.path);
    let out = run(py, move |log| {
        let mut c = inner.clone();
        let options = albedo::geometry::NormalOptions {
            k,
            jet,
            ..Default::default()
        };
        pipeline::geometry::compute_geometry(&mut c, path, &options, None, log)?;
        Ok(c)
    })?;
    let d = PyDict::new(py);
    for name in albedo::cloud::names::GEOMETRY {
        if let Some(f) = out.field(name) {
            d.set_item(name, field_array(py, &f.data))?;
        }
    }
    Ok(d)
}

/// `jet=` as `--jet` (True), `--no-jet` (False) or neither (None).
pub(crate) fn jet_mode(jet: Option<bool>) -> albedo::geometry::JetMode {
    match jet {
        None => albedo::geometry::JetMode::Adaptive,
        Some(true) => albedo::geometry::JetMode::Always,
        Some(false) => albedo::geometry::JetMode::Never,
    }
}

/// The k_d map: the same computation as `albedo reflectance`.
#[pyfunction]
#[pyo3(signature = (cloud, *, calibration=None, self_calibrate=false, materials=None, k=20,
    k_normals=None, model="blinn-phong", shape=None, grazing_limit=80.0, bilateral=true,
    per_ring=false, no_per_ring=false, by=None, range_smoothness=None, jet=None))]
#[allow(clippy::too_many_arguments)]
fn reflectance<'py>(
    py: Python<'py>,
    cloud: &Cloud,
    calibration: Option<PathBuf>,
    self_calibrate: bool,
    materials: Option<PathBuf>,
    k: usize,
    k_normals: Option<usize>,
    model: &str,
    shape: Option<f64>,
    grazing_limit: f64,
    bilateral: bool,
    per_ring: bool,
    no_per_ring: bool,
    by: Option<String>,
    range_smoothness: Option<f64>,
    jet: Option<bool>,
) -> PyResult<Bound<'py, PyDict>> {
    let jet = jet_mode(jet);
    if self_calibrate && calibration.is_some() {
        return Err(UsageError::new_err(
            "give calibration= or self_calibrate=True, not both",
        ));
    }
    let options = SelfCalibrateOptions {
        per_ring,
        no_per_ring,
        write_calibration: None,
        range_smoothness,
    };
    if range_smoothness.is_some_and(|l| !(l.is_finite() && l > 0.0)) {
        return Err(UsageError::new_err(
            "range_smoothness must be a positive number",
        ));
    }
    let job = ReflectanceJob {
        calibration: match (&calibration, self_calibrate) {
            (_, true) => CalibrationSource::SelfCalibrate(options.clone()),
            (Some(p), false) => CalibrationSource::File(p.clone()),
            (None, false) => CalibrationSource::None,
        },
        materials,
        k,
        k_normals,
        jet,
        model: model.to_string(),
        shape,
        grazing_limit_deg: grazing_limit,
        bilateral,
        ..Default::default()
    };
    let (inner, path) = (&cloud.inner, &cloud.path);
    let mapped = run(py, move |log| {
        check_model(&job)?;
        let mut scan = prepare_cloud(&job, inner.clone(), path, log)?;
        if let Some(field) = &by {
            pipeline::survey::map_by_groups(&job, &mut scan, field, log)?;
            return Ok(scan.cloud);
        }
        let (range, incidence) = (&scan.geometry.range, &scan.geometry.incidence_deg);
        let response = match &job.calibration {
            CalibrationSource::SelfCalibrate(o) => Some(
                self_calibrate_scan(
                    &scan.cloud,
                    path,
                    (range, incidence),
                    scan.ring.as_deref(),
                    o,
                    log,
                )?
                .1,
            ),
            CalibrationSource::File(p) => stored_response(p, scan.ring.as_deref(), None)?,
            CalibrationSource::None => None,
        };
        map_kd(&job, &mut scan, response.as_ref(), path, log)?;
        Ok(scan.cloud)
    })?;
    let original: Vec<&str> = cloud.inner.fields.iter().map(|f| f.name.as_str()).collect();
    let out = PyDict::new(py);
    for f in &mapped.fields {
        if !original.contains(&f.name.as_str())
            || ["kd", "kd_stderr", "ks"].contains(&f.name.as_str())
        {
            out.set_item(&f.name, field_array(py, &f.data))?;
        }
    }
    Ok(out)
}

/// Region growing by k_d over the neighbour graph: a segment id per point (-1: none).
/// `neighbours="grid"` grows over an organized cloud's row × column grid (as the CLI's
/// `--neighbours grid`). Touching regions that one fitted reflectance model explains as
/// well are then merged, as the CLI's `segment --method region` does, where the cloud
/// has `incidence_deg` (the output of `albedo.reflectance`); `merge_by_model=True`
/// requires it, `False` keeps the grown regions (`--no-merge`). Points seen above
/// `grazing_limit` (degrees; their kd is their neighbours' fit) grow no region and join
/// their neighbours' segment, as in the CLI.
#[pyfunction]
#[pyo3(signature = (cloud, kd, *, tolerance=None, k=10, min_size=50, neighbours="knn", merge_by_model=None, incidence_deg=None, ks=None, grazing_limit=80.0))]
#[allow(clippy::too_many_arguments)]
fn segment<'py>(
    py: Python<'py>,
    cloud: &Cloud,
    kd: PyReadonlyArray1<'py, f64>,
    tolerance: Option<f64>,
    k: usize,
    min_size: usize,
    neighbours: &str,
    merge_by_model: Option<bool>,
    incidence_deg: Option<PyReadonlyArray1<'py, f64>>,
    ks: Option<PyReadonlyArray1<'py, f64>>,
    grazing_limit: f64,
) -> PyResult<Bound<'py, PyArray1<i32>>> {
    let grid = match neighbours {
        "knn" => false,
        "grid" if cloud.inner.grid.is_some() => true,
        "grid" => {
            return Err(UsageError::new_err(
                "neighbours='grid' needs an organized cloud (it has no row × column grid)",
            ))
        }
        other => {
            return Err(UsageError::new_err(format!(
                "neighbours must be 'knn' or 'grid', not {other:?}"
            )))
        }
    };
    let kd: Vec<f32> = kd.as_slice()?.iter().map(|&v| v as f32).collect();
    if kd.len() != cloud.inner.len() {
        return Err(UsageError::new_err(format!(
            "kd has {} values for {} points",
            kd.len(),
            cloud.inner.len()
        )));
    }
    // The merge's samples come from the cloud's incidence_deg and ks, or
    // from arrays given beside kd (as `albedo.reflectance` returns them).
    let given = [
        (albedo::cloud::names::INCIDENCE_DEG, incidence_deg),
        (albedo::cloud::names::KS, ks),
    ];
    let mut with_fields = None;
    for (name, values) in given {
        let Some(values) = values else { continue };
        let values: Vec<f32> = values.as_slice()?.iter().map(|&v| v as f32).collect();
        if values.len() != cloud.inner.len() {
            return Err(UsageError::new_err(format!(
                "{name} has {} values for {} points",
                values.len(),
                cloud.inner.len()
            )));
        }
        with_fields
            .get_or_insert_with(|| cloud.inner.clone())
            .set_field(name, albedo::cloud::FieldData::F32(values));
    }
    let inner = with_fields.as_ref().unwrap_or(&cloud.inner);
    let (kd, _) = pipeline::segment::kd_of_own_fits(inner, kd, grazing_limit);
    let options = albedo::segment::RegionOptions {
        tolerance,
        k,
        min_size,
        grid,
        ..Default::default()
    };
    let source = std::path::PathBuf::from("the cloud");
    let merging = match merge_by_model {
        None => pipeline::segment::ModelMerging::WhereMapped,
        Some(true) => pipeline::segment::ModelMerging::Required,
        Some(false) => pipeline::segment::ModelMerging::Off,
    };
    let has_incidence = inner.field(albedo::cloud::names::INCIDENCE_DEG).is_some();
    let regions = run(py, move |log| {
        let merge = merging.applies(has_incidence, &source, log)?;
        let mut regions = albedo::segment::region_grow(inner, &kd, None, None, &options);
        if merge {
            pipeline::segment::merge_grown_regions(inner, &kd, &mut regions, &source, log)?;
        }
        Ok(regions)
    })?;
    Ok(PyArray1::from_vec(py, regions.segment))
}

/// Scans of the same surfaces, matched point to point: `albedo compare`'s report.
#[pyfunction]
#[pyo3(signature = (*paths, field="kd", by=None, radius=None, control=None))]
fn compare(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    field: &str,
    by: Option<String>,
    radius: Option<f64>,
    control: Option<usize>,
) -> PyResult<PyObject> {
    let job = pipeline::compare::CompareJob {
        inputs: paths,
        read: Default::default(),
        field: field.to_string(),
        by,
        group: None,
        matching: albedo::eval::compare::MatchOptions {
            radius,
            ..Default::default()
        },
        control,
        plot: None,
    };
    let report = run(py, move |log| pipeline::compare::run(&job, log))?;
    to_python(py, &report)
}

/// ROC of a score against truth ids: AUC and the two operating points.
#[pyfunction]
#[pyo3(signature = (score, truth, positive, negative=None))]
fn roc(
    py: Python<'_>,
    score: PyReadonlyArray1<'_, f64>,
    truth: PyReadonlyArray1<'_, f64>,
    positive: Vec<i64>,
    negative: Option<Vec<i64>>,
) -> PyResult<PyObject> {
    let (score, truth) = (score.as_slice()?, truth.as_slice()?);
    if score.len() != truth.len() {
        return Err(UsageError::new_err(format!(
            "score has {} values, truth {}",
            score.len(),
            truth.len()
        )));
    }
    let class: Vec<Option<bool>> = truth
        .iter()
        .map(|&t| {
            let id = t as i64;
            if !t.is_finite() {
                None
            } else if positive.contains(&id) {
                Some(true)
            } else if negative.as_ref().is_none_or(|n| n.contains(&id)) {
                Some(false)
            } else {
                None
            }
        })
        .collect();
    let r = albedo::eval::roc(score, &class)
        .ok_or_else(|| UsageError::new_err("no positive or no negative point"))?;
    to_python(py, &r)
}

/// A simulated scan: a scene file, or a preset (setup1, setup2, setup2-outdoor, sculpture, two-positions).
#[pyfunction]
#[pyo3(signature = (output, *, preset=None, scene=None, seed=None))]
fn simulate(
    py: Python<'_>,
    output: PathBuf,
    preset: Option<String>,
    scene: Option<PathBuf>,
    seed: Option<u64>,
) -> PyResult<PyObject> {
    let scene = match (preset, scene) {
        (Some(p), None) => pipeline::simulate::SceneSource::Preset(p),
        (None, Some(s)) => pipeline::simulate::SceneSource::File(s),
        _ => return Err(UsageError::new_err("give preset= or scene=, one of them")),
    };
    let job = pipeline::simulate::SimulateJob {
        scene,
        output,
        seed,
        write_scene: None,
        write: Default::default(),
    };
    let report = run(py, move |log| pipeline::simulate::run(&job, log))?;
    to_python(py, &report)
}

#[pymodule]
fn _albedo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("AlbedoError", py.get_type::<AlbedoError>())?;
    m.add("BadInputError", py.get_type::<BadInputError>())?;
    m.add("UsageError", py.get_type::<UsageError>())?;
    m.add_class::<Cloud>()?;
    for f in [
        wrap_pyfunction!(read, m)?,
        wrap_pyfunction!(from_arrays, m)?,
        wrap_pyfunction!(write, m)?,
        wrap_pyfunction!(normals, m)?,
        wrap_pyfunction!(reflectance, m)?,
        wrap_pyfunction!(segment, m)?,
        wrap_pyfunction!(compare, m)?,
        wrap_pyfunction!(roc, m)?,
        wrap_pyfunction!(simulate, m)?,
        wrap_pyfunction!(survey::survey, m)?,
        wrap_pyfunction!(survey::survey_samples, m)?,
        wrap_pyfunction!(survey::survey_solve, m)?,
        wrap_pyfunction!(survey::survey_apply, m)?,
        wrap_pyfunction!(survey::survey_curve_samples, m)?,
        wrap_pyfunction!(survey::survey_pooled_curves, m)?,
    ] {
        m.add_function(f)?;
    }
    Ok(())
}
