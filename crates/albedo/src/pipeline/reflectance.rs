//! The reflectance job: the per-point k_d map of one scan, under a stored
//! calibration, a self-calibration, or none (relative k_d).

use super::geometry::{ensure_geometry, Geometry};
use super::inputs::{load_attenuation, load_signatures, read_cloud};
use super::selfcal::{self_calibrate_and_write, stored_response, Response, SelfCalibrateOptions};
use super::{write_cloud, Log};
use crate::cloud::{names, FieldData, PointCloud};
use crate::error::{Error, Result};
use crate::io::{ReadOptions, WriteOptions};
use crate::reflectance::{
    kd_map, model_by_name, Basis, KdMap, KdOptions, ReflectanceModel, Signature, MODELS,
};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Where Z_att (and g(θ), ring gains) come from.
#[derive(Clone, Debug, Default)]
pub enum CalibrationSource {
    /// Z_att = 1: k_d is relative.
    #[default]
    None,
    /// A calibration.toml from `albedo calibrate` or an earlier self-calibration.
    File(PathBuf),
    /// Estimated from the scan itself and written beside the output.
    SelfCalibrate(SelfCalibrateOptions),
}

#[derive(Clone, Debug)]
pub struct ReflectanceJob {
    pub input: PathBuf,
    pub output: PathBuf,
    pub read: ReadOptions,
    pub write: WriteOptions,
    pub calibration: CalibrationSource,
    /// Known materials: each point is inverted under the best-matching one.
    pub materials: Option<PathBuf>,
    /// With materials: the field naming each point's material id.
    pub material_field: Option<String>,
    /// Neighbours in each point's weighted fit.
    pub k: usize,
    /// Fixed neighbourhood size for the normals (None: adaptive).
    pub k_normals: Option<usize>,
    /// Normals at the point on curved surfaces (`albedo normals --jet`,
    /// `--no-jet`; default: with the adaptive size, not on spinning frames).
    pub jet: crate::geometry::JetMode,
    /// The model fitted without materials.
    pub model: String,
    /// The model's shape parameter (None: from the materials, else the model's usual value).
    pub shape: Option<f64>,
    pub grazing_limit_deg: f64,
    /// Weight neighbours by intensity similarity as well as distance.
    pub bilateral: bool,
    /// Work in tiles within this many bytes (`--max-memory`); None: in
    /// memory unless a LAS/LAZ input would not fit in half the machine's memory.
    pub max_memory: Option<u64>,
    /// With `--model auto`: the scene's curves already found (over several
    /// inputs pooled, on a cluster) instead of this input's own.
    pub curves: Option<GivenCurves>,
}

/// `--model auto`'s curves found elsewhere: the signatures and, per point
/// of the input in its order, which one it takes (as
/// [`KdOptions::assigned`]). No signatures: the default model's map.
#[derive(Clone, Debug, Default)]
pub struct GivenCurves {
    pub signatures: Vec<Signature>,
    pub assigned: Vec<u16>,
}

impl ReflectanceJob {
    /// The normal options of its geometry stage.
    pub fn normals(&self) -> crate::geometry::NormalOptions {
        crate::geometry::NormalOptions {
            k: self.k_normals,
            jet: self.jet,
            ..Default::default()
        }
    }
}

impl Default for ReflectanceJob {
    fn default() -> Self {
        ReflectanceJob {
            input: PathBuf::new(),
            output: PathBuf::new(),
            read: ReadOptions::default(),
            write: WriteOptions::default(),
            calibration: CalibrationSource::None,
            materials: None,
            material_field: None,
            k: 20,
            k_normals: None,
            jet: crate::geometry::JetMode::Adaptive,
            model: DEFAULT_MODEL.into(),
            shape: None,
            grazing_limit_deg: 80.0,
            bilateral: true,
            max_memory: None,
            curves: None,
        }
    }
}

