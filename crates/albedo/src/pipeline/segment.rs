//! The segment job: an interval of k_d, region growing over the neighbour
//! graph, or segments labelled (and merged) by material signatures.

use super::inputs::{field_f32, load_attenuation, load_signatures, parse_ids, read_cloud};
use super::{write_cloud, write_text, Log};
use crate::cloud::{names, FieldData, PointCloud};
use crate::error::{Error, Result};
use crate::io::{ReadOptions, WriteOptions};
use crate::reflectance::Signature;
use crate::segment::{
    label_segments, merge_and_label, region_grow, segment_adjacency, segment_table, threshold,
    train_interval, MaterialLabels, MergeLimits, RegionOptions, SegmentModel, SegmentRow,
    NO_SEGMENT,
};
use serde::Serialize;
use std::path::{Path, PathBuf};

mod merge;
use merge::merge_regions;
pub use merge::{merge_grown_regions, ModelMerging};
pub(crate) use merge::{merge_samples, merge_segments, MergeSamples};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentMethod {
    Threshold,
    Region,
    Materials,
}

impl SegmentMethod {
    pub fn name(self) -> &'static str {
        match self {
            SegmentMethod::Threshold => "threshold",
            SegmentMethod::Region => "region",
            SegmentMethod::Materials => "materials",
        }
    }
}

/// The interval of `--method threshold`: given, or trained on a labelled cloud.
#[derive(Clone, Debug)]
pub enum Interval {
    Given {
        lo: f64,
        hi: f64,
    },
    Trained {
        train: PathBuf,
        truth: String,
        positive: String,
    },
}

#[derive(Clone, Debug)]
pub struct SegmentJob {
    pub input: PathBuf,
    pub output: PathBuf,
    pub read: ReadOptions,
    pub write: WriteOptions,
    pub method: SegmentMethod,
    /// threshold: the interval (None: an error that says what to give).
    pub interval: Option<Interval>,
    /// region: growing options.
    pub region: RegionOptions,
    /// region/materials: the segment table (.csv or .json).
    pub segments: Option<PathBuf>,
    /// materials: the known materials and Z_att.
    pub materials: Option<PathBuf>,
    pub calibration: Option<PathBuf>,
    pub max_distance: f64,
    pub merge: bool,
    pub grazing_limit_deg: f64,
    /// materials: add `match_NAME`, each segment's margin for NAME.
    pub matches: Vec<String>,
    /// region: whether touching regions that one fitted reflectance model
    /// explains as well as a model each are merged (no material library).
    pub merge_by_model: ModelMerging,
    /// region/materials: report the best single segment's IoU with the
    /// points whose `truth` field holds one of these ids.
    pub evaluate: Option<(String, Vec<i64>)>,
    /// Work out of core within this many bytes (LAS/LAZ out); None: in
    /// memory unless a LAS/LAZ input would not fit.
    pub max_memory: Option<u64>,
}

/// Points per material (the CLI's `points_per_material`).
#[derive(Debug, Serialize)]
pub struct MaterialCount {
    pub material: String,
    pub points: usize,
}

/// The segment job's counts (the CLI's `--json`); keys a method does not
/// produce are left out.
#[derive(Debug, Default, Serialize)]
pub struct SegmentReport {
    pub input: String,
    pub output: String,
    pub points: usize,
    pub method: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lo: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hi: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inside: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub training_youden_j: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attached: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub merged: Option<usize>,
    /// Points the merge by model took no sample from (creases, limbs:
    /// `merge::CREASE_PLANARITY`); only where it ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub merge_crease_points: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub materials: Option<Vec<String>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segments: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unassigned: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points_per_material: Option<Vec<MaterialCount>>,
    /// With `evaluate`: the segment that best matches the truth.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best_segment: Option<BestSegment>,
    /// With `--max-memory`: the tiles the neighbours were found in, and the
    /// points whose neighbourhood reached past their tile's halo.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tiles: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points_past_halo: Option<usize>,
}

/// The single segment that best covers the true object.
#[derive(Debug, Serialize)]
pub struct BestSegment {
    pub segment: i32,
    pub iou: f64,
    pub positives: usize,
    /// The segments holding at least one true point.
    pub segments_touched: usize,
}

