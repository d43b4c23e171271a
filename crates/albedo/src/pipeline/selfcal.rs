//! Self-calibration as the reflectance job runs it: Z(r), g(θ) and ring
//! gains from the scan itself, written as a reusable calibration.toml with
//! plots of the curves; or the same read back from a calibration.toml.

use super::inputs::{field_f32, read_calibration};
use super::{beside, write_text, Log};
use crate::cloud::{names, PointCloud};
use crate::error::{Error, Result};
use crate::reflectance::calibrate::{
    AngleResponse, BeamGains, CalibrationFile, Quality, ScanGains, SelfCalibrationReport,
};
use crate::reflectance::selfcal::{
    self_calibrate, self_calibrate_joint, JointCalibration, Scan, SelfCalOptions, SelfCalibration,
};
use crate::reflectance::Attenuation;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Default)]
pub struct SelfCalibrateOptions {
    /// Ring gains also where the rings were recovered from the point order.
    pub per_ring: bool,
    /// No ring gains, even where the cloud has a `ring` field.
    pub no_per_ring: bool,
    /// Where to write the calibration (default: OUT_calibration.toml).
    pub write_calibration: Option<PathBuf>,
    /// Z's roughness penalty, instead of the cross-validated choice (for
    /// where the data do not make one: see the warning).
    pub range_smoothness: Option<f64>,
}

/// A calibration to apply beyond Z_att: g(θ) and per-point gains.
pub struct Response {
    pub attenuation: Attenuation,
    pub angle: Option<(Vec<f64>, Vec<f64>)>,
    pub gain: Option<Vec<f32>>,
    /// The calibration.toml a self-calibration wrote.
    pub written: Option<PathBuf>,
}

/// Per-point gains from per-ring gains and a gain of the whole scan.
fn gains_of(
    ring: Option<&[u32]>,
    gain: &[f64],
    scan_gain: Option<f64>,
    n: usize,
) -> Option<Vec<f32>> {
    let scan_gain = scan_gain.unwrap_or(1.0);
    match ring.filter(|_| !gain.is_empty()) {
        Some(ring) => Some(
            ring.iter()
                .map(|&r| (gain.get(r as usize).copied().unwrap_or(1.0) * scan_gain) as f32)
                .collect(),
        ),
        None => (scan_gain != 1.0).then(|| vec![scan_gain as f32; n]),
    }
}

/// `[angle]`, `[beams]` and the `[scans]` gain of the input named `scan`
/// (its file stem) of a calibration.toml, when it has them.
pub fn stored_response(
    path: &Path,
    ring: Option<&[u32]>,
    scan: Option<(&str, usize)>,
) -> Result<Option<Response>> {
    let file = read_calibration(path)?;
    if file.angle.is_none() && file.beams.is_none() && file.scans.is_none() {
        return Ok(None);
    }
    let scan_gain = scan.and_then(|(name, _)| file.scans.as_ref()?.of(name));
    let n = scan.map_or(ring.map_or(0, |r| r.len()), |s| s.1);
    let beams = file.beams.map(|b| b.gain).unwrap_or_default();
    Ok(Some(Response {
        attenuation: file.attenuation,
        angle: file.angle.map(|a| (a.degrees, a.factor)),
        gain: gains_of(ring, &beams, scan_gain, n),
        written: None,
    }))
}

/// Self-calibrates the scan, writes the calibration and its plots beside
/// the output (`(input, output)` name them), and returns the response.
pub fn self_calibrate_and_write(
    cloud: &PointCloud,
    (input, output): (&Path, &Path),
    (range, incidence): (&[f32], &[f32]),
    ring: Option<&[u32]>,
    options: &SelfCalibrateOptions,
    log: &mut Log,
) -> Result<Response> {
    let (cal, mut response) =
        self_calibrate_scan(cloud, input, (range, incidence), ring, options, log)?;
    let out = options
        .write_calibration
        .clone()
        .unwrap_or_else(|| default_calibration_path(output));
    write_self_calibration(&out, &cal, log)?;
    response.written = Some(out);
    Ok(response)
}

