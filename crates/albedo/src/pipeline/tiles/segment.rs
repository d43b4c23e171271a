//! `albedo segment --max-memory SIZE`: region growing over a neighbour
//! graph assembled tile by tile, then grown once over the whole cloud.
//!
//! What region growing needs of every point at once is small: its k
//! neighbours (4k bytes), k_d and its standard error, the region it joins
//! — about 68 bytes a point at k = 10, against ~113 in memory plus the
//! cloud with all its fields. The coordinates and the k-d tree, the rest
//! of an in-memory run's weight, are needed only to find the neighbours,
//! and that is done in tiles with halos: each tile's core points get their
//! k nearest from core + halo in the whole cloud's frame (so equally
//! distant neighbours tie alike), checked against the halo's edge. The
//! growing itself does not depend on the order of the graph's rows, so the
//! segments are the in-memory ones.
//!
//! Passes over the input: one to survey it and keep those columns, one to
//! sort the points into the tiles' files, with `--merge-by-model` one for
//! each point's (θ, I/Z) sample once the graph is gone, and one to write
//! the output (LAS or LAZ, chunk by chunk, in the input's order with all
//! its fields).

use super::store::{distribute, gather_from_store, load_tile, TileMeta};
use super::*;
use crate::cloud::names;
use crate::eval::RegionOverlap;
use crate::geometry::neighbours::KnnIndex;
use crate::pipeline::segment::kd_of_own_fits;
use crate::pipeline::segment::{
    interval_of, merge_samples, merge_segments, positives, write_table, BestSegment, MergeSamples,
    SegmentJob, SegmentMethod, SegmentReport,
};
use crate::segment::{grow_over_graph, Graph, Rows, SegmentSums, Table, MAX_K};

/// Bytes a point of a tile costs while its neighbours are found, beside
/// the k-nearest table (4k): coordinates, input index, core flag and
/// sensor slot (45), the k-d tree, the Hilbert order and local
/// coordinates (~35).
const TILE_BYTES: u64 = 80;

/// Bytes a point of the whole cloud costs while regions grow: the graph
/// (4k), k_d and its standard error (8), the seed keys and rows (12), the
/// regions and the segments (8); nx ny nz with `--normal-angle` (12).
fn cloud_bytes(k: usize, normals: bool) -> u64 {
    4 * k as u64 + 28 + if normals { 12 } else { 0 }
}

/// The columns region growing needs, for every point of the input.
#[derive(Default)]
struct Columns {
    kd: Vec<f32>,
    se: Option<Vec<f32>>,
    normals: Option<[Vec<f32>; 3]>,
    /// Whether every chunk carries incidence_deg (what the merge needs).
    incidence: bool,
    /// Points with a finite k_d, and those of them set aside as seen past
    /// the grazing limit.
    finite: usize,
    set_aside: usize,
}

