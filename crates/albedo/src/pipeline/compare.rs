//! The compare job: do two scans of the same surfaces agree? Each point of
//! one cloud is matched to the surface of another, and the agreement of a
//! field (k_d) is reported beside raw intensity's (and a smoothed-intensity
//! control's), per pair, and per label or segment of the first.

use super::inputs::{field_f32, read_cloud, values_of};
use super::Log;
use crate::cloud::{names, PointCloud};
use crate::error::{Error, Result};
use crate::eval::compare::{agreement, match_surfaces, Agreement, MatchOptions, Matches};
use crate::io::ReadOptions;
use serde::Serialize;
use std::path::PathBuf;

#[derive(Clone, Debug)]
pub struct CompareJob {
    /// Two or more clouds (one with `by`).
    pub inputs: Vec<PathBuf>,
    pub read: ReadOptions,
    /// The field compared (`kd`).
    pub field: String,
    /// Compare the groups of this field inside each input (flight lines:
    /// `point_source_id`) instead of the inputs with each other.
    pub by: Option<String>,
    /// Break each pair down by this field of the first cloud (default:
    /// `label`, else `segment`, when present).
    pub group: Option<String>,
    pub matching: MatchOptions,
    /// Also compare raw intensity averaged over this many neighbours.
    pub control: Option<usize>,
    /// A Bland–Altman plot of every pair's matches.
    pub plot: Option<PathBuf>,
}

/// One group's agreement.
#[derive(Debug, Serialize)]
pub struct GroupAgreement {
    pub group: i64,
    pub field: Agreement,
    pub intensity: Agreement,
}

/// One pair's agreement (the CLI's `--json`: `pairs[]`).
#[derive(Debug, Serialize)]
pub struct PairReport {
    pub a: String,
    pub b: String,
    /// Points of A with a match on B's surface.
    pub matched: usize,
    pub radius: f64,
    pub normals_checked: bool,
    pub field: Agreement,
    pub intensity: Agreement,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control: Option<Agreement>,
    /// The field `groups` are of, and each group's agreement.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub group_field: Option<String>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub groups: Vec<GroupAgreement>,
}

#[derive(Debug, Serialize)]
pub struct CompareReport {
    pub field: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control: Option<String>,
    pub pairs: Vec<PairReport>,
}

/// One side of a pair: a cloud (shared between the pairs of one input),
/// the points of it taking part, and its name.
struct Side<'a> {
    name: String,
    cloud: &'a Loaded,
    keep: Box<dyn Fn(usize) -> bool + Sync + 'a>,
}

/// A cloud read once, with the values the pairs compare.
struct Loaded {
    cloud: PointCloud,
    field: Vec<f64>,
    intensity: Vec<f64>,
    control: Option<Vec<f64>>,
}

fn load(job: &CompareJob, path: &std::path::Path, log: &mut Log) -> Result<Loaded> {
    let cloud = read_cloud(path, &job.read, log)?.cloud;
    let field = values_of(&cloud, path, &job.field)?;
    let Some(i) = &cloud.intensity else {
        return Err(Error::bad_input(
            path,
            "has no intensity channel to compare beside the field",
        ));
    };
    let intensity = i.values.iter().map(|&v| v as f64).collect();
    // Split by a field, each group is smoothed over its own points, as a
    // k_d map split the same way is fitted.
    let control = job.control.map(
        |k| match job.by.as_deref().and_then(|f| field_f32(&cloud, f)) {
            Some(ids) => crate::eval::smoothed_intensity_within(&cloud, k, &ids),
            None => crate::eval::smoothed_intensity(&cloud, k),
        },
    );
    Ok(Loaded {
        cloud,
        field,
        intensity,
        control,
    })
}