pub fn run(job: &SegmentJob, log: &mut Log) -> Result<SegmentReport> {
    super::check_output(&job.output)?;
    if let Some(p) = &job.segments {
        super::check_output(p)?;
    }
    if let Some(budget) = super::normals::tile_budget(
        (&job.input, &job.output),
        (&job.read, &job.write),
        job.max_memory,
        log,
    )? {
        return super::tiles::run_segment(job, budget, log);
    }
    crate::timing::mark("start");
    let mut cloud = read_cloud(&job.input, &job.read, log)?.cloud;
    crate::timing::mark("read");
    let kd = kd_of(&cloud, &job.input)?;
    if !kd.iter().any(|v| v.is_finite()) {
        return Err(Error::bad_input(
            &job.input,
            "no point has a finite kd (all NaN): nothing to segment",
        ));
    }
    if job.region.grid && cloud.grid.is_none() && job.method != SegmentMethod::Threshold {
        return Err(Error::bad_input(
            &job.input,
            "has no row × column grid: --neighbours grid needs an organized scan (E57, PTX, an organized PCD, Ouster); use the default k nearest",
        ));
    }
    if let Some(g) = cloud.grid.as_ref().filter(|_| job.region.grid) {
        if g.cells_for(cloud.len()).is_none() {
            return Err(Error::bad_input(
                &job.input,
                format!(
                    "its grid is {} × {} cells for {} points: too sparse for --neighbours grid (use the default k nearest)",
                    g.rows,
                    g.cols,
                    cloud.len()
                ),
            ));
        }
    }
    if job.method == SegmentMethod::Region && kd.iter().filter(|v| v.is_finite()).count() < 2 {
        return Err(Error::bad_input(
            &job.input,
            "only one point has a finite kd: region growing needs neighbours to grow into",
        ));
    }
    let mut report = SegmentReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        points: cloud.len(),
        method: job.method.name().into(),
        ..Default::default()
    };
    match job.method {
        SegmentMethod::Threshold => segment_by_interval(job, &mut cloud, &kd, &mut report, log)?,
        SegmentMethod::Region | SegmentMethod::Materials => {
            let finite = kd.iter().filter(|v| v.is_finite()).count();
            let (own, set_aside) = kd_of_own_fits(&cloud, kd, job.grazing_limit_deg);
            warn_of_set_aside(job, (set_aside, finite), log);
            segment_by_regions(job, &mut cloud, &own, &mut report, log)?
        }
    }
    crate::timing::mark("segment");
    write_cloud(&job.output, &cloud, &job.write, log)?;
    crate::timing::mark("write");
    Ok(report)
}

/// k_d where a point's own neighbourhood was fitted: NaN above the
/// grazing limit, where `albedo reflectance` gives a point its mapped
/// neighbours' fit. Regions grow and merge from these, as they did
/// before grazing points were filled, and the grazing points then join
/// their neighbours' segment (within three graph hops): grown in, a band
/// of them at a floor's edge had changed the order of the greedy merges
/// (the pairs scene's gloss sphere split off its highlight, IoU 0.985 →
/// 0.877). Also how many finite k_d were set aside so.
pub fn kd_of_own_fits(
    cloud: &PointCloud,
    kd: Vec<f32>,
    grazing_limit_deg: f64,
) -> (Vec<f32>, usize) {
    match field_f32(cloud, names::INCIDENCE_DEG) {
        Some(inc) => crate::reflectance::kd_map::without_grazing(kd, &inc, grazing_limit_deg),
        None => (kd, 0),
    }
}

/// Says when many points with k_d lie past the grazing limit: more than
/// a limb's or a floor edge's share means the map was made with a higher
/// `--grazing-limit` (KITTI's 89.9°), whose points had their own fits.
pub(crate) fn warn_of_set_aside(
    job: &SegmentJob,
    (set_aside, finite): (usize, usize),
    log: &mut Log,
) {
    if set_aside > 0 && set_aside * 10 > finite {
        log.warn(format!(
            "{}: {set_aside} of {finite} points with kd are seen above --grazing-limit {}°: they grow no segment and join their neighbours' (as points whose kd `albedo reflectance` took from their neighbours); if the map was made with a higher --grazing-limit, pass the same here",
            job.input.display(),
            job.grazing_limit_deg
        ));
    }
}

