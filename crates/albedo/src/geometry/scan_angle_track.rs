//! Flight lines' tracks from their points' scan angles, where they have too
//! few multi-return pulses. Each line is taken as straight and level, flown
//! at constant speed (what a survey's flight lines are): the ground
//! position moves linearly with time along the track, `a + v t`, and a
//! point's offset `e` across the track and its height `z` satisfy
//! `e + z tan α = b + H tan α` (α its angle from nadir, `b` the line's
//! offset, `H` its height): a linear fit.
//!
//! A line that covers a sliver of its swath (a few degrees of scan angle)
//! cannot separate `H` from `b`; but a survey's lines are flown at one
//! height, so the lines are also fitted together (one `H`, an offset per
//! line), and that fit is kept when it explains the points about as well.

use super::trajectory::{evaluate, polynomial, Track, TrajectoryOptions};
use crate::cloud::PointCloud;

/// One flight line's ground track in time and its points.
pub(crate) struct AngleLine {
    line: i64,
    pts: Vec<usize>,
    t0: f64,
    t1: f64,
    cx: Vec<f64>,
    cy: Vec<f64>,
    across: (f64, f64),
    z_top: f64,
}

/// The joint fit is kept while its RMS misfit is at most this many times
/// the lines' own fits'.
const JOINT_TOLERANCE: f64 = 1.5;

/// A line's ground track (None with under 50 usable points or no motion).
pub(crate) fn angle_line(
    cloud: &PointCloud,
    members: &[usize],
    (time, angle): (&[f64], &[f64]),
    line: i64,
) -> Option<AngleLine> {
    let pts: Vec<usize> = members
        .iter()
        .copied()
        .filter(|&i| cloud.is_finite(i) && time[i].is_finite() && angle[i].is_finite())
        .collect();
    if pts.len() < 50 {
        return None;
    }
    let t0 = pts.iter().map(|&i| time[i]).fold(f64::INFINITY, f64::min);
    let t1 = pts
        .iter()
        .map(|&i| time[i])
        .fold(f64::NEG_INFINITY, f64::max);
    let fit = |v: &dyn Fn(usize) -> f64| {
        let rows: Vec<(f64, f64, f64)> = pts.iter().map(|&i| (time[i] - t0, v(i), 1.0)).collect();
        polynomial(&rows, 1)
    };
    let (cx, cy) = (fit(&|i| cloud.x[i])?, fit(&|i| cloud.y[i])?);
    let speed = cx[1].hypot(cy[1]);
    if speed.is_nan() || speed <= 1e-6 {
        return None;
    }
    let z_top = pts
        .iter()
        .map(|&i| cloud.z[i])
        .fold(f64::NEG_INFINITY, f64::max);
    Some(AngleLine {
        line,
        t0,
        t1,
        across: (-cy[1] / speed, cx[1] / speed),
        cx,
        cy,
        pts,
        z_top,
    })
}

/// `(tan α, e + z tan α)` of each point of the line, under `sign`.
fn rows(
    l: &AngleLine,
    cloud: &PointCloud,
    (time, angle): (&[f64], &[f64]),
    sign: f64,
) -> Vec<(f64, f64)> {
    l.pts
        .iter()
        .map(|&i| {
            let tan = (sign * angle[i]).to_radians().tan();
            let dt = time[i] - l.t0;
            let e = (cloud.x[i] - evaluate(&l.cx, dt)) * l.across.0
                + (cloud.y[i] - evaluate(&l.cy, dt)) * l.across.1;
            (tan, e + cloud.z[i] * tan)
        })
        .collect()
}

/// A fit: each line's offset `b`, the lines' heights `H`, and the RMS
/// misfit over all their points.
struct Fit {
    b: Vec<f64>,
    h: Vec<f64>,
    rms: f64,
}

