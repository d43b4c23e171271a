//! The reflectance job over several inputs of one survey (scans from
//! several positions, airborne strips, tiles), each written to
//! `DIR/<input stem>.<ext>`. With a self-calibration the inputs are
//! calibrated together: one Z(r), one g(θ), ring gains and a gain per
//! input, written once as `DIR/calibration.toml`.

use super::groups::{scatter_kd_fields, split_by};
use super::reflectance::{check_model, map_kd, prepare, PreparedScan, ReflectanceJob};
use super::reflectance::{CalibrationSource, ReflectanceSummary};
use super::reflectance::{AUTO, DEFAULT_MODEL};
use super::selfcal::{
    default_calibration_path, normals_of, scan_name, self_calibrate_jointly,
    self_calibrate_jointly_and_write, self_calibrate_scan, stored_response,
    write_joint_calibration, JointInput, Response, SelfCalibrateOptions,
};
use super::{check_output, write_cloud, Log};
use crate::cloud::names;
use crate::error::{Error, Result};
use crate::io::{Format, ReadOptions};
use crate::reflectance::selfcal::{
    scan_samples, solve_joint, JointCalibration, Scan, ScanSamples, SelfCalOptions,
};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

mod pooled;
pub use pooled::{pooled_curves, CurveSamples};
mod tiled;

#[derive(Clone, Debug, Default)]
pub struct SurveyJob {
    pub inputs: Vec<PathBuf>,
    pub out_dir: PathBuf,
    /// One sensor origin per input, overriding what each file says (empty:
    /// each file's own, or `job.read.origin` for all).
    pub origins: Vec<[f64; 3]>,
    /// The settings of each input's reflectance job (its input and output
    /// are ignored).
    pub job: ReflectanceJob,
    /// Split each input by this field (`point_source_id`: airborne flight
    /// lines): each group is calibrated as an input of its own (its own
    /// gain) and mapped from its own points; each input is still written
    /// whole, in its order.
    pub by: Option<String>,
    /// With one input: the file to write (instead of `out_dir`), with the
    /// calibration beside it as `OUT_calibration.toml`.
    pub output: Option<PathBuf>,
    /// Map each input alone even where the inputs are tiles of one survey
    /// (by default their neighbours are then sought across the tiles' edges).
    pub no_halos: bool,
    /// Whether `job.model` was chosen by the caller. If not, several
    /// inputs self-calibrated together are mapped with `auto` (see
    /// [`joint_model`]).
    pub model_named: bool,
}

#[derive(Debug, serde::Serialize)]
pub struct SurveyReport {
    pub inputs: Vec<ReflectanceSummary>,
    /// The calibration written by a self-calibration (joint, or one per
    /// input when they share no surface).
    pub calibrations: Vec<String>,
    /// Whether the inputs were self-calibrated together.
    pub joint: bool,
}

pub fn run(job: &SurveyJob, log: &mut Log) -> Result<SurveyReport> {
    check_model(&job.job)?;
    let outputs = outputs_of(job)?;
    if tiled::is_tiled_survey(job, log)? {
        return tiled::run_tiled(job, &outputs, log);
    }
    let with_model;
    let job = match joint_model(job) {
        Some(model) => {
            log.info(format!(
                "{} inputs self-calibrated as one survey: --model {model} by default (a surface whose curve falls unlike the scene's g(θ) gets its own; --model {DEFAULT_MODEL} for one model everywhere)",
                job.inputs.len()
            ));
            with_model = SurveyJob {
                job: ReflectanceJob {
                    model: model.to_string(),
                    ..job.job.clone()
                },
                ..job.clone()
            };
            &with_model
        }
        None => job,
    };
    let calibration = joint_calibration_path(job);
    if let Some(c) = &calibration {
        check_output(c)?;
    }
    let mut scans = Vec::with_capacity(job.inputs.len());
    for (k, input) in job.inputs.iter().enumerate() {
        scans.push(prepare(&job.job, input, &read_options(job, k), log)?);
    }
    let (inputs, calibrations) = match &job.by {
        None => calibrate_and_map(&job.job, &mut scans, &outputs, calibration.as_deref(), log)?,
        Some(field) => {
            let (mut parts, members) = split_by(&scans, field)?;
            let part_outputs: Vec<PathBuf> = members
                .iter()
                .map(|m| outputs.get(m.scan).cloned().unwrap_or_default())
                .collect();
            let mapped = calibrate_and_map(
                &job.job,
                &mut parts,
                &part_outputs,
                calibration.as_deref(),
                log,
            )?;
            scatter_kd_fields(&parts, &members, &mut scans);
            mapped
        }
    };
    // Written only once every input is mapped: a failure leaves nothing.
    for (scan, out) in scans.iter().zip(&outputs) {
        write_cloud(out, &scan.cloud, &job.job.write, log)?;
    }
    Ok(SurveyReport {
        joint: calibrations.len() == 1 && inputs.len() > 1,
        inputs,
        calibrations,
    })
}

