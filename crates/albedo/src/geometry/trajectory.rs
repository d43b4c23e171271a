//! Where an airborne sensor was, from the points themselves. LAS stores no
//! trajectory, but the returns of one pulse lie on one line through the
//! sensor (Gatziolis & McGaughey 2019; Roussel et al. 2020, lidR's
//! `track_sensor`): per flight line and per short window of GPS time, the
//! point closest to the lines of that window's multi-return pulses is the
//! sensor's position then. A low-order polynomial in time through those
//! positions (weighted by their pulse counts) gives the position at any
//! point's time; each point's ray then starts there.

use super::scan_angle_track::{angle_line, tracks_from_scan_angles};
use crate::cloud::{PointCloud, SensorOrigin};
use nalgebra::{Matrix3, Vector3};

#[derive(Clone, Debug)]
pub struct TrajectoryOptions {
    /// Width of the time windows (s).
    pub window_s: f64,
    /// Pulses a window needs to give a position.
    pub min_pulses: usize,
    /// First and last return at least this far apart (m): nearer ones give
    /// no usable direction.
    pub min_separation_m: f64,
    /// Spacing of the trajectory's samples that points take as origin (s).
    pub sample_s: f64,
}

impl Default for TrajectoryOptions {
    fn default() -> Self {
        TrajectoryOptions {
            window_s: 0.5,
            min_pulses: 8,
            min_separation_m: 1.0,
            sample_s: 0.02,
        }
    }
}

/// One flight line's reconstructed track.
#[derive(Clone, Debug)]
pub struct Track {
    /// The line's id (point_source_id, or 0).
    pub line: i64,
    /// (time, position) samples at `sample_s`.
    pub samples: Vec<(f64, [f64; 3])>,
    /// Pulses with two or more returns used (0: the track came from the
    /// points' scan angles).
    pub pulses: usize,
    /// From pulses: the median distance of their lines from the track;
    /// from scan angles: the RMS misfit of the across-track offsets (in
    /// the file's units).
    pub residual_m: f64,
    /// Median |the ray's angle from nadir − |scan angle|| over the line's
    /// points (degrees; NaN without scan angles): how well the track
    /// agrees with the angles the scanner recorded.
    pub agreement_deg: f64,
    /// A track from multi-return pulses set aside because this one agrees
    /// better with the scan angles: its pulses and agreement.
    pub set_aside: Option<(usize, f64)>,
}

/// Why no trajectory could be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error("no {0} field: the trajectory needs gps_time, return_number and number_of_returns")]
    MissingField(&'static str),
    #[error("too few pulses with several returns (at most {0} in a flight line, {1} needed per {2} s window)")]
    TooFewPulses(usize, usize, f64),
}

/// A pulse with several returns: its time, first return and unit
/// direction from the last return towards the first (towards the sensor).
struct Pulse {
    time: f64,
    first: Vector3<f64>,
    up: Vector3<f64>,
}

fn field_values(cloud: &PointCloud, name: &'static str) -> Result<Vec<f64>, TrajectoryError> {
    let f = cloud
        .field(name)
        .ok_or(TrajectoryError::MissingField(name))?;
    Ok((0..f.data.len()).map(|i| f.data.get_f64(i)).collect())
}

/// The pulses of one flight line (`members`: its point indices).
fn pulses_of(
    cloud: &PointCloud,
    members: &[usize],
    (time, ret, count): (&[f64], &[f64], &[f64]),
    options: &TrajectoryOptions,
) -> Vec<Pulse> {
    let mut multi: Vec<usize> = members
        .iter()
        .copied()
        .filter(|&i| count[i] >= 2.0 && cloud.is_finite(i) && time[i].is_finite())
        .collect();
    multi.sort_by(|&a, &b| time[a].total_cmp(&time[b]).then(ret[a].total_cmp(&ret[b])));
    let p = |i: usize| Vector3::new(cloud.x[i], cloud.y[i], cloud.z[i]);
    multi
        .chunk_by(|&a, &b| time[a] == time[b])
        .filter_map(|pulse| {
            let (&f, &l) = (pulse.first()?, pulse.last()?);
            let d = p(f) - p(l);
            let len = d.norm();
            (len >= options.min_separation_m).then(|| Pulse {
                time: time[f],
                first: p(f),
                up: d / len,
            })
        })
        .collect()
}