/// Runs the segment job within `budget` bytes (LAS/LAZ out).
pub fn run_segment(job: &SegmentJob, budget: u64, log: &mut Log) -> Result<SegmentReport> {
    check_segment(job, budget)?;
    let inputs = [TileInput {
        path: job.input.clone(),
        read: job.read.clone(),
    }];
    let src = Source { inputs: &inputs };
    let mut report = SegmentReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        method: job.method.name().into(),
        ..Default::default()
    };
    if job.method == SegmentMethod::Threshold {
        return by_interval(job, src, report, log);
    }
    let k = job.region.k.clamp(2, MAX_K);
    let mut cols = Columns {
        incidence: true,
        ..Default::default()
    };
    let mut s = survey_with(src, log, &mut |_, c| keep_columns(job, c, &mut cols))?;
    check_kd(&job.input, &cols.kd)?;
    crate::pipeline::segment::warn_of_set_aside(job, (cols.set_aside, cols.finite), log);
    let merge = job
        .merge_by_model
        .applies(cols.incidence, &job.input, log)?;
    if u32::try_from(s.points).map_or(true, |n| n >= u32::MAX - 1) {
        // The graph's ids are 32-bit, and u32::MAX marks no neighbour.
        return Err(Error::bad_input(
            &job.input,
            format!(
                "{} points: region growing numbers points in 32 bits; split the survey into files of fewer than 4,294,967,294",
                s.points
            ),
        ));
    }
    report.points = s.points;
    let held = cloud_bytes(k, cols.normals.is_some()) * s.points as u64;
    let per_tile = (TILE_BYTES + 4 * k as u64).max(1);
    let room = budget.saturating_sub(FIXED_BYTES + held);
    if room < 16 << 20 {
        return Err(too_small(job, held, budget));
    }
    let max_points = std::env::var("ALBEDO_TILE_POINTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or((room / per_tile) as usize);
    let rects = plan(&mut s.sample, max_points * 3 / 4);
    let (graph, past, tiles) = graph_in_tiles(job, src, (&s, &rects), k, log)?;
    warn_past_halo(&job.input, past, log);
    let normals = cols
        .normals
        .as_ref()
        .map(|[a, b, c]| [&a[..], &b[..], &c[..]]);
    let kd_se = (&cols.kd[..], cols.se.as_deref());
    let mut r = grow_over_graph(&graph, &Rows::Cloud, kd_se, normals, &job.region);
    drop(graph);
    drop(cols);
    report.tolerance = Some(r.tolerance);
    report.attached = Some(r.attached);
    report.unassigned = Some(r.unassigned);
    report.tiles = Some(tiles);
    report.points_past_halo = Some(past);
    let grown = r.count;
    let models = if merge {
        // The graph and the columns are gone: the samples (16 bytes a point)
        // and the merge's sums fit where they were.
        let samples = merge_samples_of(job, src, report.points)?;
        let merged = merge_segments(
            &job.input,
            &mut r.segment,
            r.count,
            &samples,
            &r.adjacency,
            log,
        );
        report.merged = Some(merged.merges);
        report.merge_crease_points = Some(samples.creases);
        r.count = merged.models.len();
        Some(merged.models)
    } else {
        None
    };
    log.info(format!(
        "{}: {grown} segments grown (kd tolerance {:.2} % relative{}), {} points in none, {} attached to their neighbours' segment; neighbours found in {tiles} tiles",
        job.input.display(),
        100.0 * r.tolerance,
        if job.region.tolerance.is_none() { ", from the kd noise" } else { "" },
        r.unassigned,
        r.attached
    ));
    report.segments = Some(r.count);
    let (sums, overlap) = write_segments(job, src, (&r.segment, r.count), log)?;
    report.best_segment = overlap.map(best_of);
    if let Some(path) = &job.segments {
        write_table(path, &sums.rows(), &vec![None; r.count], models.as_deref())?;
    }
    Ok(report)
}

/// Every point's merge sample, chunk by chunk (one more pass).
fn merge_samples_of(job: &SegmentJob, src: Source, points: usize) -> Result<MergeSamples> {
    // Sized once: grown by doubling they held up to twice as much, and
    // three times while a doubling copied.
    let mut all = MergeSamples {
        theta: Vec::with_capacity(points),
        y: Vec::with_capacity(points),
        creases: 0,
    };
    let quiet = crate::pipeline::log::Quiet;
    let mut quiet = Log::new(&quiet);
    src.chunks(&mut quiet, &mut |_, _, c| {
        let kd = crate::pipeline::inputs::field_f32(&c, names::KD).unwrap_or_default();
        let (kd, _) = kd_of_own_fits(&c, kd, job.grazing_limit_deg);
        all.extend(merge_samples(&c, &kd, &job.input)?);
        Ok(())
    })?;
    Ok(all)
}