/// The model that several inputs self-calibrated together are mapped
/// with when the caller named none: `auto`. Two stations see each surface
/// at other angles, so where a surface's angle response is not the
/// scene's g(θ) (a glossy or a very rough one) the same point's k_d
/// differs between them by the curves' ratio; its own curve removes that
/// (the two-positions preset's glossy column 0.372 → 0.044, its foliage
/// 0.160 → 0.034, median |Δ ln k_d|). None where the job names a model or
/// materials, splits one input `--by` a field (the strips of one
/// airborne file, not measured), or is not a joint self-calibration.
pub fn joint_model(job: &SurveyJob) -> Option<&'static str> {
    let joint = job.inputs.len() > 1
        && job.by.is_none()
        && job.job.materials.is_none()
        && matches!(job.job.calibration, CalibrationSource::SelfCalibrate(_));
    (joint && !job.model_named).then_some(AUTO)
}

/// Calibrates the scans (together, when self-calibrated) and maps their
/// k_d: each scan's summary, and the calibrations written.
fn calibrate_and_map(
    job: &ReflectanceJob,
    scans: &mut [PreparedScan],
    outputs: &[PathBuf],
    calibration: Option<&Path>,
    log: &mut Log,
) -> Result<(Vec<ReflectanceSummary>, Vec<String>)> {
    let responses = match (&job.calibration, calibration) {
        (CalibrationSource::SelfCalibrate(o), Some(path)) => {
            let inputs = joint_inputs(scans, outputs);
            Some(self_calibrate_jointly_and_write(&inputs, path, o, log)?)
        }
        (CalibrationSource::SelfCalibrate(o), None) => Some(calibrate_in_memory(scans, o, log)?),
        (CalibrationSource::File(p), _) => Some(
            scans
                .iter()
                .map(|s| response_in_file(p, s))
                .collect::<Result<Vec<_>>>()?
                .into_iter()
                .collect::<Option<Vec<_>>>()
                .unwrap_or_default(),
        ),
        _ => None,
    };
    let summaries = if job.model == AUTO && scans.len() > 1 {
        pooled::map_with_pooled_curves(job, scans, responses.as_deref(), outputs, log)?
    } else {
        let mut summaries = Vec::with_capacity(scans.len());
        for (k, scan) in scans.iter_mut().enumerate() {
            let response = responses.as_ref().and_then(|r| r.get(k));
            let out = outputs.get(k).map_or(Path::new(""), |p| p.as_path());
            summaries.push(map_kd(job, scan, response, out, log)?);
        }
        summaries
    };
    let mut calibrations: Vec<String> = responses
        .iter()
        .flatten()
        .filter_map(|r| r.written.as_ref().map(|p| p.display().to_string()))
        .collect();
    calibrations.dedup();
    Ok((summaries, calibrations))
}

/// A scan's response in a stored calibration (its own gain by its stem).
fn response_in_file(calibration: &Path, scan: &PreparedScan) -> Result<Option<Response>> {
    let name = scan.name();
    stored_response(
        calibration,
        scan.ring.as_deref(),
        Some((&name, scan.cloud.len())),
    )
}

