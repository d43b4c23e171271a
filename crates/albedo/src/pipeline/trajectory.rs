//! Where the sensor was, for files that did not store it: a trajectory the
//! user gives (`--trajectory FILE.csv`), else one reconstructed from the
//! points (airborne LAS: multi-return pulses, scan angles), which
//! `--write-trajectory FILE.csv` keeps. Every reading command says where
//! the positions came from.

use super::Log;
use crate::cloud::PointCloud;
use crate::error::{Error, Result};
use crate::geometry::given_trajectory::{origins_from_tracks, tracks_from_samples};
use crate::geometry::trajectory::{reconstruct, Track, TrajectoryOptions};
use crate::io::{Format, ReadOptions};
use std::fmt::Write as _;
use std::path::Path;

/// Where the file and the caller gave no sensor origin, an airborne
/// scan's trajectory is reconstructed from its multi-return pulses (each
/// point's ray then starts at the sensor's position at its GPS time), and
/// the log says so with the fit's residual; `write` keeps it as CSV.
/// Otherwise nothing changes.
pub fn ensure_origin(
    cloud: &mut PointCloud,
    path: &Path,
    write: Option<&Path>,
    log: &mut Log,
) -> Result<()> {
    if cloud.origin.is_known() || cloud.field("gps_time").is_none() {
        if let Some(w) = write {
            log.warn(format!(
                "{}: {}: nothing written to {}",
                path.display(),
                if cloud.origin.is_known() {
                    "the sensor positions were given, not reconstructed"
                } else {
                    "no gps_time, so no trajectory to reconstruct"
                },
                w.display()
            ));
        }
        return Ok(());
    }
    match reconstruct(cloud, &TrajectoryOptions::default()) {
        Ok((tracks, origin)) => {
            log.note(format!(
                "{}: no sensor origin stored: each flight line's trajectory was reconstructed from the points ({})",
                path.display(),
                describe(&tracks)
            ));
            cloud.origin = origin;
            if let Some(w) = write {
                write_csv(w, &tracks)?;
                log.info(format!("wrote the trajectory to {}", w.display()));
            }
        }
        Err(e) => log.note(format!(
            "{}: no sensor origin stored, and no trajectory could be reconstructed: {e}",
            path.display()
        )),
    }
    Ok(())
}

/// Where the sensor positions came from, for the reports: `--origin`,
/// `--trajectory FILE`, reconstructed from the points, the file, or
/// unknown. `known_before`: whether the cloud had them before
/// [`ensure_origin`] ran.
pub fn position_source(read: &ReadOptions, known_before: bool, known_after: bool) -> String {
    if read.origin.is_some() {
        "--origin".into()
    } else if let Some(t) = &read.trajectory {
        format!("--trajectory {}", t.display())
    } else if known_before {
        "the file".into()
    } else if known_after {
        "reconstructed from the points".into()
    } else {
        "unknown".into()
    }
}

fn describe(tracks: &[Track]) -> String {
    tracks
        .iter()
        .map(|t| {
            let from = if t.pulses > 0 {
                format!("{} multi-return pulses", t.pulses)
            } else {
                "from scan angles".to_string()
            };
            let agreement = if t.agreement_deg.is_finite() {
                format!(
                    ", rays within {:.2}° of the scan angles (median)",
                    t.agreement_deg
                )
            } else {
                String::new()
            };
            let set_aside = t.set_aside.map_or(String::new(), |(n, a)| {
                format!(", chosen over the track of its {n} multi-return pulses ({a:.2}°)")
            });
            format!(
                "line {}: {from}, residual {:.2}{agreement}{set_aside}",
                t.line, t.residual_m
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// `time,x,y,z,line`, one row per sample of each track, full precision.
fn write_csv(path: &Path, tracks: &[Track]) -> Result<()> {
    let mut text = String::from("time,x,y,z,line\n");
    for t in tracks {
        for (time, p) in &t.samples {
            let _ = writeln!(text, "{time},{},{},{},{}", p[0], p[1], p[2], t.line);
        }
    }
    super::write_text(path, &text)
}

/// The sensor's positions from a trajectory CSV (`time,x,y,z` and
/// optionally `line`, matched against `point_source_id`; `gps_time` is
/// also taken for `time`), interpolated at each point's gps_time.
pub fn apply_given(
    cloud: &mut PointCloud,
    path: &Path,
    trajectory: &Path,
    log: &mut Log,
) -> Result<()> {
    let tracks = read_csv(trajectory)?;
    let (origin, outside) =
        origins_from_tracks(cloud, &tracks).map_err(|e| Error::bad_input(path, e.to_string()))?;
    cloud.origin = origin;
    let samples: usize = tracks.iter().map(|t| t.samples.len()).sum();
    log.note(format!(
        "{}: sensor positions from {} ({} line{}, {samples} samples at 0.02 s)",
        path.display(),
        trajectory.display(),
        tracks.len(),
        if tracks.len() == 1 { "" } else { "s" }
    ));
    if outside > 0 {
        log.warn(format!(
            "{}: {outside} points lie outside {}'s time span (by more than 1 s) or its lines: they have no range (NaN)",
            path.display(),
            trajectory.display()
        ));
    }
    Ok(())
}

fn read_csv(path: &Path) -> Result<Vec<Track>> {
    let read = ReadOptions {
        format: Some(Format::Csv),
        ..Default::default()
    };
    let t = crate::io::read(path, &read)?.cloud;
    let column = |name: &str| {
        t.field(name).map(|f| {
            (0..f.data.len())
                .map(|i| f.data.get_f64(i))
                .collect::<Vec<f64>>()
        })
    };
    let Some(time) = column("time").or_else(|| column("gps_time")) else {
        return Err(Error::bad_input(
            path,
            format!(
                "a trajectory needs the columns time,x,y,z (and optionally line); it has: {}",
                t.field_names().join(",")
            ),
        ));
    };
    let line = column("line");
    tracks_from_samples(&time, [&t.x, &t.y, &t.z], line.as_deref(), 0.02)
        .map_err(|e| Error::bad_input(path, e.to_string()))
}