/// What a tiled segment run cannot do, refused before anything is read.
fn check_segment(job: &SegmentJob, budget: u64) -> Result<()> {
    check_budget(budget)?;
    check_las_output(&job.output, &job.write)?;
    let refuse = |what: &str| Err(Error::Usage(format!("--max-memory: {what}")));
    match job.method {
        SegmentMethod::Materials => {
            return refuse("--method materials labels segments against the whole cloud's returns; run it without --max-memory")
        }
        _ if job.region.grid => {
            return refuse("grid neighbours need the whole scan's grid; use the default k nearest, or no --max-memory")
        }
        _ => {}
    }
    Ok(())
}

fn too_small(job: &SegmentJob, held: u64, budget: u64) -> Error {
    let need = (held + FIXED_BYTES + (64 << 20)) >> 20;
    Error::bad_input(
        &job.input,
        format!(
            "--max-memory {} MiB is too little: region growing holds every point's neighbours and k_d at once ({} MiB here); give at least {need} MiB",
            budget >> 20,
            held >> 20
        ),
    )
}

/// Keeps a chunk's k_d (NaN where the point is not a measurement), its
/// standard errors and, for `--normal-angle`, its normals.
fn keep_columns(job: &SegmentJob, c: &PointCloud, cols: &mut Columns) -> Result<()> {
    let first = cols.kd.is_empty();
    let Some(kd) = crate::pipeline::inputs::field_f32(c, names::KD) else {
        return Err(Error::bad_input(
            &job.input,
            "has no kd field; run `albedo reflectance` first",
        ));
    };
    cols.finite += kd.iter().filter(|v| v.is_finite()).count();
    let (kd, set_aside) = kd_of_own_fits(c, kd, job.grazing_limit_deg);
    cols.set_aside += set_aside;
    cols.incidence &= c.field(names::INCIDENCE_DEG).is_some();
    if let Some((truth, _)) = &job.evaluate {
        if c.field(truth).is_none() {
            return Err(Error::bad_input(
                &job.input,
                format!(
                    "no field '{truth}' (fields: {})",
                    c.field_names().join(", ")
                ),
            ));
        }
    }
    cols.kd.extend(
        kd.iter()
            .enumerate()
            .map(|(i, &v)| if c.is_valid(i) { v } else { f32::NAN }),
    );
    let se = crate::pipeline::inputs::field_f32(c, names::KD_STDERR);
    match (&mut cols.se, se) {
        (Some(all), Some(se)) => all.extend(se),
        (None, Some(se)) if first => cols.se = Some(se),
        (Some(all), None) => all.extend(std::iter::repeat_n(f32::NAN, c.len())),
        _ => {}
    }
    if job.region.max_normal_angle_deg.is_some() {
        let field = |name| crate::pipeline::inputs::field_f32(c, name);
        let (Some(x), Some(y), Some(z)) = (field(names::NX), field(names::NY), field(names::NZ))
        else {
            return Err(Error::bad_input(
                &job.input,
                "--normal-angle needs nx ny nz; run `albedo normals` or `albedo reflectance` first",
            ));
        };
        let all = cols.normals.get_or_insert_with(Default::default);
        all[0].extend(x);
        all[1].extend(y);
        all[2].extend(z);
    }
    Ok(())
}

/// The in-memory run's refusals of a k_d column.
fn check_kd(input: &Path, kd: &[f32]) -> Result<()> {
    match kd.iter().filter(|v| v.is_finite()).count() {
        0 => Err(Error::bad_input(
            input,
            "no point has a finite kd (all NaN): nothing to segment",
        )),
        1 => Err(Error::bad_input(
            input,
            "only one point has a finite kd: region growing needs neighbours to grow into",
        )),
        _ => Ok(()),
    }
}