/// The point closest (in least squares) to the pulses' lines, and how many.
fn nearest_to_lines(pulses: &[Pulse]) -> Option<Vector3<f64>> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for q in pulses {
        let m = Matrix3::identity() - q.up * q.up.transpose();
        a += m;
        b += m * q.first;
    }
    let s = a.try_inverse()? * b;
    s.iter().all(|v| v.is_finite()).then_some(s)
}

/// Weighted least-squares polynomial of `degree` through (t, v, w).
pub(crate) fn polynomial(points: &[(f64, f64, f64)], degree: usize) -> Option<Vec<f64>> {
    let n = degree + 1;
    let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut b = nalgebra::DVector::<f64>::zeros(n);
    for &(t, v, w) in points {
        let powers: Vec<f64> = (0..n).map(|k| t.powi(k as i32)).collect();
        for r in 0..n {
            b[r] += w * powers[r] * v;
            for c in 0..n {
                a[(r, c)] += w * powers[r] * powers[c];
            }
        }
    }
    a.lu().solve(&b).map(|c| c.iter().copied().collect())
}

pub(crate) fn evaluate(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * t + k)
}

/// One flight line's track from its pulses: a position per window, then
/// a polynomial in time (quadratic, linear with few windows) per axis.
fn track_of(line: i64, pulses: &[Pulse], options: &TrajectoryOptions) -> Option<Track> {
    let t0 = pulses.first()?.time;
    let windows: Vec<(f64, Vector3<f64>, usize)> = pulses
        .chunk_by(|a, b| {
            ((a.time - t0) / options.window_s).floor() == ((b.time - t0) / options.window_s).floor()
        })
        .filter(|w| w.len() >= options.min_pulses)
        .filter_map(|w| {
            let mean_t = w.iter().map(|q| q.time).sum::<f64>() / w.len() as f64;
            // The sensor is above the first returns, not below them.
            nearest_to_lines(w)
                .filter(|s| w.iter().all(|q| (s - q.first).dot(&q.up) > 0.0))
                .map(|s| (mean_t - t0, s, w.len()))
        })
        .collect();
    if windows.is_empty() {
        return None;
    }
    let degree = match windows.len() {
        1 => 0,
        2..=4 => 1,
        _ => 2,
    };
    let axis = |k: usize| {
        let pts: Vec<(f64, f64, f64)> = windows.iter().map(|w| (w.0, w.1[k], w.2 as f64)).collect();
        polynomial(&pts, degree)
    };
    let coef = [axis(0)?, axis(1)?, axis(2)?];
    let at = |t: f64| [0, 1, 2].map(|k| evaluate(&coef[k], t - t0));
    let t1 = pulses.last()?.time;
    let steps = (((t1 - t0) / options.sample_s).ceil() as usize).min(1_000_000);
    let samples: Vec<(f64, [f64; 3])> = (0..=steps)
        .map(|k| {
            let t = t0 + k as f64 * options.sample_s;
            (t, at(t))
        })
        .collect();
    let mut dist: Vec<f64> = pulses
        .iter()
        .map(|q| {
            let s = Vector3::from(at(q.time));
            let v = s - q.first;
            (v - q.up * v.dot(&q.up)).norm()
        })
        .collect();
    let mid = dist.len() / 2;
    let residual_m = *dist.select_nth_unstable_by(mid, f64::total_cmp).1;
    Some(Track {
        line,
        samples,
        pulses: pulses.len(),
        residual_m,
        agreement_deg: f64::NAN,
        set_aside: None,
    })
}