/// The reflectance job's counts and figures (the CLI's `--json`).
#[derive(Clone, Debug, Serialize)]
pub struct ReflectanceSummary {
    pub input: String,
    pub output: String,
    pub points: usize,
    pub with_kd: usize,
    pub with_ks: usize,
    /// Points seen above the grazing limit (they enter no fit)…
    pub grazing: usize,
    /// …and those of them that took the fit of the mapped points close
    /// around them (the rest have kd NaN).
    pub grazing_filled: usize,
    pub no_geometry: usize,
    pub geometry_computed: bool,
    /// Where the sensor positions came from: `the file`, `--origin`,
    /// `--trajectory FILE`, `reconstructed from the points`, `unknown`, or
    /// `the input's range and incidence_deg` when the input carried them.
    pub sensor_position: String,
    pub calibrated: bool,
    pub self_calibrated: bool,
    pub model: String,
    pub shape: Vec<f64>,
    pub materials: Vec<String>,
    pub relative_noise: f64,
    pub kd_p05: f64,
    pub kd_median: f64,
    pub kd_p95: f64,
    /// Tiles of an out-of-core run (`--max-memory`; its percentiles then
    /// come from every 16th point); absent in memory.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tiles: Option<usize>,
    /// Points of a tiled run whose neighbourhoods reached past their tile's halo.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points_past_halo: Option<usize>,
}

pub struct ReflectanceReport {
    pub summary: ReflectanceSummary,
    /// The calibration written by a self-calibration.
    pub calibration_written: Option<PathBuf>,
}

pub fn run(job: &ReflectanceJob, log: &mut Log) -> Result<ReflectanceReport> {
    check_model(job)?;
    super::check_output(&job.output)?;
    if let Some(budget) = super::normals::tile_budget(
        (&job.input, &job.output),
        (&job.read, &job.write),
        job.max_memory,
        log,
    )? {
        return super::tiles::run_reflectance(job, budget, log);
    }
    if let CalibrationSource::SelfCalibrate(SelfCalibrateOptions {
        write_calibration: Some(p),
        ..
    }) = &job.calibration
    {
        super::check_output(p)?;
    }
    let mut scan = prepare(job, &job.input, &job.read, log)?;
    let response = match &job.calibration {
        CalibrationSource::SelfCalibrate(o) => Some(self_calibrate_and_write(
            &scan.cloud,
            (&job.input, &job.output),
            (&scan.geometry.range, &scan.geometry.incidence_deg),
            scan.ring.as_deref(),
            o,
            log,
        )?),
        CalibrationSource::File(p) => stored_response(p, scan.ring.as_deref(), None)?,
        CalibrationSource::None => None,
    };
    let summary = map_kd(job, &mut scan, response.as_ref(), &job.output, log)?;
    write_cloud(&job.output, &scan.cloud, &job.write, log)?;
    Ok(ReflectanceReport {
        summary,
        calibration_written: response.and_then(|r| r.written),
    })
}

/// A scan read and ready for the k_d map: its geometry and ring ids.
pub struct PreparedScan {
    pub input: PathBuf,
    /// The group of the input this scan is (`point_source_id=54`), when
    /// the input was split by a field (`--by`).
    pub group: Option<String>,
    pub cloud: PointCloud,
    pub geometry: Geometry,
    pub ring: Option<Vec<u32>>,
    /// Where the sensor positions came from (see [`ReflectanceSummary`]).
    pub sensor_position: String,
}

impl PreparedScan {
    /// Its name in `[scans]`: the input's stem, with the group after a colon.
    pub fn name(&self) -> String {
        let stem = super::selfcal::scan_name(&self.input);
        match &self.group {
            Some(g) => format!("{stem}:{g}"),
            None => stem,
        }
    }

    /// How messages name it: the input, with the group in parentheses.
    pub fn label(&self) -> String {
        match &self.group {
            Some(g) => format!("{} ({g})", self.input.display()),
            None => self.input.display().to_string(),
        }
    }
}

/// Reads `input`, checks it has an intensity, and runs the geometry stage
/// where the file does not carry range and incidence.
pub fn prepare(
    job: &ReflectanceJob,
    input: &Path,
    read: &ReadOptions,
    log: &mut Log,
) -> Result<PreparedScan> {
    let cloud = read_cloud(input, read, log)?.cloud;
    prepare_cloud(job, cloud, input, log)
}