/// The whole cloud's k-nearest graph, in the input's order, tile by tile;
/// the points whose neighbourhood reached past their tile's halo; the tiles.
fn graph_in_tiles(
    job: &SegmentJob,
    src: Source,
    (s, rects): (&Survey, &[[f64; 4]]),
    k: usize,
    log: &mut Log,
) -> Result<(Graph, usize, usize)> {
    let stored = Spill(
        (0..rects.len())
            .map(|t| spill_path(&job.output, "segment-tile", t))
            .collect(),
    );
    let mut tiles = first_tiles(rects, k, s);
    let quiet = crate::pipeline::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let meta = distribute(src, &tiles, &stored.0, &mut quiet)?;
    let mut graph = Table::empty(s.points, k);
    let label = format!("neighbours in {} tiles", rects.len());
    let past = log.with_progress(&label, rects.len(), |p| -> Result<usize> {
        let mut past = 0;
        for t in 0..rects.len() {
            past += tile_rows(&mut graph, (t, &mut tiles, &stored.0, &meta), s.frame())?;
            p(1);
        }
        Ok(past)
    })?;
    Ok((Graph::Table(graph), past, rects.len()))
}

/// Fills the graph rows of tile `t`'s core points (gathering the tile
/// again with a wider halo where too many neighbourhoods reach past it);
/// returns how many still do.
fn tile_rows(
    graph: &mut Table,
    (t, tiles, stored, meta): (usize, &mut [Tile], &[std::path::PathBuf], &TileMeta),
    frame: Frame,
) -> Result<usize> {
    let cores: Vec<[f64; 4]> = tiles.iter().map(|t| t.core).collect();
    let (Some(tile), Some(path)) = (tiles.get_mut(t), stored.get(t)) else {
        return Err(Error::Usage(format!("tiles: no tile {t} (internal error)")));
    };
    let mut cloud = load_tile(path, tile, meta)?;
    for attempt in 1.. {
        let index = KnnIndex::build_about(&cloud.cloud, |i| cloud.cloud.is_valid(i), Some(&frame));
        let table = index.knn_table(graph.k, true);
        let past = past_halo(&cloud, tile, &index, &table, graph.k);
        if !redo_with_wider_halo(tile, &cloud, (past, attempt)) {
            copy_core_rows(graph, &cloud, &index, &table)?;
            return Ok(past);
        }
        cloud = gather_from_store(&cores, stored, tile, meta)?;
    }
    Err(Error::Usage(
        "tiles: no attempt ran (internal error)".into(),
    ))
}

/// Core points whose farthest neighbour lies farther than the halo's edge
/// (a point beyond the tile could have been nearer).
fn past_halo(t: &TileCloud, tile: &Tile, index: &KnnIndex, table: &[u32], k: usize) -> usize {
    let rows = table.chunks(k.max(1));
    rows.enumerate()
        .filter(|(j, row)| {
            let Some(&i) = index.sorted.get(*j) else {
                return false;
            };
            let i = i as usize;
            if !t.core.get(i).copied().unwrap_or(false) {
                return false;
            }
            let far = row.iter().rev().find(|&&q| q != u32::MAX);
            let (Some(p), Some(q)) = (
                index.local.get(*j),
                far.and_then(|&q| index.local.get(q as usize)),
            ) else {
                return false;
            };
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            d as f64 > tile.margin(t.cloud.x[i], t.cloud.y[i])
        })
        .count()
}

/// The tile's core rows, as input indices, into the whole cloud's graph.
fn copy_core_rows(graph: &mut Table, t: &TileCloud, index: &KnnIndex, table: &[u32]) -> Result<()> {
    let k = graph.k.max(1);
    let input_of = |pos: u32| -> Option<u32> {
        let i = *index.sorted.get(pos as usize)? as usize;
        u32::try_from(*t.index.get(i)?).ok()
    };
    for (j, row) in table.chunks(k).enumerate() {
        let Some(&i) = index.sorted.get(j) else {
            continue;
        };
        let i = i as usize;
        if !t.core.get(i).copied().unwrap_or(false) {
            continue;
        }
        let Some(out) = t.index.get(i).and_then(|&g| graph.row_mut(g as usize)) else {
            return Err(Error::Usage(
                "tiles: a point beyond the survey's count (internal error)".into(),
            ));
        };
        for (slot, &q) in out.iter_mut().zip(row) {
            *slot = if q == u32::MAX {
                u32::MAX
            } else {
                input_of(q).unwrap_or(u32::MAX)
            };
        }
    }
    Ok(())
}