fn kd_of(cloud: &PointCloud, path: &Path) -> Result<Vec<f32>> {
    field_f32(cloud, names::KD)
        .ok_or_else(|| Error::bad_input(path, "has no kd field; run `albedo reflectance` first"))
}

/// Positive flags from a truth field and ids.
pub(crate) fn positives(
    cloud: &PointCloud,
    path: &Path,
    truth: &str,
    ids: &[i64],
) -> Result<Vec<bool>> {
    let Some(f) = cloud.field(truth) else {
        return Err(Error::bad_input(
            path,
            format!(
                "no field '{truth}' (fields: {})",
                cloud.field_names().join(", ")
            ),
        ));
    };
    Ok((0..f.data.len())
        .map(|i| ids.contains(&(f.data.get_f64(i) as i64)))
        .collect())
}

/// The interval: given, or the one that best separates a labelled cloud.
/// Returns (lo, hi, Youden's J when trained).
pub(crate) fn interval_of(job: &SegmentJob, log: &mut Log) -> Result<(f64, f64, Option<f64>)> {
    match &job.interval {
        Some(Interval::Trained {
            train,
            truth,
            positive,
        }) => {
            let ids = parse_ids(positive)?;
            let t = read_cloud(train, &job.read, log)?.cloud;
            let tkd = kd_of(&t, train)?;
            let pos = positives(&t, train, truth, &ids)?;
            let Some(iv) = train_interval(&tkd, &pos) else {
                return Err(Error::bad_input(
                    train,
                    "needs points with kd both in and out of the positive set",
                ));
            };
            Ok((iv.lo, iv.hi, Some(iv.youden_j)))
        }
        Some(Interval::Given { lo, hi }) if lo <= hi => Ok((*lo, *hi, None)),
        Some(Interval::Given { lo, hi }) => {
            Err(Error::Usage(format!("--lo {lo} is above --hi {hi}")))
        }
        None => Err(Error::Usage(
            "threshold needs --lo and --hi, or --train FILE --truth FIELD --positive IDS".into(),
        )),
    }
}

fn segment_by_interval(
    job: &SegmentJob,
    cloud: &mut PointCloud,
    kd: &[f32],
    report: &mut SegmentReport,
    log: &mut Log,
) -> Result<()> {
    let (lo, hi, trained) = interval_of(job, log)?;
    let seg = threshold(kd, lo, hi);
    let inside = seg.iter().filter(|&&s| s == 1).count();
    report.lo = Some(lo);
    report.hi = Some(hi);
    report.inside = Some(inside);
    report.training_youden_j = trained;
    log.info(format!(
        "{}: {inside} of {} points have kd in [{lo:.4}, {hi:.4}] (segment = 1)",
        job.input.display(),
        cloud.len()
    ));
    cloud.set_field(names::SEGMENT, FieldData::I32(seg));
    Ok(())
}