/// [`prepare`] for a cloud already read (from `input`, which names it in
/// messages and tells a KITTI `.bin` by its extension).
pub fn prepare_cloud(
    job: &ReflectanceJob,
    mut cloud: PointCloud,
    input: &Path,
    log: &mut Log,
) -> Result<PreparedScan> {
    if cloud.intensity.is_none() {
        return Err(no_intensity(input, &cloud));
    }
    let trajectory_out = job.read.write_trajectory.as_deref();
    let known_before = cloud.origin.is_known();
    let geometry = ensure_geometry(&mut cloud, input, (&job.normals(), trajectory_out), log)?;
    let sensor_position = if geometry.computed {
        super::trajectory::position_source(&job.read, known_before, cloud.origin.is_known())
    } else {
        "the input's range and incidence_deg".into()
    };
    let ring = ring_ids(&cloud, input, log);
    Ok(PreparedScan {
        input: input.to_path_buf(),
        group: None,
        cloud,
        geometry,
        ring,
        sensor_position,
    })
}

/// The k_d map of a prepared scan under `response` (else the job's
/// calibration file, else Z_att = 1), added to its cloud as fields.
pub fn map_kd(
    job: &ReflectanceJob,
    scan: &mut PreparedScan,
    response: Option<&Response>,
    output: &Path,
    log: &mut Log,
) -> Result<ReflectanceSummary> {
    map_kd_with_noise(job, scan, (response, None, None), output, log)
}

/// What the k_d map of a prepared scan runs with: the attenuation (and
/// whether it is a calibration), the signatures, the shape and the options.
pub(crate) struct KdSetup {
    pub attenuation: crate::reflectance::Attenuation,
    pub calibrated: bool,
    pub signatures: Vec<crate::reflectance::Signature>,
    pub shape: Vec<f64>,
    pub options: KdOptions,
}

pub(crate) fn kd_setup(
    job: &ReflectanceJob,
    scan: &PreparedScan,
    response: Option<&Response>,
    log: &mut Log,
) -> Result<KdSetup> {
    let model = base_model(&job.model)?;
    if job.model == AUTO && job.materials.is_some() {
        return Err(Error::Usage(
            "--model auto finds the scene's own curves: not with --materials".into(),
        ));
    }
    let (attenuation, calibrated) = match response {
        Some(r) => (r.attenuation.clone(), true),
        None => load_attenuation(job.calibration_file(), log)?,
    };
    let signatures = match &job.materials {
        Some(p) => load_signatures(p, log)?.1,
        None => Vec::new(),
    };
    let shape = shape_of(job.shape, model, &signatures);
    let options = KdOptions {
        assigned: assigned_materials(job, &scan.input, &scan.cloud, signatures.len())?,
        k: job.k,
        grazing_limit_deg: job.grazing_limit_deg,
        basis: Basis::new(model, &shape),
        signatures: signatures.clone(),
        bilateral: job.bilateral,
        angle_response: response.and_then(|r| r.angle.clone()),
        gain: response.and_then(|r| r.gain.clone()),
        ..Default::default()
    };
    Ok(KdSetup {
        attenuation,
        calibrated,
        signatures,
        shape,
        options,
    })
}

/// [`map_kd`] with the bilateral scale given (a tiled run's) or estimated,
/// and the neighbour search's frame (a tile's: the whole cloud's centre).
pub(crate) fn map_kd_with_noise(
    job: &ReflectanceJob,
    scan: &mut PreparedScan,
    (response, noise, frame): (
        Option<&Response>,
        Option<f64>,
        Option<crate::geometry::neighbours::Frame>,
    ),
    output: &Path,
    log: &mut Log,
) -> Result<ReflectanceSummary> {
    let mut first = first_map(job, scan, (response, noise, frame), log)?;
    match (&job.curves, job.model == AUTO) {
        (Some(given), true) => remap_under(scan, &mut first, given, log)?,
        (None, true) => {
            let own = own_scene_curves(scan, &first, log);
            if !own.signatures.is_empty() && !output.as_os_str().is_empty() {
                plot_own_curves(
                    &super::beside(output, "auto_curves"),
                    scan,
                    &first,
                    &own,
                    log,
                )?;
            }
            remap_under(scan, &mut first, &own, log)?;
        }
        _ => {}
    }
    finish_map(job, scan, first, output, log)
}