/// Least squares of `b_l + H_l tan α` per line (`joint`: one H for all).
fn fit(rows: &[Vec<(f64, f64)>], joint: bool) -> Option<Fit> {
    let lines = rows.len();
    let n = if joint { lines + 1 } else { 2 * lines };
    let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut y = nalgebra::DVector::<f64>::zeros(n);
    for (l, r) in rows.iter().enumerate() {
        let (ib, ih) = if joint {
            (l, lines)
        } else {
            (2 * l, 2 * l + 1)
        };
        for &(tan, v) in r {
            for (p, wp) in [(ib, 1.0), (ih, tan)] {
                y[p] += wp * v;
                for (q, wq) in [(ib, 1.0), (ih, tan)] {
                    a[(p, q)] += wp * wq;
                }
            }
        }
    }
    let c = a.lu().solve(&y)?;
    let (b, h): (Vec<f64>, Vec<f64>) = (0..lines)
        .map(|l| {
            if joint {
                (c[l], c[lines])
            } else {
                (c[2 * l], c[2 * l + 1])
            }
        })
        .unzip();
    let (mut sum, mut count) = (0.0, 0usize);
    for (l, r) in rows.iter().enumerate() {
        for &(tan, v) in r {
            sum += (v - b[l] - h[l] * tan).powi(2);
            count += 1;
        }
    }
    Some(Fit {
        b,
        h,
        rms: (sum / count.max(1) as f64).sqrt(),
    })
}

/// The fit under the better of the two sign conventions of the scan
/// angle (one for the whole file) whose tracks all lie above their points.
fn best_fit(
    lines: &[AngleLine],
    cloud: &PointCloud,
    ta: (&[f64], &[f64]),
    joint: bool,
) -> Option<Fit> {
    [1.0f64, -1.0]
        .into_iter()
        .filter_map(|sign| {
            let r: Vec<Vec<(f64, f64)>> = lines.iter().map(|l| rows(l, cloud, ta, sign)).collect();
            fit(&r, joint).filter(|f| f.h.iter().zip(lines).all(|(h, l)| *h > l.z_top))
        })
        .min_by(|a, b| a.rms.total_cmp(&b.rms))
}

/// Per line, the better sign and its own fit (lines fitted one by one).
fn fits_one_by_one(
    lines: &[AngleLine],
    cloud: &PointCloud,
    ta: (&[f64], &[f64]),
) -> Vec<Option<Fit>> {
    lines
        .iter()
        .map(|l| best_fit(std::slice::from_ref(l), cloud, ta, false))
        .collect()
}

/// The tracks of `lines` from their scan angles: fitted together (one
/// height) where that explains the points within [`JOINT_TOLERANCE`] of
/// the lines' own fits, else each on its own.
pub(crate) fn tracks_from_scan_angles(
    lines: &[AngleLine],
    cloud: &PointCloud,
    ta: (&[f64], &[f64]),
    options: &TrajectoryOptions,
) -> Vec<Track> {
    let own = fits_one_by_one(lines, cloud, ta);
    let own_rms = {
        let (mut sum, mut n) = (0.0, 0usize);
        for (f, l) in own.iter().zip(lines) {
            if let Some(f) = f {
                sum += f.rms * f.rms * l.pts.len() as f64;
                n += l.pts.len();
            }
        }
        (sum / n.max(1) as f64).sqrt()
    };
    if lines.len() >= 2 {
        if let Some(j) = best_fit(lines, cloud, ta, true) {
            if j.rms <= JOINT_TOLERANCE * own_rms {
                return lines
                    .iter()
                    .enumerate()
                    .map(|(k, l)| track(l, (j.b[k], j.h[k]), j.rms, options))
                    .collect();
            }
        }
    }
    lines
        .iter()
        .zip(own)
        .filter_map(|(l, f)| {
            let f = f?;
            Some(track(l, (f.b[0], f.h[0]), f.rms, options))
        })
        .collect()
}

fn track(l: &AngleLine, (b, h): (f64, f64), rms: f64, options: &TrajectoryOptions) -> Track {
    let at = |t: f64| {
        let dt = t - l.t0;
        [
            evaluate(&l.cx, dt) + b * l.across.0,
            evaluate(&l.cy, dt) + b * l.across.1,
            h,
        ]
    };
    let steps = (((l.t1 - l.t0) / options.sample_s).ceil() as usize).min(1_000_000);
    Track {
        line: l.line,
        samples: (0..=steps)
            .map(|k| {
                let t = l.t0 + k as f64 * options.sample_s;
                (t, at(t))
            })
            .collect(),
        pulses: 0,
        residual_m: rms,
        agreement_deg: f64::NAN,
        set_aside: None,
    }
}