/// Segments: region growing, or for `materials` the input's own `segment`
/// field when it has one; then, for `materials`, labels (and merging).
fn segment_by_regions(
    job: &SegmentJob,
    cloud: &mut PointCloud,
    kd: &[f32],
    report: &mut SegmentReport,
    log: &mut Log,
) -> Result<()> {
    let have_segments =
        job.method == SegmentMethod::Materials && cloud.field(names::SEGMENT).is_some();
    let (mut segment, mut count, adjacency) = if have_segments {
        let (s, c) = given_segments(cloud);
        (s, c, None)
    } else {
        grow_regions(job, cloud, kd, report, log)?
    };
    let mut models = None;
    if job.method == SegmentMethod::Region
        && job.merge_by_model.applies(
            cloud.field(names::INCIDENCE_DEG).is_some(),
            &job.input,
            log,
        )?
    {
        let (merged, creases) = merge_regions(
            job,
            cloud,
            kd,
            &mut segment,
            count,
            adjacency.as_deref(),
            log,
        )?;
        report.merged = Some(merged.merges);
        report.merge_crease_points = Some(creases);
        count = merged.models.len();
        models = Some(merged.models);
    }
    let mut material_names: Vec<Option<String>> = vec![None; count];
    if job.method == SegmentMethod::Materials {
        let (labels, signatures) =
            label_by_materials(job, cloud, &mut segment, count, adjacency, report, log)?;
        count = labels.material.len();
        material_names = labels
            .material
            .iter()
            .map(|m| Some(m.map_or("unknown".to_string(), |m| signatures[m].name.clone())))
            .collect();
    }
    // The table (a pass over every point, and a copy of k_s) only where it
    // is written or counted.
    let table = if job.segments.is_some() || job.method == SegmentMethod::Materials {
        let ks = field_f32(cloud, names::KS);
        segment_table(cloud, &segment, kd, ks.as_deref(), count)
    } else {
        Vec::new()
    };
    report.segments = Some(count);
    report.unassigned = Some(segment.iter().filter(|&&s| s == NO_SEGMENT).count());
    if job.method == SegmentMethod::Materials {
        report.points_per_material = Some(points_per_material(&table, &material_names, log));
    }
    if let Some((truth, ids)) = &job.evaluate {
        report.best_segment = Some(best_segment(
            cloud,
            &job.input,
            &segment,
            count,
            (truth, ids),
        )?);
    }
    cloud.set_field(names::SEGMENT, FieldData::I32(segment));
    if let Some(path) = &job.segments {
        write_table(path, &table, &material_names, models.as_deref())?;
    }
    Ok(())
}

/// The best single segment against the points whose `truth` is in `ids`.
fn best_segment(
    cloud: &PointCloud,
    path: &Path,
    segment: &[i32],
    count: usize,
    (truth, ids): (&str, &[i64]),
) -> Result<BestSegment> {
    let pos = positives(cloud, path, truth, ids)?;
    let class: Vec<Option<bool>> = pos.iter().map(|&p| Some(p)).collect();
    let (s, iou) = crate::eval::best_region(segment, &class, count);
    let mut touched: Vec<i32> = segment
        .iter()
        .zip(&pos)
        .filter(|(s, p)| **p && **s != NO_SEGMENT)
        .map(|(s, _)| *s)
        .collect();
    touched.sort_unstable();
    touched.dedup();
    Ok(BestSegment {
        segment: s as i32,
        iou,
        positives: pos.iter().filter(|&&p| p).count(),
        segments_touched: touched.len(),
    })
}

/// The cloud's own `segment` field, and the number of segments.
fn given_segments(cloud: &PointCloud) -> (Vec<i32>, usize) {
    let s: Vec<i32> = field_f32(cloud, names::SEGMENT)
        .unwrap_or_default()
        .iter()
        .map(|&v| if v.is_finite() { v as i32 } else { NO_SEGMENT })
        .collect();
    let count = s
        .iter()
        .copied()
        .max()
        .map_or(0, |m| (m + 1).max(0) as usize);
    (s, count)
}

type Adjacency = Vec<(i32, i32, u32)>;

fn grow_regions(
    job: &SegmentJob,
    cloud: &PointCloud,
    kd: &[f32],
    report: &mut SegmentReport,
    log: &mut Log,
) -> Result<(Vec<i32>, usize, Option<Adjacency>)> {
    // Copied only when asked for: 12 bytes a point otherwise unused.
    let normals = match job.region.max_normal_angle_deg.map(|_| {
        (
            field_f32(cloud, names::NX),
            field_f32(cloud, names::NY),
            field_f32(cloud, names::NZ),
        )
    }) {
        Some((Some(a), Some(b), Some(c))) => Some((a, b, c)),
        _ => None,
    };
    if job.region.max_normal_angle_deg.is_some() && normals.is_none() {
        return Err(Error::bad_input(
            &job.input,
            "--normal-angle needs nx ny nz; run `albedo normals` or `albedo reflectance` first",
        ));
    }
    let se = field_f32(cloud, names::KD_STDERR);
    let r = region_grow(
        cloud,
        kd,
        se.as_deref(),
        normals.as_ref().map(|(a, b, c)| [&a[..], &b[..], &c[..]]),
        &job.region,
    );
    report.tolerance = Some(r.tolerance);
    report.attached = Some(r.attached);
    log.info(format!(
        "{}: {} segments (kd tolerance {:.2} % relative{}), {} points in none, {} attached to their neighbours' segment",
        job.input.display(),
        r.count,
        100.0 * r.tolerance,
        if job.region.tolerance.is_none() { ", from the kd noise" } else { "" },
        r.unassigned,
        r.attached
    ));
    Ok((r.segment, r.count, Some(r.adjacency)))
}