/// The scan's map made again under curves found elsewhere (none: the
/// first map kept).
pub(crate) fn remap_under(
    scan: &PreparedScan,
    first: &mut FirstMap,
    given: &GivenCurves,
    log: &mut Log,
) -> Result<()> {
    if given.signatures.is_empty() {
        return Ok(());
    }
    let cloud = &scan.cloud;
    if given.assigned.len() != cloud.len() {
        return Err(Error::bad_input(
            &scan.input,
            format!(
                "the scene's curves are assigned to {} points, the input has {}",
                given.assigned.len(),
                cloud.len()
            ),
        ));
    }
    let options = &mut first.setup.options;
    options.signatures = given.signatures.clone();
    options.assigned = Some(given.assigned.clone());
    let (range, incidence) = (&scan.geometry.range, &scan.geometry.incidence_deg);
    let attenuation = &first.setup.attenuation;
    first.map = log.with_progress("k_d (scene curves)", cloud.len(), |p| {
        kd_map(cloud, range, incidence, attenuation, options, p)
    });
    first.setup.signatures = given.signatures.clone();
    Ok(())
}

/// A scan's k_d map under its job's model (for `auto`, the default one,
/// before the scene's curves), and what it was made with.
pub(crate) struct FirstMap {
    pub setup: KdSetup,
    pub map: KdMap,
}

pub(crate) fn first_map(
    job: &ReflectanceJob,
    scan: &PreparedScan,
    (response, noise, frame): (
        Option<&Response>,
        Option<f64>,
        Option<crate::geometry::neighbours::Frame>,
    ),
    log: &mut Log,
) -> Result<FirstMap> {
    let mut setup = kd_setup(job, scan, response, log)?;
    setup.options.noise = noise;
    setup.options.frame = frame;
    let cloud = &scan.cloud;
    let (range, incidence) = (&scan.geometry.range, &scan.geometry.incidence_deg);
    let map = log.with_progress("k_d", cloud.len(), |p| {
        kd_map(
            cloud,
            range,
            incidence,
            &setup.attenuation,
            &setup.options,
            p,
        )
    });
    Ok(FirstMap { setup, map })
}

/// The map's warnings and summary; its fields added to the scan's cloud.
pub(crate) fn finish_map(
    job: &ReflectanceJob,
    scan: &mut PreparedScan,
    FirstMap { setup, map }: FirstMap,
    output: &Path,
    log: &mut Log,
) -> Result<ReflectanceSummary> {
    let model = base_model(&job.model)?;
    warn_of_missing_kd(
        &scan.label(),
        job.grazing_limit_deg,
        ((map.grazing, map.grazing_filled), map.no_geometry),
        log,
    );
    let (p05, p50, p95) = kd_percentiles(&map.kd);
    let signatures = setup.signatures;
    let summary = ReflectanceSummary {
        input: scan.label(),
        output: output.display().to_string(),
        points: scan.cloud.len(),
        with_kd: map.with_kd,
        with_ks: map.with_ks,
        grazing: map.grazing,
        grazing_filled: map.grazing_filled,
        no_geometry: map.no_geometry,
        geometry_computed: scan.geometry.computed,
        sensor_position: scan.sensor_position.clone(),
        calibrated: setup.calibrated,
        self_calibrated: matches!(job.calibration, CalibrationSource::SelfCalibrate(_)),
        model: if job.model == AUTO {
            AUTO.to_string()
        } else {
            model.name().to_string()
        },
        shape: setup.shape,
        materials: signatures.iter().map(|s| s.name.clone()).collect(),
        relative_noise: map.relative_noise,
        kd_p05: p05,
        kd_median: p50,
        kd_p95: p95,
        tiles: None,
        points_past_halo: None,
    };
    add_kd_fields(&mut scan.cloud, map, signatures.len());
    Ok(summary)
}

impl ReflectanceJob {
    fn calibration_file(&self) -> Option<&Path> {
        match &self.calibration {
            CalibrationSource::File(p) => Some(p),
            _ => None,
        }
    }
}