/// The tracks of every flight line (by `point_source_id`, else one), and
/// each point's origin as the track sample nearest its time (the points of
/// a line without a track keep no origin: NaN range).
pub fn reconstruct(
    cloud: &PointCloud,
    options: &TrajectoryOptions,
) -> Result<(Vec<Track>, SensorOrigin), TrajectoryError> {
    let time = field_values(cloud, "gps_time")?;
    let ret = field_values(cloud, "return_number")?;
    let count = field_values(cloud, "number_of_returns")?;
    let line = lines_of(cloud, &time);
    let angle = cloud.field("scan_angle").map(|f| {
        (0..f.data.len())
            .map(|i| f.data.get_f64(i))
            .collect::<Vec<f64>>()
    });
    let mut by_line: Vec<usize> = (0..cloud.len()).collect();
    by_line.sort_by_key(|&i| line[i]);
    let lines: Vec<&[usize]> = by_line.chunk_by(|&a, &b| line[a] == line[b]).collect();
    let (mut from_pulses, mut most, mut by_angle) = (Vec::new(), 0, Vec::new());
    for members in &lines {
        let Some(&id) = members.first().map(|&i| &line[i]) else {
            continue;
        };
        let pulses = pulses_of(cloud, members, (&time, &ret, &count), options);
        most = most.max(pulses.len());
        from_pulses.extend(track_of(id, &pulses, options));
        by_angle.extend(
            angle
                .as_deref()
                .and_then(|a| angle_line(cloud, members, (&time, a), id)),
        );
    }
    let from_angles = match angle.as_deref() {
        Some(a) => tracks_from_scan_angles(&by_angle, cloud, (&time, a), options),
        None => Vec::new(),
    };
    let tracks = best_of(
        (from_pulses, from_angles),
        (&lines, &line),
        cloud,
        (&time, angle.as_deref()),
    );
    if tracks.is_empty() {
        return Err(TrajectoryError::TooFewPulses(
            most,
            options.min_pulses,
            options.window_s,
        ));
    }
    let origin = origins_of(&tracks, (&time, &line), options.sample_s);
    Ok((tracks, origin))
}

/// Per line, the track from pulses or the one from scan angles: the one
/// whose rays agree better with the scan angles the scanner recorded
/// (pulses when there are no scan angles).
fn best_of(
    (from_pulses, from_angles): (Vec<Track>, Vec<Track>),
    (lines, line): (&[&[usize]], &[i64]),
    cloud: &PointCloud,
    (time, angle): (&[f64], Option<&[f64]>),
) -> Vec<Track> {
    let members_of = |id: i64| {
        lines
            .iter()
            .copied()
            .find(|m| m.first().is_some_and(|&i| line.get(i) == Some(&id)))
    };
    let agreement = |t: &Track| match (angle, members_of(t.line)) {
        (Some(a), Some(m)) => scan_angle_agreement(t, cloud, m, (time, a)),
        _ => f64::NAN,
    };
    let mut from_angles: Vec<Track> = from_angles
        .into_iter()
        .map(|mut t| {
            t.agreement_deg = agreement(&t);
            t
        })
        .collect();
    let mut tracks = Vec::new();
    for mut p in from_pulses {
        p.agreement_deg = agreement(&p);
        match from_angles.iter().position(|a| a.line == p.line) {
            Some(k) if from_angles[k].agreement_deg < p.agreement_deg => {
                let mut a = from_angles.remove(k);
                a.set_aside = Some((p.pulses, p.agreement_deg));
                tracks.push(a);
            }
            Some(k) => {
                from_angles.remove(k);
                tracks.push(p);
            }
            None => tracks.push(p),
        }
    }
    tracks.extend(from_angles);
    tracks.sort_by_key(|t| t.line);
    tracks
}

/// A pause in GPS time longer than this (s) ends a flight line: the
/// aircraft turns between lines for a minute or more.
pub const LINE_GAP_S: f64 = 10.0;