/// The scans self-calibrated together, writing nothing (each alone, with
/// a warning, when they share no surface): each one's response.
fn calibrate_in_memory(
    scans: &[PreparedScan],
    options: &SelfCalibrateOptions,
    log: &mut Log,
) -> Result<Vec<Response>> {
    let outputs = vec![PathBuf::new(); scans.len()];
    let inputs = joint_inputs(scans, &outputs);
    if let Some((_, responses)) = self_calibrate_jointly(&inputs, options, log)? {
        return Ok(responses);
    }
    log.warn(format!(
        "{}: no surface is seen by two of these groups: each is self-calibrated on its own",
        scans
            .iter()
            .map(|s| s.label())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    scans
        .iter()
        .map(|s| {
            let geometry = (&s.geometry.range[..], &s.geometry.incidence_deg[..]);
            self_calibrate_scan(
                &s.cloud,
                &s.input,
                geometry,
                s.ring.as_deref(),
                options,
                log,
            )
            .map(|(_, r)| r)
        })
        .collect()
}

/// A cloud already read and prepared, split by `field` (Python's
/// `reflectance(by=...)`): its groups calibrated as the job says — with a
/// self-calibration together and writing nothing — each mapped from its
/// own points, and the k_d fields put back into `scan` in its order.
pub fn map_by_groups(
    job: &ReflectanceJob,
    scan: &mut PreparedScan,
    field: &str,
    log: &mut Log,
) -> Result<Vec<ReflectanceSummary>> {
    let (mut parts, members) = split_by(std::slice::from_ref(scan), field)?;
    let outputs = vec![PathBuf::new(); parts.len()];
    let (summaries, _) = calibrate_and_map(job, &mut parts, &outputs, None, log)?;
    scatter_kd_fields(&parts, &members, std::slice::from_mut(scan));
    Ok(summaries)
}

/// Each input's read options: its own origin from `origins` when given.
fn read_options(job: &SurveyJob, k: usize) -> ReadOptions {
    ReadOptions {
        origin: job.origins.get(k).copied().or(job.job.read.origin),
        ..job.job.read.clone()
    }
}

/// Where the joint calibration goes: `--write-calibration`, else
/// `DIR/calibration.toml`; None without a self-calibration.
fn joint_calibration_path(job: &SurveyJob) -> Option<PathBuf> {
    match &job.job.calibration {
        CalibrationSource::SelfCalibrate(o) => Some(o.write_calibration.clone().unwrap_or_else(
            || match &job.output {
                Some(out) => default_calibration_path(out),
                None => job.out_dir.join("calibration.toml"),
            },
        )),
        _ => None,
    }
}

fn joint_inputs<'a>(scans: &'a [PreparedScan], outputs: &'a [PathBuf]) -> Vec<JointInput<'a>> {
    scans
        .iter()
        .zip(outputs)
        .map(|(s, out)| JointInput {
            input: &s.input,
            name: s.name(),
            label: s.label(),
            output: out,
            cloud: &s.cloud,
            range: &s.geometry.range,
            incidence: &s.geometry.incidence_deg,
            ring: s.ring.as_deref(),
        })
        .collect()
}

/// `DIR/<input stem>.<ext>` for every input: the input's format unless
/// `--to` (formats that cannot hold the k_d fields, KITTI and nuScenes
/// `.bin`, become PLY). Checked before any work: the folder exists, the
/// origins match the inputs, and no two inputs write the same file.
fn outputs_of(job: &SurveyJob) -> Result<Vec<PathBuf>> {
    if job.inputs.is_empty() {
        return Err(Error::Usage("no input files".into()));
    }
    if job.job.read.write_trajectory.is_some() && job.inputs.len() > 1 {
        return Err(Error::Usage(
            "--write-trajectory writes one input's trajectory: give one input".into(),
        ));
    }
    if let Some(out) = &job.output {
        if job.inputs.len() != 1 {
            return Err(Error::Usage(format!(
                "{} inputs and one output file: several inputs need --out-dir DIR",
                job.inputs.len()
            )));
        }
        check_output(out)?;
        return Ok(vec![out.clone()]);
    }
    if !job.out_dir.is_dir() {
        return Err(Error::bad_input(
            &job.out_dir,
            "is not a folder (--out-dir must exist)",
        ));
    }
    if !job.origins.is_empty() && job.origins.len() != job.inputs.len() {
        return Err(Error::Usage(format!(
            "--origins gives {} origins for {} inputs (one per input, in order)",
            job.origins.len(),
            job.inputs.len()
        )));
    }
    let mut seen = HashSet::new();
    job.inputs
        .iter()
        .map(|input| {
            let out = output_of(input, &job.out_dir, job.job.write.format);
            if !seen.insert(out.clone()) {
                return Err(Error::bad_input(
                    input,
                    format!(
                        "would be written to {}, as an earlier input is (two inputs with one file name)",
                        out.display()
                    ),
                ));
            }
            if same_file(input, &out) {
                return Err(Error::bad_input(
                    input,
                    "--out-dir is the input's own folder: the output would replace the input",
                ));
            }
            Ok(out)
        })
        .collect()
}

fn output_of(input: &Path, dir: &Path, to: Option<Format>) -> PathBuf {
    let format = to.or_else(|| Format::from_path(input));
    let ext = match format {
        Some(Format::Kitti | Format::Nuscenes) | None => "ply",
        Some(f) => f.name(),
    };
    let name = input.file_name().map_or_else(
        || "albedo".to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let stem = name
        .strip_suffix(".pcd.bin")
        .map(str::to_string)
        .unwrap_or_else(|| scan_name(input));
    dir.join(format!("{stem}.{ext}"))
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (
        a.canonicalize(),
        b.parent().and_then(|d| d.canonicalize().ok()),
    ) {
        (Ok(a), Some(dir)) => b.file_name().is_some_and(|n| a == dir.join(n)),
        _ => false,
    }
}

/// A cluster's map step: one input read and prepared where it lies, and
/// its share of the joint self-calibration (its patched points); also
/// whether it has a `ring` field (ring gains are fitted if any input has).
pub fn input_samples(
    job: &ReflectanceJob,
    input: &Path,
    read: &ReadOptions,
    log: &mut Log,
) -> Result<(ScanSamples, bool)> {
    let scan = prepare(job, input, read, log)?;
    let [nx, ny, nz] = normals_of(&scan.cloud, input)?;
    let samples = scan_samples(
        &Scan {
            cloud: &scan.cloud,
            normals: [&nx, &ny, &nz],
            range: &scan.geometry.range,
            incidence_deg: &scan.geometry.incidence_deg,
            ring: scan.ring.as_deref(),
        },
        &SelfCalOptions::default(),
    )
    .ok_or_else(|| Error::bad_input(input, "has no intensity to self-calibrate"))?;
    Ok((samples, scan.cloud.field(names::RING).is_some()))
}

/// A cluster's map step of `--model auto` over several inputs: one input
/// read, prepared and mapped under `calibration` with the default model,
/// and its share of the pooled curve search ([`pooled_curves`] is the
/// reduce step; each input is then mapped with its share as
/// [`ReflectanceJob::curves`]).
pub fn input_curve_samples(
    job: &ReflectanceJob,
    input: &Path,
    read: &ReadOptions,
    calibration: Option<&Path>,
    log: &mut Log,
) -> Result<CurveSamples> {
    let scan = prepare(job, input, read, log)?;
    let response = match calibration {
        Some(c) => response_in_file(c, &scan)?,
        None => None,
    };
    let first = super::reflectance::first_map(job, &scan, (response.as_ref(), None, None), log)?;
    Ok(pooled::curve_samples(&scan, &first))
}

/// A cluster's reduce step: ties and one solve over every input's samples
/// (`names`: the inputs' stems, in order), written as `calibration` with
/// its plots. The same solve as [`run`]'s, so the same calibration.
pub fn solve_samples(
    samples: &[ScanSamples],
    (names, any_ring_field): (&[String], bool),
    calibration: &Path,
    options: &SelfCalibrateOptions,
    log: &mut Log,
) -> Result<JointCalibration> {
    check_output(calibration)?;
    let solve = SelfCalOptions {
        per_ring: !options.no_per_ring && (options.per_ring || any_ring_field),
        range_smoothness: options.range_smoothness,
        ..Default::default()
    };
    let Some(joint) = solve_joint(samples, &solve) else {
        return Err(Error::Usage(format!(
            "{}: too few points in surface patches to self-calibrate",
            names.join(", ")
        )));
    };
    if joint.tie_patches == 0 && samples.len() > 1 {
        return Err(Error::Usage(format!(
            "{}: no surface is seen by two of these inputs (different frames, or no overlap): they cannot be calibrated together",
            names.join(", ")
        )));
    }
    write_joint_calibration(calibration, &joint, names, log)?;
    Ok(joint)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(inputs: usize) -> SurveyJob {
        SurveyJob {
            inputs: vec![PathBuf::from("a.ply"); inputs],
            job: ReflectanceJob {
                calibration: CalibrationSource::SelfCalibrate(SelfCalibrateOptions::default()),
                ..Default::default()
            },
            ..Default::default()
        }
    }

    #[test]
    fn auto_is_the_default_only_of_a_joint_self_calibration() {
        assert_eq!(joint_model(&joint(2)), Some(AUTO));
        assert_eq!(joint_model(&joint(1)), None);
        let named = SurveyJob {
            model_named: true,
            ..joint(2)
        };
        assert_eq!(joint_model(&named), None);
        let by = SurveyJob {
            by: Some("point_source_id".into()),
            ..joint(2)
        };
        assert_eq!(joint_model(&by), None);
        let mut with_file = joint(2);
        with_file.job.calibration = CalibrationSource::File("cal.toml".into());
        assert_eq!(joint_model(&with_file), None);
        let mut materials = joint(2);
        materials.job.materials = Some("m.toml".into());
        assert_eq!(joint_model(&materials), None);
    }
}
