//! A trajectory the user gives (a converted SBET, or one albedo wrote with
//! `--write-trajectory`): positions at times, optionally per flight line.
//! Each point's ray then starts at the position at its GPS time,
//! interpolated linearly between the given samples.

use super::trajectory::Track;
use crate::cloud::{PointCloud, SensorOrigin};

/// How far outside the trajectory's time span a point may lie and still
/// take its nearest end (s): beyond it the point gets no origin.
pub const END_TOLERANCE_S: f64 = 1.0;

/// Why a given trajectory cannot serve a cloud.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GivenTrajectoryError {
    #[error("the cloud has no gps_time: a trajectory gives positions at times")]
    NoTime,
    #[error("the trajectory has no samples with a finite time and position")]
    Empty,
    #[error("the trajectory spans gps_time {t0:.3}–{t1:.3} but the points' gps_time is {p0:.3}–{p1:.3}: no point lies within it (another time base? GPS week seconds vs adjusted standard GPS time differ by about 1e9 s)")]
    NoOverlap { t0: f64, t1: f64, p0: f64, p1: f64 },
}

/// The given samples as tracks, one per line (`line` None: one track,
/// line 0, that serves every point), each sorted by time, resampled every
/// `step` seconds between its first and last sample.
pub fn tracks_from_samples(
    time: &[f64],
    xyz: [&[f64]; 3],
    line: Option<&[f64]>,
    step: f64,
) -> Result<Vec<Track>, GivenTrajectoryError> {
    let mut by_line: std::collections::BTreeMap<i64, Vec<(f64, [f64; 3])>> = Default::default();
    for (i, &t) in time.iter().enumerate() {
        let p = [xyz[0].get(i), xyz[1].get(i), xyz[2].get(i)];
        let [Some(&x), Some(&y), Some(&z)] = p else {
            continue;
        };
        if !(t.is_finite() && x.is_finite() && y.is_finite() && z.is_finite()) {
            continue;
        }
        let l = line.and_then(|l| l.get(i)).map_or(0, |&v| v as i64);
        by_line.entry(l).or_default().push((t, [x, y, z]));
    }
    if by_line.is_empty() {
        return Err(GivenTrajectoryError::Empty);
    }
    Ok(by_line
        .into_iter()
        .map(|(l, mut s)| {
            s.sort_by(|a, b| a.0.total_cmp(&b.0));
            Track {
                line: l,
                samples: resampled(&s, step),
                pulses: 0,
                residual_m: f64::NAN,
                agreement_deg: f64::NAN,
                set_aside: None,
            }
        })
        .collect())
}

/// Linear interpolation of sorted samples every `step` seconds.
fn resampled(s: &[(f64, [f64; 3])], step: f64) -> Vec<(f64, [f64; 3])> {
    let (Some(first), Some(last)) = (s.first(), s.last()) else {
        return Vec::new();
    };
    let steps = (((last.0 - first.0) / step).ceil() as usize).min(10_000_000);
    let mut j = 0;
    (0..=steps)
        .map(|k| {
            let t = (first.0 + k as f64 * step).min(last.0);
            while j + 2 < s.len() && s[j + 1].0 < t {
                j += 1;
            }
            let (a, b) = (s[j], s[(j + 1).min(s.len() - 1)]);
            let w = if b.0 > a.0 {
                ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (t, std::array::from_fn(|c| a.1[c] + w * (b.1[c] - a.1[c])))
        })
        .collect()
}

/// Each point's origin from `tracks`: its line's track (the tracks'
/// lines against `point_source_id`; a single line-0 track serves every
/// point) at its GPS time. Points outside their track's span by more than
/// [`END_TOLERANCE_S`] get none; how many is returned.
pub fn origins_from_tracks(
    cloud: &PointCloud,
    tracks: &[Track],
) -> Result<(SensorOrigin, usize), GivenTrajectoryError> {
    let time = values(cloud, "gps_time").ok_or(GivenTrajectoryError::NoTime)?;
    // Lines are matched as reconstruction numbers them (point_source_id,
    // split at pauses in time); without point_source_id (or with one
    // line-0 track) a point takes the track whose time span holds it.
    let single = tracks.len() == 1 && tracks.first().is_some_and(|t| t.line == 0);
    let line: Option<Vec<i64>> = cloud
        .field("point_source_id")
        .filter(|_| !single)
        .map(|_| super::trajectory::lines_of(cloud, &time));
    let mut origins = vec![[f64::NAN; 3]];
    let mut spans = Vec::with_capacity(tracks.len());
    for t in tracks {
        let (Some(a), Some(b)) = (t.samples.first(), t.samples.last()) else {
            continue;
        };
        spans.push((t.line, origins.len(), a.0, b.0, t.samples.len()));
        origins.extend(t.samples.iter().map(|s| s.1));
    }
    let step = tracks
        .iter()
        .find_map(|t| {
            t.samples
                .get(1)
                .zip(t.samples.first())
                .map(|(b, a)| b.0 - a.0)
        })
        .filter(|s| *s > 0.0)
        .unwrap_or(1.0);
    let mut outside = 0;
    let within = |t: f64, s: &(i64, usize, f64, f64, usize)| {
        t.is_finite() && t >= s.2 - END_TOLERANCE_S && t <= s.3 + END_TOLERANCE_S
    };
    let scan: Vec<u32> = time
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let span = match &line {
                Some(l) => spans
                    .iter()
                    .find(|s| l.get(i) == Some(&s.0))
                    .filter(|s| within(t, s)),
                None => spans.iter().find(|s| within(t, s)),
            };
            match span {
                Some(&(_, start, t0, _, n)) => {
                    let k = ((t - t0) / step).round().clamp(0.0, (n.max(1) - 1) as f64);
                    (start + k as usize) as u32
                }
                None => {
                    outside += 1;
                    0
                }
            }
        })
        .collect();
    if outside == cloud.len() && !cloud.is_empty() {
        let finite = |v: &[f64]| {
            v.iter()
                .filter(|x| x.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, &x| {
                    (a.0.min(x), a.1.max(x))
                })
        };
        let (p0, p1) = finite(&time);
        let t0 = spans.iter().map(|s| s.2).fold(f64::INFINITY, f64::min);
        let t1 = spans.iter().map(|s| s.3).fold(f64::NEG_INFINITY, f64::max);
        return Err(GivenTrajectoryError::NoOverlap { t0, t1, p0, p1 });
    }
    Ok((SensorOrigin::PerScan { origins, scan }, outside))
}