/// Each point's flight line: its `point_source_id` (0 without one), and
/// within it the run of GPS time it falls in, runs split at pauses over
/// [`LINE_GAP_S`] (files that give every point one id, or none). A line
/// of one run keeps its id; the runs of an id split in several are
/// numbered `id × 1000 + run`. Points without a time are in line -1.
pub fn lines_of(cloud: &PointCloud, time: &[f64]) -> Vec<i64> {
    let id: Vec<i64> = match cloud.field("point_source_id") {
        Some(f) => (0..f.data.len())
            .map(|i| f.data.get_f64(i) as i64)
            .collect(),
        None => vec![0; time.len()],
    };
    let mut order: Vec<usize> = (0..time.len())
        .filter(|&i| time[i].is_finite() && i < id.len())
        .collect();
    order.sort_by(|&a, &b| id[a].cmp(&id[b]).then(time[a].total_cmp(&time[b])));
    let mut line = vec![-1i64; time.len()];
    for group in order.chunk_by(|&a, &b| id[a] == id[b]) {
        let runs = 1 + group
            .windows(2)
            .filter(|w| time[w[1]] - time[w[0]] > LINE_GAP_S)
            .count() as i64;
        let mut run = 0i64;
        for (k, &i) in group.iter().enumerate() {
            if k > 0 && time[i] - time[group[k - 1]] > LINE_GAP_S {
                run += 1;
            }
            line[i] = if runs == 1 { id[i] } else { id[i] * 1000 + run };
        }
    }
    line
}