/// The last pass: each chunk with its `segment` column, to the output; the
/// segment table's sums and, with `--truth`, the overlap with the truth.
fn write_segments(
    job: &SegmentJob,
    src: Source,
    (segment, count): (&[i32], usize),
    log: &mut Log,
) -> Result<(SegmentSums, Option<RegionOverlap>)> {
    let mut sums = SegmentSums::new(count);
    let mut overlap = job.evaluate.as_ref().map(|_| RegionOverlap::new(count));
    let quiet = crate::pipeline::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let lost = crate::io::write_las_chunks(&job.output, &job.write, |sink| {
        src.chunks(&mut quiet, &mut |start, _, mut c| {
            let start = start as usize;
            let Some(seg) = segment.get(start..start + c.len()) else {
                return Err(Error::bad_input(
                    &job.input,
                    "changed while it was read (more points than at first)",
                ));
            };
            let kd = crate::pipeline::inputs::field_f32(&c, names::KD).unwrap_or_default();
            let (kd, _) = kd_of_own_fits(&c, kd, job.grazing_limit_deg);
            let ks = crate::pipeline::inputs::field_f32(&c, names::KS);
            sums.add(&c, seg, &kd, ks.as_deref());
            if let (Some(o), Some((truth, ids))) = (overlap.as_mut(), &job.evaluate) {
                let pos = positives(&c, &job.input, truth, ids)?;
                let class: Vec<Option<bool>> = pos.into_iter().map(Some).collect();
                o.add(seg, &class);
            }
            c.set_field(names::SEGMENT, crate::cloud::FieldData::I32(seg.to_vec()));
            sink(&c)
        })
        .map(|_| ())
    })?;
    for l in &lost {
        log.warn(format!("{}: not kept as it was: {l}", job.output.display()));
    }
    Ok((sums, overlap))
}

fn best_of(o: RegionOverlap) -> BestSegment {
    let (s, iou) = o.best();
    BestSegment {
        segment: s as i32,
        iou,
        positives: o.positives(),
        segments_touched: o.touched(),
    }
}

/// `--method threshold` in one pass: the interval needs no neighbours.
fn by_interval(
    job: &SegmentJob,
    src: Source,
    mut report: SegmentReport,
    log: &mut Log,
) -> Result<SegmentReport> {
    let (lo, hi, trained) = interval_of(job, log)?;
    let (mut points, mut inside, mut finite) = (0usize, 0usize, 0usize);
    let lost = crate::io::write_las_chunks(&job.output, &job.write, |sink| {
        let quiet = crate::pipeline::log::Quiet;
        let mut quiet = Log::new(&quiet);
        src.chunks(&mut quiet, &mut |_, _, mut c| {
            let Some(kd) = crate::pipeline::inputs::field_f32(&c, names::KD) else {
                return Err(Error::bad_input(
                    &job.input,
                    "has no kd field; run `albedo reflectance` first",
                ));
            };
            let seg = crate::segment::threshold(&kd, lo, hi);
            points += c.len();
            finite += kd.iter().filter(|v| v.is_finite()).count();
            inside += seg.iter().filter(|&&s| s == 1).count();
            c.set_field(names::SEGMENT, crate::cloud::FieldData::I32(seg));
            sink(&c)
        })
        .map(|_| ())?;
        if finite == 0 {
            return Err(Error::bad_input(
                &job.input,
                "no point has a finite kd (all NaN): nothing to segment",
            ));
        }
        Ok(())
    })?;
    for l in &lost {
        log.warn(format!("{}: not kept as it was: {l}", job.output.display()));
    }
    log.info(format!(
        "{}: {inside} of {points} points have kd in [{lo:.4}, {hi:.4}] (segment = 1)",
        job.input.display(),
    ));
    report.points = points;
    report.lo = Some(lo);
    report.hi = Some(hi);
    report.inside = Some(inside);
    report.training_youden_j = trained;
    Ok(report)
}