fn values(cloud: &PointCloud, name: &str) -> Option<Vec<f64>> {
    let f = cloud.field(name)?;
    Some((0..f.data.len()).map(|i| f.data.get_f64(i)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::FieldData;

    fn cloud(times: Vec<f64>, lines: Vec<u16>) -> PointCloud {
        let n = times.len();
        let mut c = PointCloud {
            x: vec![0.0; n],
            y: vec![0.0; n],
            z: vec![0.0; n],
            ..Default::default()
        };
        c.set_field("gps_time", FieldData::F64(times));
        c.set_field("point_source_id", FieldData::U16(lines));
        c
    }

    #[test]
    fn positions_are_interpolated_between_sparse_samples() {
        // 1 Hz samples of a flight along +x at 50 m/s, 1000 m up.
        let time = [10.0, 11.0, 12.0];
        let xs = [0.0, 50.0, 100.0];
        let tracks =
            tracks_from_samples(&time, [&xs, &[0.0; 3], &[1000.0; 3]], None, 0.02).unwrap();
        let c = cloud(vec![10.5, 11.25, 12.5, 40.0], vec![3, 4, 3, 3]);
        let (origin, outside) = origins_from_tracks(&c, &tracks).unwrap();
        assert_eq!(outside, 1, "40 s lies outside 10–12 s ± 1 s");
        let x = |i| origin.of_point(i).unwrap()[0];
        // Points take the nearest 0.02 s sample: within 0.01 s × 50 m/s.
        assert!((x(0) - 25.0).abs() < 1e-9 && (x(1) - 62.5).abs() <= 0.5 + 1e-9);
        assert!((x(2) - 100.0).abs() < 1e-9, "within the tolerance: the end");
        assert!(x(3).is_nan());
    }

    #[test]
    fn lines_pick_their_own_track_and_a_wrong_time_base_is_named() {
        let time = [0.0, 1.0, 0.0, 1.0];
        let xs = [0.0, 10.0, 500.0, 510.0];
        let line = [1.0, 1.0, 2.0, 2.0];
        let tracks =
            tracks_from_samples(&time, [&xs, &[0.0; 4], &[900.0; 4]], Some(&line), 0.5).unwrap();
        assert_eq!(tracks.len(), 2);
        let c = cloud(vec![0.5, 0.5], vec![2, 1]);
        let (origin, _) = origins_from_tracks(&c, &tracks).unwrap();
        assert_eq!(origin.of_point(0).unwrap()[0], 505.0);
        assert_eq!(origin.of_point(1).unwrap()[0], 5.0);
        let late = cloud(vec![1.0e9, 1.0e9 + 1.0], vec![1, 2]);
        let e = origins_from_tracks(&late, &tracks).unwrap_err().to_string();
        assert!(e.contains("another time base"), "{e}");
        let none = cloud(vec![], vec![]);
        let mut bare = none.clone();
        bare.fields.clear();
        assert_eq!(
            origins_from_tracks(&bare, &tracks).unwrap_err(),
            GivenTrajectoryError::NoTime
        );
        assert_eq!(
            tracks_from_samples(&[f64::NAN], [&[0.0], &[0.0], &[0.0]], None, 0.1).unwrap_err(),
            GivenTrajectoryError::Empty
        );
    }

    #[test]
    fn without_point_source_ids_a_point_takes_the_track_that_spans_its_time() {
        let time = [0.0, 1.0, 100.0, 101.0];
        let xs = [0.0, 10.0, 500.0, 510.0];
        let line = [0.0, 0.0, 1.0, 1.0];
        let tracks =
            tracks_from_samples(&time, [&xs, &[0.0; 4], &[900.0; 4]], Some(&line), 0.5).unwrap();
        let mut c = cloud(vec![100.5, 0.5], vec![0, 0]);
        c.fields.retain(|f| f.name != "point_source_id");
        let (origin, outside) = origins_from_tracks(&c, &tracks).unwrap();
        assert_eq!(outside, 0);
        assert_eq!(origin.of_point(0).unwrap()[0], 505.0);
        assert_eq!(origin.of_point(1).unwrap()[0], 5.0);
    }
}