/// Median |the ray's angle from nadir − |scan angle|| over up to 4,000 of
/// the line's points (degrees).
fn scan_angle_agreement(
    track: &Track,
    cloud: &PointCloud,
    members: &[usize],
    (time, angle): (&[f64], &[f64]),
) -> f64 {
    let (Some(first), Some(last)) = (track.samples.first(), track.samples.last()) else {
        return f64::NAN;
    };
    let step = if track.samples.len() > 1 {
        (last.0 - first.0) / (track.samples.len() - 1) as f64
    } else {
        1.0
    };
    let stride = (members.len() / 4000).max(1);
    let mut d: Vec<f64> = members
        .iter()
        .step_by(stride)
        .filter_map(|&i| {
            let (t, a) = (*time.get(i)?, *angle.get(i)?);
            let k = ((t - first.0) / step).round();
            let k = if k.is_finite() {
                k.clamp(0.0, (track.samples.len() - 1) as f64)
            } else {
                0.0
            };
            let s = track.samples.get(k as usize)?.1;
            let v = [s[0] - cloud.x[i], s[1] - cloud.y[i], s[2] - cloud.z[i]];
            let r = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let off_nadir = (v[2] / r).clamp(-1.0, 1.0).acos().to_degrees();
            let e = (off_nadir - a.abs()).abs();
            e.is_finite().then_some(e)
        })
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    let mid = d.len() / 2;
    *d.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// Each point's origin: its line's track sample nearest in time.
fn origins_of(tracks: &[Track], (time, line): (&[f64], &[i64]), step: f64) -> SensorOrigin {
    let mut origins = vec![[f64::NAN; 3]];
    let mut first = Vec::with_capacity(tracks.len());
    for t in tracks {
        first.push((
            t.line,
            origins.len(),
            t.samples.first().map_or(0.0, |s| s.0),
            t.samples.len(),
        ));
        origins.extend(t.samples.iter().map(|s| s.1));
    }
    let scan = time
        .iter()
        .zip(line)
        .map(|(&t, l)| {
            first
                .iter()
                .find(|f| f.0 == *l)
                .filter(|_| t.is_finite())
                .map_or(0, |&(_, start, t0, n)| {
                    let k = ((t - t0) / step).round().clamp(0.0, (n.max(1) - 1) as f64) as usize;
                    (start + k) as u32
                })
        })
        .collect();
    SensorOrigin::PerScan { origins, scan }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::FieldData;

    /// A level flight along +y at 60 m/s, 1000 m up, scanning ±20° across
    /// track at 100 lines/s; flat ground, and every 7th pulse also returns
    /// from a canopy 15 m up (two returns).
    fn flight(with_canopy: bool) -> (PointCloud, Vec<[f64; 3]>) {
        let mut c = PointCloud::default();
        let (mut t, mut ret, mut count, mut angle, mut sensor) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut k = 0usize;
        for line in 0..300 {
            for step in 0..41 {
                let time = line as f64 * 0.01 + step as f64 * 1e-4;
                let s = [5.0, 60.0 * time, 1000.0];
                let a = -20.0 + step as f64;
                let ground = [s[0] + 1000.0 * a.to_radians().tan(), s[1], 0.0];
                let two = with_canopy && k.is_multiple_of(7);
                k += 1;
                if two {
                    let h = 985.0;
                    c.x.push(s[0] + h * a.to_radians().tan());
                    c.y.push(s[1]);
                    c.z.push(15.0);
                    for (v, x) in [
                        (&mut t, time),
                        (&mut ret, 1.0),
                        (&mut count, 2.0),
                        (&mut angle, a),
                    ] {
                        v.push(x);
                    }
                    sensor.push(s);
                }
                c.x.push(ground[0]);
                c.y.push(ground[1]);
                c.z.push(0.0);
                let (r, n) = if two { (2.0, 2.0) } else { (1.0, 1.0) };
                for (v, x) in [
                    (&mut t, time),
                    (&mut ret, r),
                    (&mut count, n),
                    (&mut angle, a),
                ] {
                    v.push(x);
                }
                sensor.push(s);
            }
        }
        c.set_field("gps_time", FieldData::F64(t));
        c.set_field("return_number", FieldData::F64(ret));
        c.set_field("number_of_returns", FieldData::F64(count));
        c.set_field("scan_angle", FieldData::F64(angle));
        (c, sensor)
    }

    fn worst_error(origin: &SensorOrigin, truth: &[[f64; 3]]) -> f64 {
        truth
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let o = origin.of_point(i).unwrap();
                (0..3).map(|k| (o[k] - s[k]).powi(2)).sum::<f64>().sqrt()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn multi_return_pulses_find_the_sensor() {
        let (c, truth) = flight(true);
        let (tracks, origin) = reconstruct(&c, &TrajectoryOptions::default()).unwrap();
        assert_eq!(tracks.len(), 1);
        assert!(tracks[0].pulses > 1000, "{}", tracks[0].pulses);
        let e = worst_error(&origin, &truth);
        assert!(e < 2.0, "worst position error {e} m");
    }

    #[test]
    fn scan_angles_find_the_sensor_without_multiple_returns() {
        let (c, truth) = flight(false);
        let (tracks, origin) = reconstruct(&c, &TrajectoryOptions::default()).unwrap();
        assert_eq!(tracks[0].pulses, 0);
        let e = worst_error(&origin, &truth);
        assert!(e < 2.0, "worst position error {e} m");
    }

    #[test]
    fn without_times_or_returns_it_says_what_is_missing() {
        let mut c = PointCloud::default();
        c.x.push(0.0);
        c.y.push(0.0);
        c.z.push(0.0);
        assert_eq!(
            reconstruct(&c, &TrajectoryOptions::default()).unwrap_err(),
            TrajectoryError::MissingField("gps_time")
        );
        c.set_field("gps_time", FieldData::F64(vec![0.0]));
        c.set_field("return_number", FieldData::F64(vec![1.0]));
        c.set_field("number_of_returns", FieldData::F64(vec![1.0]));
        assert!(matches!(
            reconstruct(&c, &TrajectoryOptions::default()),
            Err(TrajectoryError::TooFewPulses(..))
        ));
    }

    #[test]
    fn without_point_source_ids_pauses_in_time_split_the_lines() {
        let mut c = PointCloud {
            x: vec![0.0; 6],
            y: vec![0.0; 6],
            z: vec![0.0; 6],
            ..Default::default()
        };
        let t = vec![100.0, 101.0, 160.0, 161.5, f64::NAN, 102.0];
        c.set_field("gps_time", FieldData::F64(t.clone()));
        assert_eq!(lines_of(&c, &t), vec![0, 0, 1, 1, -1, 0]);
        c.set_field("point_source_id", FieldData::U16(vec![7, 7, 7, 7, 7, 8]));
        assert_eq!(lines_of(&c, &t), vec![7000, 7000, 7001, 7001, -1, 8]);
    }
}