pub fn run(job: &CompareJob, log: &mut Log) -> Result<CompareReport> {
    match (&job.by, job.inputs.len()) {
        (None, n) if n < 2 => {
            return Err(Error::Usage(
                "compare needs two clouds or more (or one with --by FIELD)".into(),
            ))
        }
        (Some(_), 0) => return Err(Error::Usage("compare needs a cloud".into())),
        _ => {}
    }
    if let Some(r) = job.matching.radius.filter(|r| r.is_nan() || *r <= 0.0) {
        return Err(Error::Usage(format!(
            "--radius {r}: a distance > 0 (metres, in the clouds' frame)"
        )));
    }
    if let Some(p) = &job.plot {
        super::check_output(p)?;
    }
    let loaded: Vec<Loaded> = job
        .inputs
        .iter()
        .map(|p| load(job, p, log))
        .collect::<Result<_>>()?;
    let sides = sides_of(job, &loaded)?;
    let mut pairs = Vec::new();
    let mut plot_points = (Vec::new(), Vec::new());
    for i in 0..sides.len() {
        for j in i + 1..sides.len() {
            let (report, m) = compare_pair(job, &sides[i], &sides[j]);
            if report.matched == 0 && report.radius.is_nan() {
                log.warn(format!(
                    "{} and {}: {} has too few points to measure its spacing (the default radius is three spacings): give --radius",
                    report.a, report.b, report.b
                ));
            } else if report.matched == 0 {
                log.warn(format!(
                    "{} and {}: no point of the first lies within {:.3} of the second's surface (different frames, or no overlap)",
                    report.a, report.b, report.radius
                ));
            } else if report.field.pairs == 0 {
                log.warn(format!(
                    "{} and {}: {} points matched, but none has a finite, positive {} in both (grazing, or not mapped there): nothing to compare",
                    report.a, report.b, report.matched, job.field
                ));
            }
            bland_altman_points(&sides[i], &sides[j], &m, &mut plot_points);
            pairs.push(report);
        }
    }
    if let Some(p) = &job.plot {
        plot_bland_altman(p, &job.field, &plot_points)?;
    }
    Ok(CompareReport {
        field: job.field.clone(),
        control: job.control.map(|k| format!("smooth:{k}")),
        pairs,
    })
}

/// The inputs themselves, or with `by` the groups of each input.
fn sides_of<'a>(job: &CompareJob, loaded: &'a [Loaded]) -> Result<Vec<Side<'a>>> {
    let mut sides = Vec::new();
    for (path, l) in job.inputs.iter().zip(loaded) {
        let stem = path
            .file_stem()
            .map_or("cloud".into(), |s| s.to_string_lossy().into_owned());
        let Some(by) = &job.by else {
            sides.push(Side {
                name: stem,
                cloud: l,
                keep: Box::new(|_| true),
            });
            continue;
        };
        let Some(ids) = field_f32(&l.cloud, by) else {
            return Err(Error::bad_input(
                path,
                format!(
                    "no field '{by}' for --by (fields: {})",
                    l.cloud.field_names().join(", ")
                ),
            ));
        };
        let mut groups: Vec<i64> = ids
            .iter()
            .filter(|v| v.is_finite())
            .map(|&v| v as i64)
            .collect();
        groups.sort_unstable();
        groups.dedup();
        for g in groups {
            let ids = ids.clone();
            sides.push(Side {
                name: format!("{stem}:{by}={g}"),
                cloud: l,
                keep: Box::new(move |i| ids.get(i).is_some_and(|&v| v as i64 == g)),
            });
        }
    }
    if sides.len() < 2 {
        return Err(Error::Usage(format!(
            "compare needs two groups or more; found {}",
            sides.len()
        )));
    }
    Ok(sides)
}

fn normals_of(c: &PointCloud) -> Option<[Vec<f32>; 3]> {
    Some([
        field_f32(c, names::NX)?,
        field_f32(c, names::NY)?,
        field_f32(c, names::NZ)?,
    ])
}