/// Self-calibrates one scan (`input` names it in messages); writes nothing.
pub fn self_calibrate_scan(
    cloud: &PointCloud,
    input: &Path,
    (range, incidence): (&[f32], &[f32]),
    ring: Option<&[u32]>,
    options: &SelfCalibrateOptions,
    log: &mut Log,
) -> Result<(SelfCalibration, Response)> {
    let [nx, ny, nz] = normals_of(cloud, input)?;
    let solve_options = solve_options(options, &[cloud]);
    let Some(cal) = self_calibrate(
        cloud,
        [&nx, &ny, &nz],
        range,
        incidence,
        ring,
        &solve_options,
    ) else {
        return Err(Error::bad_input(
            input,
            "too few points in surface patches to self-calibrate",
        ));
    };
    warn_of_what_was_not_separated(&cal, log);
    let response = Response {
        attenuation: cal.attenuation(),
        angle: Some((cal.angle_deg.clone(), cal.angle_factor.clone())),
        gain: gains_of(ring, &cal.ring_gain, None, cloud.len()),
        written: None,
    };
    Ok((cal, response))
}

/// A self-calibration as a calibration.toml at `out`, with its plots.
pub fn write_self_calibration(out: &Path, cal: &SelfCalibration, log: &mut Log) -> Result<()> {
    write_text(out, &calibration_file(cal, None).to_toml())?;
    plot_curves(out, cal)?;
    log.info(format!(
        "self-calibration: {} patches, {} points, residual σ {:.3} (log); wrote {} and its plots",
        cal.patches,
        cal.points_used,
        cal.residual_sigma,
        out.display()
    ));
    Ok(())
}

/// The normals a self-calibration needs, or an error naming the file.
pub fn normals_of(cloud: &PointCloud, input: &Path) -> Result<[Vec<f32>; 3]> {
    let normal = |name: &str| field_f32(cloud, name);
    match (normal(names::NX), normal(names::NY), normal(names::NZ)) {
        (Some(nx), Some(ny), Some(nz)) => Ok([nx, ny, nz]),
        _ => Err(Error::bad_input(
            input,
            "--self-calibrate needs normals (nx ny nz)",
        )),
    }
}

/// Ring gains where a cloud carries a ring field (the sensor's own beams);
/// for rings recovered from the point order only when asked.
pub fn solve_options(options: &SelfCalibrateOptions, clouds: &[&PointCloud]) -> SelfCalOptions {
    let has_ring_field = clouds.iter().any(|c| c.field(names::RING).is_some());
    SelfCalOptions {
        per_ring: !options.no_per_ring && (options.per_ring || has_ring_field),
        range_smoothness: options.range_smoothness,
        ..Default::default()
    }
}

/// One input of a joint self-calibration: where it came from and goes,
/// its points and geometry.
pub struct JointInput<'a> {
    pub input: &'a Path,
    /// Its name in `[scans]` (the input's stem, with `:group` for a group
    /// of an input split by a field).
    pub name: String,
    /// How messages name it.
    pub label: String,
    pub output: &'a Path,
    pub cloud: &'a PointCloud,
    pub range: &'a [f32],
    pub incidence: &'a [f32],
    pub ring: Option<&'a [u32]>,
}