/// Labels each segment with the material that fits it best (merging
/// touching segments one material explains as well, unless `merge` is
/// off), and adds `material`, `material_distance` and `match_NAME`.
fn label_by_materials(
    job: &SegmentJob,
    cloud: &mut PointCloud,
    segment: &mut [i32],
    count: usize,
    adjacency: Option<Adjacency>,
    report: &mut SegmentReport,
    log: &mut Log,
) -> Result<(MaterialLabels, Vec<Signature>)> {
    let Some(mpath) = &job.materials else {
        return Err(Error::Usage(
            "--method materials needs --materials materials.toml".into(),
        ));
    };
    let (_, signatures) = load_signatures(mpath, log)?;
    let (attenuation, _) = load_attenuation(job.calibration.as_deref(), log)?;
    if cloud.intensity.is_none() {
        return Err(Error::bad_input(&job.input, "has no intensity channel"));
    }
    let (Some(range), Some(inc)) = (
        field_f32(cloud, names::RANGE),
        field_f32(cloud, names::INCIDENCE_DEG),
    ) else {
        return Err(Error::bad_input(
            &job.input,
            "needs range and incidence_deg; run `albedo reflectance` first",
        ));
    };
    let (y, theta) =
        crate::reflectance::returns(cloud, &range, &inc, &attenuation, job.grazing_limit_deg);
    let labels = if job.merge {
        let adjacency =
            adjacency.unwrap_or_else(|| segment_adjacency(cloud, segment, job.region.k));
        let (remap, labels) = merge_and_label(
            segment,
            &y,
            &theta,
            count,
            &adjacency,
            &signatures,
            MergeLimits {
                max_distance: job.max_distance,
                min_edges: 3,
            },
        );
        for s in segment.iter_mut() {
            if let Some(&new) = usize::try_from(*s).ok().and_then(|s| remap.get(s)) {
                *s = new;
            }
        }
        let merged = count - labels.material.len();
        log.info(format!("{}: {merged} segments merged into touching ones that the same material explains as well", job.input.display()));
        report.merged = Some(merged);
        labels
    } else {
        label_segments(segment, &y, &theta, count, &signatures, job.max_distance)
    };
    add_match_fields(job, cloud, segment, &labels, &signatures, mpath)?;
    add_material_fields(job, cloud, segment, &labels, log);
    report.materials = Some(signatures.iter().map(|s| s.name.clone()).collect());
    Ok((labels, signatures))
}