fn compare_pair(job: &CompareJob, a: &Side, b: &Side) -> (PairReport, Matches) {
    let (na, nb) = (normals_of(&a.cloud.cloud), normals_of(&b.cloud.cloud));
    let normals = match (&na, &nb) {
        (Some([ax, ay, az]), Some([bx, by, bz])) => {
            Some(([&ax[..], &ay[..], &az[..]], [&bx[..], &by[..], &bz[..]]))
        }
        _ => None,
    };
    let m = match_surfaces(
        (&a.cloud.cloud, &*a.keep),
        (&b.cloud.cloud, &*b.keep),
        normals,
        &job.matching,
    );
    let all = |_: usize| true;
    let group_field = job.group.clone().or_else(|| {
        [names::LABEL, names::SEGMENT]
            .into_iter()
            .find(|n| a.cloud.cloud.field(n).is_some())
            .map(String::from)
    });
    let groups = group_field
        .as_deref()
        .and_then(|g| field_f32(&a.cloud.cloud, g))
        .map(|g| by_group(a, b, &m, &g))
        .unwrap_or_default();
    let report = PairReport {
        a: a.name.clone(),
        b: b.name.clone(),
        matched: m.a.len(),
        radius: m.radius,
        normals_checked: m.normals_checked,
        field: agreement(&a.cloud.field, &b.cloud.field, &m, all),
        intensity: agreement(&a.cloud.intensity, &b.cloud.intensity, &m, all),
        control: match (&a.cloud.control, &b.cloud.control) {
            (Some(ca), Some(cb)) => Some(agreement(ca, cb, &m, all)),
            _ => None,
        },
        group_field: (!groups.is_empty()).then_some(group_field).flatten(),
        groups,
    };
    (report, m)
}

/// The agreement within each id of A's group field (ids with 30 matches or more).
fn by_group(a: &Side, b: &Side, m: &Matches, group: &[f32]) -> Vec<GroupAgreement> {
    let of = |k: usize| group.get(m.a[k] as usize).map_or(i64::MIN, |&v| v as i64);
    let mut ids: Vec<i64> = (0..m.a.len()).map(of).filter(|&g| g != i64::MIN).collect();
    ids.sort_unstable();
    ids.dedup();
    ids.into_iter()
        .map(|g| GroupAgreement {
            group: g,
            field: agreement(&a.cloud.field, &b.cloud.field, m, |k| of(k) == g),
            intensity: agreement(&a.cloud.intensity, &b.cloud.intensity, m, |k| of(k) == g),
        })
        .filter(|g| g.field.pairs >= 30)
        .collect()
}

/// (mean of the logs, difference of the logs) of up to 20,000 matches a pair.
fn bland_altman_points(a: &Side, b: &Side, m: &Matches, out: &mut (Vec<f64>, Vec<f64>)) {
    let stride = (m.a.len() / 20_000).max(1);
    for k in (0..m.a.len()).step_by(stride) {
        let (x, y) = (
            a.cloud
                .field
                .get(m.a[k] as usize)
                .copied()
                .unwrap_or(f64::NAN),
            b.cloud
                .field
                .get(m.b[k] as usize)
                .copied()
                .unwrap_or(f64::NAN),
        );
        if x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite() {
            out.0.push((x.ln() + y.ln()) / 2.0);
            out.1.push(x.ln() - y.ln());
        }
    }
}

fn plot_bland_altman(
    path: &std::path::Path,
    field: &str,
    (x, y): &(Vec<f64>, Vec<f64>),
) -> Result<()> {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 1.0) };
    crate::render::plots::scatter_with_curves(
        path,
        &format!("Same surface, two scans: ln {field} (Bland–Altman)"),
        &format!("mean of ln {field} in A and B"),
        &format!("ln {field} in A − ln {field} in B"),
        x,
        y,
        &[("agreement".into(), vec![(lo, 0.0), (hi, 0.0)])],
    )
    .map_err(|e| Error::Usage(format!("{}: {e}", path.display())))
}