/// An input's name in `[scans]`: its file stem.
pub fn scan_name(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

/// Self-calibrates several inputs together (one Z, one g, ring gains and a
/// gain per input) and returns the calibration and each input's response;
/// writes nothing. None when no surface is seen by two of them.
pub fn self_calibrate_jointly(
    inputs: &[JointInput],
    options: &SelfCalibrateOptions,
    log: &mut Log,
) -> Result<Option<(JointCalibration, Vec<Response>)>> {
    let normals: Vec<[Vec<f32>; 3]> = inputs
        .iter()
        .map(|j| normals_of(j.cloud, j.input))
        .collect::<Result<_>>()?;
    let scans: Vec<Scan> = inputs
        .iter()
        .zip(&normals)
        .map(|(j, [nx, ny, nz])| Scan {
            cloud: j.cloud,
            normals: [nx, ny, nz],
            range: j.range,
            incidence_deg: j.incidence,
            ring: j.ring,
        })
        .collect();
    let clouds: Vec<&PointCloud> = inputs.iter().map(|j| j.cloud).collect();
    log.step("joint self-calibration");
    let Some(joint) = self_calibrate_joint(&scans, &solve_options(options, &clouds)) else {
        return Err(Error::Usage(format!(
            "{}: too few points in surface patches to self-calibrate",
            list_of(inputs)
        )));
    };
    if joint.tie_patches == 0 {
        return Ok(None);
    }
    let cal = &joint.calibration;
    let responses = inputs
        .iter()
        .enumerate()
        .map(|(s, j)| Response {
            attenuation: cal.attenuation(),
            angle: Some((cal.angle_deg.clone(), cal.angle_factor.clone())),
            gain: gains_of(
                j.ring,
                &cal.ring_gain,
                cal.scan_gain.get(s).copied(),
                j.cloud.len(),
            ),
            written: None,
        })
        .collect();
    Ok(Some((joint, responses)))
}

/// [`self_calibrate_jointly`], written to `calibration` with its plots.
/// Inputs that share no surface cannot be calibrated together: each is
/// then calibrated on its own, with a warning.
pub fn self_calibrate_jointly_and_write(
    inputs: &[JointInput],
    calibration: &Path,
    options: &SelfCalibrateOptions,
    log: &mut Log,
) -> Result<Vec<Response>> {
    let Some((joint, mut responses)) = self_calibrate_jointly(inputs, options, log)? else {
        log.warn(format!(
            "{}: no surface is seen by two of these inputs (different frames, or no overlap): each is self-calibrated on its own",
            list_of(inputs)
        ));
        return calibrate_one_by_one(inputs, options, log);
    };
    let names: Vec<String> = inputs.iter().map(|j| j.name.clone()).collect();
    write_joint_calibration(calibration, &joint, &names, log)?;
    for r in &mut responses {
        r.written = Some(calibration.to_path_buf());
    }
    Ok(responses)
}

/// A joint calibration as calibration.toml (with `[scans]`: `names` are
/// the inputs' stems) and its plots, saying what it could not separate.
pub fn write_joint_calibration(
    calibration: &Path,
    joint: &JointCalibration,
    names: &[String],
    log: &mut Log,
) -> Result<()> {
    let cal = &joint.calibration;
    warn_of_what_was_not_separated(cal, log);
    for &s in &joint.untied_scans {
        log.warn(format!(
            "{}: shares no surface with the other inputs: its gain is not pinned down (held at the others' mean)",
            names.get(s).map_or("?", |n| n.as_str())
        ));
    }
    write_text(
        calibration,
        &calibration_file(cal, Some((names, joint.tie_patches))).to_toml(),
    )?;
    plot_curves(calibration, cal)?;
    log.info(format!(
        "joint self-calibration of {} inputs: {} patches ({} tied across inputs, {} points matched), residual σ {:.3} (log), input gains {}; wrote {} and its plots",
        names.len(),
        cal.patches,
        joint.tie_patches,
        joint.tied_points,
        cal.residual_sigma,
        cal.scan_gain
            .iter()
            .map(|g| format!("{g:.3}"))
            .collect::<Vec<_>>()
            .join(" "),
        calibration.display()
    ));
    Ok(())
}

/// Each input self-calibrated alone, its calibration beside its output
/// (a group's as `OUT_<field>_<value>_calibration.toml`).
fn calibrate_one_by_one(
    inputs: &[JointInput],
    options: &SelfCalibrateOptions,
    log: &mut Log,
) -> Result<Vec<Response>> {
    inputs
        .iter()
        .map(|j| {
            let alone = SelfCalibrateOptions {
                write_calibration: j.name.split_once(':').map(|(_, group)| {
                    let stem = scan_name(j.output);
                    let group = group.replace(['=', ':', '/'], "_");
                    j.output
                        .with_file_name(format!("{stem}_{group}_calibration.toml"))
                }),
                ..options.clone()
            };
            self_calibrate_and_write(
                j.cloud,
                (j.input, j.output),
                (j.range, j.incidence),
                j.ring,
                &alone,
                log,
            )
        })
        .collect()
}

fn list_of(inputs: &[JointInput]) -> String {
    inputs
        .iter()
        .map(|j| j.label.clone())
        .collect::<Vec<_>>()
        .join(", ")
}

/// `OUT.ply` → `OUT_calibration.toml`.
pub fn default_calibration_path(output: &Path) -> PathBuf {
    let stem = output
        .file_stem()
        .map_or("albedo".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}_calibration.toml"))
}

/// Penalties of Z's roughness at or below this count as the rough end.
const RANGE_GRID_MIDDLE: f64 = 1e-6;

/// Says which curve was held, or not pinned down, and why.
pub(crate) fn warn_of_what_was_not_separated(cal: &SelfCalibration, log: &mut Log) {
    if let Some((slope, r0, r1)) = cal.range_implausible {
        log.warn(format!(
            "self-calibration: fitted freely, Z_att went as r^{slope:.1} between {r0:.1} and {r1:.1} m, which no receiver does (range and what lies there were not told apart): held at the extended-target law r⁻² instead"
        ));
    } else if cal.range_held_flat {
        log.warn(format!(
            "self-calibration: the ranges span only {:.1}–{:.1} m: Z_att held at the extended-target law r⁻² (range and what lies there cannot be told apart over so little)",
            cal.range.first().copied().unwrap_or(f64::NAN),
            cal.range.last().copied().unwrap_or(f64::NAN)
        ));
    } else if !cal.unpinned_ranges.is_empty() {
        let held = match cal.held_ends {
            (Some(lo), Some(hi)) => {
                format!("; held flat below {lo:.1} m and at the extended-target law r⁻² beyond {hi:.1} m, not extrapolated")
            }
            (Some(lo), None) => format!("; held flat below {lo:.1} m, not extrapolated"),
            (None, Some(hi)) => {
                format!("; held at the extended-target law r⁻² beyond {hi:.1} m, not extrapolated")
            }
            (None, None) => String::new(),
        };
        log.warn(format!(
            "self-calibration: Z_att is not pinned down near {} m (too few points there){held}",
            cal.unpinned_ranges
                .iter()
                .map(|r| format!("{r:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if let Some((spread, factor)) = cal.range_undecided {
        log.warn(format!(
            "self-calibration: the data do not choose Z_att's shape: held-out patches are predicted within {:.1} % as well by the roughest Z as by the smoothest, and the two differ by up to {factor:.2}× over the ranges pinned down; k_d compared across ranges rests on that choice (the {} was taken; --range-smoothness 1e-7 or 1e-4 takes either end)",
            100.0 * spread,
            if cal.range_smoothness <= RANGE_GRID_MIDDLE { "rougher" } else { "smoother" }
        ));
    }
    let tied: Vec<String> = cal
        .unpinned_angles
        .iter()
        .map(|(a, why)| format!("{a:.0}° ({why})"))
        .collect();
    if !tied.is_empty() {
        log.warn(format!(
            "self-calibration: g(θ) is not pinned down apart from Z at {}",
            tied.join(", ")
        ));
    }
}

/// The calibration.toml of a self-calibration: Z as a table, `[angle]`,
/// `[beams]` and `[self_calibration]`.
fn calibration_file(cal: &SelfCalibration, joint: Option<(&[String], usize)>) -> CalibrationFile {
    CalibrationFile {
        attenuation: cal.attenuation(),
        quality: Quality {
            model: "table".into(),
            points: cal.points_used,
            ..Default::default()
        },
        candidates: Vec::new(),
        angle: Some(AngleResponse {
            degrees: cal.angle_deg.clone(),
            factor: cal.angle_factor.clone(),
        }),
        beams: (!cal.ring_gain.is_empty()).then(|| BeamGains {
            gain: cal.ring_gain.clone(),
        }),
        scans: joint.map(|(names, _)| ScanGains {
            names: names.to_vec(),
            gain: cal.scan_gain.clone(),
        }),
        self_calibration: Some(SelfCalibrationReport {
            patches: cal.patches,
            points: cal.points_used,
            reference_range: cal.reference_range,
            residual_sigma: cal.residual_sigma,
            unpinned_ranges: cal.unpinned_ranges.clone(),
            held_flat_below: cal.held_ends.0,
            held_inverse_square_above: cal.held_ends.1,
            unpinned_angles: cal.unpinned_angles.iter().map(|a| a.0).collect(),
            range_undecided_cv_spread: cal.range_undecided.map(|u| u.0),
            range_undecided_factor: cal.range_undecided.map(|u| u.1),
            tie_patches: joint.map_or(0, |j| j.1),
        }),
    }
}

/// The fitted Z(r) and g(θ), beside the calibration.
fn plot_curves(out: &Path, cal: &SelfCalibration) -> Result<()> {
    let curve = |xs: &[f64], ys: &[f64]| -> Vec<(f64, f64)> {
        xs.iter().copied().zip(ys.iter().copied()).collect()
    };
    let plot_z = beside(out, "range");
    crate::render::plots::scatter_with_curves(
        &plot_z,
        "Self-calibrated Z_att(r)",
        "range (m)",
        "Z_att (1 at the median range)",
        &cal.range,
        &cal.range_factor,
        &[("Z_att".into(), curve(&cal.range, &cal.range_factor))],
    )
    .map_err(|e| Error::Usage(format!("{}: {e}", plot_z.display())))?;
    let plot_g = beside(out, "angle");
    let cos: Vec<(f64, f64)> = (0..=85)
        .map(|d| (d as f64, (d as f64).to_radians().cos()))
        .collect();
    crate::render::plots::scatter_with_curves(
        &plot_g,
        "Self-calibrated angle response g(θ)",
        "incidence θ (°)",
        "g (1 at 0°)",
        &cal.angle_deg,
        &cal.angle_factor,
        &[
            ("g".into(), curve(&cal.angle_deg, &cal.angle_factor)),
            ("cos θ (Lambert)".into(), cos),
        ],
    )
    .map_err(|e| Error::Usage(format!("{}: {e}", plot_g.display())))
}