/// `match_NAME` for each material asked for: the segment's misfit margin.
fn add_match_fields(
    job: &SegmentJob,
    cloud: &mut PointCloud,
    segment: &[i32],
    labels: &MaterialLabels,
    signatures: &[Signature],
    mpath: &Path,
) -> Result<()> {
    for name in &job.matches {
        let Some(c) = signatures.iter().position(|s| &s.name == name) else {
            return Err(Error::Usage(format!(
                "--match {name}: no such material in {} ({})",
                mpath.display(),
                signatures
                    .iter()
                    .map(|s| s.name.clone())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        };
        let score: Vec<f32> = segment
            .iter()
            .map(|&s| usize::try_from(s).map_or(f32::NAN, |s| labels.margin(s, c) as f32))
            .collect();
        cloud.set_field(
            &format!("match_{}", name.replace(' ', "_")),
            FieldData::F32(score),
        );
    }
    Ok(())
}

/// `material` (the segment's material id, -1 for none) and
/// `material_distance`; an input `material` is kept as `material_in`.
fn add_material_fields(
    job: &SegmentJob,
    cloud: &mut PointCloud,
    segment: &[i32],
    labels: &MaterialLabels,
    log: &mut Log,
) {
    let id: Vec<i32> = segment
        .iter()
        .map(|&s| {
            usize::try_from(s)
                .ok()
                .and_then(|s| labels.material.get(s).copied().flatten())
                .map_or(-1, |m| m as i32)
        })
        .collect();
    let dist: Vec<f32> = segment
        .iter()
        .map(|&s| {
            usize::try_from(s)
                .ok()
                .and_then(|s| labels.distance.get(s))
                .map_or(f32::NAN, |d| *d as f32)
        })
        .collect();
    if let Some(old) = cloud.take_field(names::MATERIAL) {
        log.warn(format!(
            "{}: the input's own material field is kept as material_in",
            job.input.display()
        ));
        cloud.set_field("material_in", old.data);
    }
    cloud.set_field(names::MATERIAL, FieldData::I32(id));
    cloud.set_field("material_distance", FieldData::F32(dist));
}

/// Points per material, most first; each said as it is counted.
fn points_per_material(
    table: &[SegmentRow],
    material_names: &[Option<String>],
    log: &mut Log,
) -> Vec<MaterialCount> {
    let mut per: Vec<(String, usize)> = Vec::new();
    for (row, name) in table.iter().zip(material_names) {
        let name = name.clone().unwrap_or_default();
        match per.iter_mut().find(|p| p.0 == name) {
            Some(p) => p.1 += row.points,
            None => per.push((name, row.points)),
        }
    }
    per.sort_by_key(|p| std::cmp::Reverse(p.1));
    for (name, pts) in &per {
        log.info(format!("  {name}: {pts} points"));
    }
    per.into_iter()
        .map(|(material, points)| MaterialCount { material, points })
        .collect()
}

/// The segment table as CSV (by extension) or JSON.
pub(crate) fn write_table(
    path: &Path,
    table: &[SegmentRow],
    material: &[Option<String>],
    models: Option<&[SegmentModel]>,
) -> Result<()> {
    let json_out = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let text = if json_out {
        table_json(table, material, models)
    } else {
        table_csv(table, material, models)
    };
    write_text(path, &text)
}

fn table_json(
    table: &[SegmentRow],
    material: &[Option<String>],
    models: Option<&[SegmentModel]>,
) -> String {
    let rows: Vec<serde_json::Value> = table
        .iter()
        .zip(material)
        .enumerate()
        .map(|(k, (r, m))| {
            let mut v = serde_json::to_value(r).unwrap_or_default();
            if let Some(m) = m {
                v["material"] = serde_json::json!(m);
            }
            if let Some(model) = models.and_then(|ms| ms.get(k)) {
                v["model"] = serde_json::to_value(model).unwrap_or_default();
            }
            v
        })
        .collect();
    serde_json::to_string_pretty(&rows).unwrap_or_default() + "\n"
}

fn table_csv(
    table: &[SegmentRow],
    material: &[Option<String>],
    models: Option<&[SegmentModel]>,
) -> String {
    let f = |v: f64| {
        if v.is_finite() {
            format!("{v}")
        } else {
            "nan".into()
        }
    };
    let mut s = String::from("segment,points,mean_kd,mean_ks,centroid_x,centroid_y,centroid_z,extent_x,extent_y,extent_z,material,model_kd,model_kd_stderr,model_ks,model_ks_stderr,model_shape,model_rms\n");
    for (k, (r, m)) in table.iter().zip(material).enumerate() {
        let model = models.and_then(|ms| ms.get(k));
        let p = |g: fn(&SegmentModel) -> f64| model.map_or("nan".to_string(), |m| f(g(m)));
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.segment,
            r.points,
            f(r.mean_kd),
            f(r.mean_ks),
            f(r.centroid[0]),
            f(r.centroid[1]),
            f(r.centroid[2]),
            f(r.extent[0]),
            f(r.extent[1]),
            f(r.extent[2]),
            m.clone().unwrap_or_else(|| "nan".into()).replace(',', ";"),
            p(|m| m.kd),
            p(|m| m.kd_stderr),
            p(|m| m.ks),
            p(|m| m.ks_stderr),
            p(|m| m.shape),
            p(|m| m.rms),
        );
    }
    s
}
