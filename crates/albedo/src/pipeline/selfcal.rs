//! Self-calibration as the reflectance job runs it: Z(r), g(θ) and ring
//! gains from the scan itself, written as a reusable calibration.toml with
//! plots of the curves; or the same read back from a calibration.toml.

use super::inputs::{field_f32, read_calibration};
use super::{beside, write_text, Log};
use crate::cloud::{names, PointCloud};
use crate::error::{Error, Result};
use crate::reflectance::calibrate::{
    AngleResponse, BeamGains, CalibrationFile, Quality, SelfCalibrationReport,
};
use crate::reflectance::selfcal::{self_calibrate, SelfCalOptions, SelfCalibration};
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
}

/// A calibration to apply beyond Z_att: g(θ) and per-point gains.
pub struct Response {
    pub attenuation: Attenuation,
    pub angle: Option<(Vec<f64>, Vec<f64>)>,
    pub gain: Option<Vec<f32>>,
    /// The calibration.toml a self-calibration wrote.
    pub written: Option<PathBuf>,
}

/// Per-point gains from per-ring gains.
fn gains_of(ring: Option<&[u32]>, gain: &[f64]) -> Option<Vec<f32>> {
    let ring = ring?;
    (!gain.is_empty()).then(|| {
        ring.iter()
            .map(|&r| gain.get(r as usize).copied().unwrap_or(1.0) as f32)
            .collect()
    })
}

/// `[angle]` and `[beams]` of a calibration.toml, when it has them.
pub fn stored_response(path: &Path, ring: Option<&[u32]>) -> Result<Option<Response>> {
    let file = read_calibration(path)?;
    if file.angle.is_none() && file.beams.is_none() {
        return Ok(None);
    }
    Ok(Some(Response {
        attenuation: file.attenuation,
        angle: file.angle.map(|a| (a.degrees, a.factor)),
        gain: file.beams.and_then(|b| gains_of(ring, &b.gain)),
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
    let normal = |name: &str| field_f32(cloud, name);
    let (Some(nx), Some(ny), Some(nz)) = (normal(names::NX), normal(names::NY), normal(names::NZ))
    else {
        return Err(Error::bad_input(
            input,
            "--self-calibrate needs normals (nx ny nz)",
        ));
    };
    // Ring gains where the cloud carries a ring field (the sensor's own
    // beams); for rings recovered from the point order only when asked.
    let has_ring_field = cloud.field(names::RING).is_some();
    let per_ring = !options.no_per_ring && (options.per_ring || has_ring_field);
    let solve_options = SelfCalOptions {
        per_ring,
        ..Default::default()
    };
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
    let out = options
        .write_calibration
        .clone()
        .unwrap_or_else(|| default_calibration_path(output));
    write_text(&out, &calibration_file(&cal).to_toml())?;
    plot_curves(&out, &cal)?;
    log.info(format!(
        "self-calibration: {} patches, {} points, residual σ {:.3} (log); wrote {} and its plots",
        cal.patches,
        cal.points_used,
        cal.residual_sigma,
        out.display()
    ));
    Ok(Response {
        attenuation: cal.attenuation(),
        angle: Some((cal.angle_deg.clone(), cal.angle_factor.clone())),
        gain: gains_of(ring, &cal.ring_gain),
        written: Some(out),
    })
}

/// `OUT.ply` → `OUT_calibration.toml`.
fn default_calibration_path(output: &Path) -> PathBuf {
    let stem = output
        .file_stem()
        .map_or("albedo".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}_calibration.toml"))
}

/// Says which curve was held, or not pinned down, and why.
fn warn_of_what_was_not_separated(cal: &SelfCalibration, log: &mut Log) {
    if cal.range_held_flat {
        log.warn(format!(
            "self-calibration: the ranges span only {:.1}–{:.1} m: Z_att held at 1 (range and what lies there cannot be told apart over so little)",
            cal.range.first().copied().unwrap_or(f64::NAN),
            cal.range.last().copied().unwrap_or(f64::NAN)
        ));
    } else if !cal.unpinned_ranges.is_empty() {
        log.warn(format!(
            "self-calibration: Z_att is not pinned down near {} m (too few points there)",
            cal.unpinned_ranges
                .iter()
                .map(|r| format!("{r:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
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
fn calibration_file(cal: &SelfCalibration) -> CalibrationFile {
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
        self_calibration: Some(SelfCalibrationReport {
            patches: cal.patches,
            points: cal.points_used,
            reference_range: cal.reference_range,
            residual_sigma: cal.residual_sigma,
            unpinned_ranges: cal.unpinned_ranges.clone(),
            unpinned_angles: cal.unpinned_angles.iter().map(|a| a.0).collect(),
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