/// Says that the cloud has no intensity, and which of its fields could be
/// named as one (none beyond x, y, z: nothing to name).
fn no_intensity(path: &Path, cloud: &PointCloud) -> Error {
    let others: Vec<String> = cloud
        .field_names()
        .into_iter()
        .filter(|n| !["x", "y", "z"].contains(&n.as_str()))
        .collect();
    let message = if others.is_empty() {
        "has no intensity channel, and no field besides x, y, z to use as one: k_d needs the returned intensity".to_string()
    } else {
        format!(
            "has no intensity channel; name one of its fields with --intensity-field ({})",
            others.join(", ")
        )
    };
    Error::bad_input(path, message)
}

/// `--model auto`: the scene's own curves (see [`super::auto_model`]).
pub const AUTO: &str = "auto";

/// The model of a map when none is named (but see
/// [`super::survey::SurveyJob::model_named`]).
pub const DEFAULT_MODEL: &str = "blinn-phong";

/// The model of the first (or only) map: `auto` starts from the default.
pub fn base_model(name: &str) -> Result<&'static dyn ReflectanceModel> {
    if name == AUTO {
        return model_named(DEFAULT_MODEL);
    }
    model_named(name)
}

/// The job's model, checked before any work.
pub fn check_model(job: &ReflectanceJob) -> Result<&'static dyn ReflectanceModel> {
    base_model(&job.model)
}

/// `--model auto`'s curves of this scan alone: its first map's
/// segments' curves as signatures, each point given its segment's (none
/// found: the first map is kept).
fn own_scene_curves(scan: &PreparedScan, first: &FirstMap, log: &mut Log) -> GivenCurves {
    let options = &first.setup.options;
    let curves = super::auto_model::scene_curves(
        &scan.cloud,
        &first.map,
        (&scan.geometry.range, &scan.geometry.incidence_deg),
        (&options.basis, options.angle_response.as_ref()),
        &Default::default(),
    );
    let label = scan.label();
    log.info(format!(
        "{label}: --model auto: {} segments; {} shiny or rough (and no plane), seen over 20° or more and fitted within 5 % (beyond 1° of normal error), give their own curve; {} touching ones follow one of those",
        curves.segments,
        curves.own,
        curves.adopting
    ));
    if curves.signatures.is_empty() {
        log.warn(format!(
            "{label}: --model auto found no shiny or rough segment seen over enough angles to fit its own curve: the default model's map is kept"
        ));
        return GivenCurves::default();
    }
    GivenCurves {
        signatures: curves.signatures,
        assigned: curves.assigned,
    }
}

/// [`super::auto_model::plot_scene_curves`] of one scan's own curves.
fn plot_own_curves(
    path: &Path,
    scan: &PreparedScan,
    first: &FirstMap,
    own: &GivenCurves,
    log: &mut Log,
) -> Result<()> {
    let o = &first.setup.options;
    let diffuse = (&o.basis, o.angle_response.as_ref());
    let samples = super::auto_model::map_samples(
        &first.map,
        &scan.geometry.incidence_deg,
        diffuse,
        super::auto_model::AutoOptions::default().max_fit_angle_deg,
    );
    let (theta, y) = (&samples.0[..], &samples.1[..]);
    super::auto_model::plot_scene_curves(
        path,
        &own.signatures,
        &own.assigned,
        (theta, y),
        diffuse,
    )?;
    log.info(format!(
        "wrote {} (each surface's own curve)",
        path.display()
    ));
    Ok(())
}

/// A model by its name, or an error listing the names.
pub fn model_named(name: &str) -> Result<&'static dyn ReflectanceModel> {
    model_by_name(name).ok_or_else(|| {
        Error::Usage(format!(
            "--model {name}: unknown (one of {})",
            MODELS
                .iter()
                .map(|m| m.name())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    })
}

/// The shape parameter: the one given, else the materials' median for
/// this model, else the model's usual value.
fn shape_of(
    given: Option<f64>,
    model: &'static dyn ReflectanceModel,
    signatures: &[Signature],
) -> Vec<f64> {
    if let Some(v) = given {
        return vec![v];
    }
    let mut v: Vec<f64> = signatures
        .iter()
        .filter(|s| s.basis.model.name() == model.name())
        .filter_map(|s| s.basis.params.last().copied())
        .collect();
    v.sort_by(f64::total_cmp);
    match (v.get(v.len() / 2), model.name()) {
        (Some(&m), _) => vec![m],
        (None, "blinn-phong") => vec![20.0],
        (None, "gaussian") => vec![0.2],
        (None, "beckmann") => vec![0.2],
        (None, "oren-nayar") => vec![0.3],
        (None, _) => vec![],
    }
}

/// Each point's material id from `material_field` (u16::MAX: chosen per point).
fn assigned_materials(
    job: &ReflectanceJob,
    input: &Path,
    cloud: &PointCloud,
    materials: usize,
) -> Result<Option<Vec<u16>>> {
    let Some(name) = &job.material_field else {
        return Ok(None);
    };
    let Some(f) = cloud.field(name) else {
        return Err(Error::bad_input(
            input,
            format!(
                "no field '{name}' for --material-field (fields: {})",
                cloud.field_names().join(", ")
            ),
        ));
    };
    Ok(Some(
        (0..f.data.len())
            .map(|i| {
                let v = f.data.get_f64(i);
                if v >= 0.0 && (v as usize) < materials {
                    v as u16
                } else {
                    u16::MAX
                }
            })
            .collect(),
    ))
}

/// Says how many points got no k_d, and why: ((grazing, of them filled
/// from their neighbours), without geometry).
pub(crate) fn warn_of_missing_kd(
    input: &str,
    grazing_limit_deg: f64,
    ((grazing, filled), no_geometry): ((usize, usize), usize),
    log: &mut Log,
) {
    let seen = format!(
        "{input}: {grazing} points are seen above {grazing_limit_deg}° incidence (grazing) and enter no fit"
    );
    let rest = grazing.saturating_sub(filled);
    if rest > 0 {
        log.warn(format!(
            "{seen}; {filled} take the fit of the mapped points close around them, the other {rest} (none mapped close by) have kd NaN"
        ));
    } else if grazing > 0 {
        log.note(format!(
            "{seen}; each takes the fit of the mapped points close around it"
        ));
    }
    if no_geometry > 0 {
        log.warn(format!(
            "{input}: {no_geometry} points have no range, normal or intensity: their kd is NaN"
        ));
    }
}

/// The 5th, 50th and 95th percentiles of the finite k_d values.
pub(crate) fn kd_percentiles(kd: &[f32]) -> (f64, f64, f64) {
    let mut sorted: Vec<f32> = kd.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f32::total_cmp);
    let pct = |q: f64| {
        sorted
            .get(((sorted.len().max(1) - 1) as f64 * q) as usize)
            .map_or(f64::NAN, |v| *v as f64)
    };
    (pct(0.05), pct(0.5), pct(0.95))
}

/// `kd kd_stderr ks`, and with materials `kd_material`: which material's
/// model each point was inverted under.
fn add_kd_fields(cloud: &mut PointCloud, map: KdMap, materials: usize) {
    cloud.set_field(names::KD, FieldData::F32(map.kd));
    cloud.set_field(names::KD_STDERR, FieldData::F32(map.kd_stderr));
    cloud.set_field(names::KS, FieldData::F32(map.ks));
    if materials > 0 {
        let ids: Vec<i32> = map
            .signature
            .iter()
            .map(|&s| {
                if (s as usize) < materials {
                    s as i32
                } else {
                    -1
                }
            })
            .collect();
        cloud.set_field("kd_material", FieldData::I32(ids));
    }
}

/// Ring ids: the cloud's `ring` field, or (for KITTI's ringless `.bin`)
/// recovered from the point order.
pub fn ring_ids(cloud: &PointCloud, path: &Path, log: &mut Log) -> Option<Vec<u32>> {
    if let Some(f) = cloud.field(names::RING) {
        return Some(
            (0..f.data.len())
                .map(|i| f.data.get_f64(i) as u32)
                .collect(),
        );
    }
    let r = super::geometry::kitti_bin(path)
        .then(|| crate::geometry::rings::rings_from_order(cloud))
        .flatten()?;
    let count = r.iter().max().map_or(0, |m| m + 1);
    log.note(format!(
        "{}: no ring field; {count} rings recovered from the point order",
        path.display()
    ));
    Some(r)
}
