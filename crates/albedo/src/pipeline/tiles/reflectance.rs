//! `albedo reflectance --max-memory SIZE`: the k_d map in tiles.
//!
//! Two rounds over the tiles. The first computes each tile's geometry
//! (kept in a spill file, core and halo, for the second) and the spreads of
//! single-point k_d around its sampled core points; the median of all of
//! them is the bilateral scale of the whole cloud, as the in-memory run
//! estimates it from the same points (every point whose input index is a
//! multiple of `noise_stride`). The second round maps k_d tile by tile
//! under that scale, with the whole cloud's f32 frame for its neighbour
//! search. A core point's k_d is the in-memory one where its k_d neighbours
//! and their normal neighbourhoods lie inside the halo (checked from its
//! farthest normal neighbour, scaled for the k_d neighbourhood's size).

use super::*;
use crate::cloud::PointCloud;
use crate::geometry::NormalOptions;
use crate::pipeline::geometry::Geometry;
use crate::pipeline::reflectance::{
    kd_setup, map_kd_with_noise, CalibrationSource, PreparedScan, ReflectanceJob,
    ReflectanceReport, ReflectanceSummary,
};
use crate::reflectance::selfcal::PooledSamples;
use crate::reflectance::{in_noise_sample, noise_of, noise_spreads, noise_stride};

/// The k_d fields a tile writes per core point.
const KD_FIELDS: [&str; 3] = ["kd", "kd_stderr", "ks"];
/// Every this-many-th point's k_d goes into the summary's percentiles.
const KD_SAMPLE: u64 = 16;

/// What the tiles' cores add up to.
#[derive(Default)]
struct KdTally {
    with_kd: usize,
    with_ks: usize,
    grazing: usize,
    grazing_filled: usize,
    no_geometry: usize,
    past_halo: usize,
    kd_sample: Vec<f32>,
    summary: Option<ReflectanceSummary>,
}

/// Runs the reflectance job in tiles within `budget` bytes.
pub fn run_reflectance(
    job: &ReflectanceJob,
    budget: u64,
    log: &mut Log,
) -> Result<ReflectanceReport> {
    let inputs = [TileInput {
        path: job.input.clone(),
        read: job.read.clone(),
    }];
    let outputs = [job.output.clone()];
    let calibration = calibration_path(job, &job.output);
    let mut summaries = run_reflectance_tiles(
        job,
        (&inputs, &outputs),
        calibration.as_deref(),
        budget,
        log,
    )?;
    Ok(ReflectanceReport {
        summary: summaries.remove(0),
        calibration_written: calibration,
    })
}

/// Where a self-calibration in tiles writes its calibration.toml:
/// `--write-calibration`, else beside `output` (None without one).
pub fn calibration_path(job: &ReflectanceJob, output: &Path) -> Option<std::path::PathBuf> {
    match &job.calibration {
        CalibrationSource::SelfCalibrate(o) => Some(
            o.write_calibration
                .clone()
                .unwrap_or_else(|| crate::pipeline::selfcal::default_calibration_path(output)),
        ),
        _ => None,
    }
}

/// What the rounds over the tiles share.
struct Rounds<'a> {
    src: Source<'a>,
    survey: Survey,
    tiles: Vec<Tile>,
    meta: TileMeta,
    spill: Spill,
    normals: NormalOptions,
    /// The halo check's factor on the farthest normal neighbour.
    reach: f64,
}

impl Rounds<'_> {
    fn path(&self, round: usize, k: usize) -> &Path {
        &self.spill.0[round * self.tiles.len() + k]
    }

    fn stored(&self, k: usize) -> &Path {
        self.path(3, k)
    }
}

/// The reflectance job over `inputs` read as one cloud (the tiles of one
/// survey: each point's neighbours are sought across the files' edges),
/// in tiles within `budget` bytes; each input written to its output, in
/// its order with all its fields. With `--self-calibrate` one response is
/// fitted to every tile's patches and written to `calibration`. One
/// summary per input.
pub fn run_reflectance_tiles(
    job: &ReflectanceJob,
    (inputs, outputs): (&[TileInput], &[std::path::PathBuf]),
    calibration: Option<&Path>,
    budget: u64,
    log: &mut Log,
) -> Result<Vec<ReflectanceSummary>> {
    check_reflectance(job)?;
    if let Some(c) = calibration {
        crate::pipeline::check_output(c)?;
    }
    let src = Source { inputs };
    let mut job = ReflectanceJob {
        input: src.name().to_path_buf(),
        output: outputs.first().cloned().unwrap_or_default(),
        ..job.clone()
    };
    // A self-calibration pools its patches' points from every tile, within
    // a quarter of the budget (`geometry_round`): the tiles get the rest.
    let tile_budget = match job.calibration {
        CalibrationSource::SelfCalibrate(_) => budget - budget / POOL_SHARE,
        _ => budget,
    };
    let (survey, rects) = survey_and_plan(src, (outputs, &job.write), tile_budget, true, log)?;
    let first_output = job.output.as_path();
    let spill = Spill(
        ["geometry", "cache", "kd", "tile"]
            .iter()
            .flat_map(|what| (0..rects.len()).map(move |k| spill_path(first_output, what, k)))
            .collect(),
    );
    let normals = job.normals();
    let k_query = normals.k.unwrap_or(normals.k_max);
    // A core point's k_d needs its k_d neighbours (radius ≈ reach ×
    // √(k / k_normals) on a surface) and their normal neighbourhoods inside
    // the halo: checked with a margin of half as much again.
    let reach = 1.0 + 1.5 * (job.k as f64 / k_query as f64).sqrt().max(1.0);
    let tiles = first_tiles(&rects, k_query, &survey);
    let quiet = super::super::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let stored: Vec<std::path::PathBuf> = (0..rects.len())
        .map(|k| spill.0[3 * rects.len() + k].clone())
        .collect();
    let meta = distribute(src, &tiles, &stored, &mut quiet)?;
    let mut r = Rounds {
        src,
        survey,
        tiles,
        meta,
        spill,
        normals,
        reach,
    };
    let (mut spreads, past, pooled) = geometry_round(&job, &mut r, budget, log)?;
    if let (Some(pooled), Some(path)) = (pooled, calibration) {
        solve_and_write(&job, &r, &pooled, path, log)?;
        job.calibration = CalibrationSource::File(path.to_path_buf());
        spreads = spreads_round(&job, &r, log)?;
    }
    let noise = noise_of(&mut { spreads });
    let tallies = kd_round(&job, &r, noise, log)?;
    warn_past_halo(&job.input, past, log);
    write_kd_outputs(&r, (outputs, &job.write), log)?;
    let template = tallies.iter().find_map(|t| t.summary.clone());
    tallies
        .into_iter()
        .zip(inputs.iter().zip(outputs).zip(&r.survey.counts))
        .enumerate()
        .map(|(k, (mut t, ((input, output), &points)))| {
            t.past_halo = if k == 0 { past } else { 0 };
            t.summary = template.clone();
            let one = (input.path.as_path(), output.as_path(), points);
            let mut summary = finish_summary(one, &r.survey, noise, t, r.tiles.len())?;
            summary.self_calibrated = calibration.is_some();
            Ok(summary)
        })
        .collect::<Result<Vec<_>>>()
        .inspect(|summaries| {
            for s in summaries {
                let counts = ((s.grazing, s.grazing_filled), s.no_geometry);
                let grazing = job.grazing_limit_deg;
                crate::pipeline::reflectance::warn_of_missing_kd(&s.input, grazing, counts, log);
            }
        })
}

/// The self-calibration's pool of patched points holds at most
/// 1 / POOL_SHARE of the budget.
const POOL_SHARE: u64 = 4;

/// Round 1: each tile's geometry (to its spill files), and the spreads of
/// the noise sample around its core points; with a self-calibration, the
/// patched points of its core instead (the spreads wait for the response).
fn geometry_round(
    job: &ReflectanceJob,
    r: &mut Rounds,
    budget: u64,
    log: &mut Log,
) -> Result<(Vec<f32>, usize, Option<PooledSamples>)> {
    let quiet = super::super::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let selfcal = match &job.calibration {
        CalibrationSource::SelfCalibrate(o) => Some(crate::pipeline::selfcal::solve_options(
            o,
            &[&ring_probe(&r.meta)],
        )),
        _ => None,
    };
    // The pooled points stay within a quarter of the budget (24 bytes each).
    let thin = noise_stride_for(r.survey.points, (budget / POOL_SHARE / 24) as usize);
    let label = format!("geometry in {} tiles", r.tiles.len());
    let n = r.tiles.len();
    log.with_progress(&label, n, |p| -> Result<_> {
        let (mut spreads, mut past, mut pooled) = (Vec::new(), 0, PooledSamples::default());
        let stored: Vec<std::path::PathBuf> = (0..n).map(|k| r.stored(k).to_path_buf()).collect();
        for k in 0..n {
            let store = (k, &mut r.tiles[..], &stored[..], &r.meta);
            let (t, g) = tile_with_geometry(r.src, store, (r.survey.frame(), r.reach), &r.normals)?;
            past += g.past_halo;
            write_geometry(&t, &g, r.path(0, k))?;
            write_cache(&g, r.path(1, k))?;
            match &selfcal {
                Some(options) => pool_tile(job, &t, &g, (thin, options), &mut pooled, &mut quiet),
                None => {
                    let frame = (r.survey.points, r.survey.frame());
                    spreads.extend(tile_spreads(job, t, g, frame, &mut quiet)?);
                }
            }
            p(1);
        }
        Ok((spreads, past, selfcal.map(|_| pooled)))
    })
}

/// A cloud that has a ring field exactly when the tiles do (the solve's
/// options fit ring gains by it).
fn ring_probe(meta: &TileMeta) -> PointCloud {
    let mut c = PointCloud::default();
    if meta.ring {
        c.set_field(
            crate::cloud::names::RING,
            crate::cloud::FieldData::U32(Vec::new()),
        );
    }
    c
}

/// One in this many points so that `points` leave at most `cap`.
fn noise_stride_for(points: usize, cap: usize) -> usize {
    points.div_ceil(cap.max(1)).max(1)
}

/// A tile's core points in surface patches, to the pool.
fn pool_tile(
    job: &ReflectanceJob,
    t: &TileCloud,
    g: &TileGeometry,
    (thin, options): (usize, &crate::reflectance::selfcal::SelfCalOptions),
    pooled: &mut PooledSamples,
    log: &mut Log,
) {
    let ring = crate::pipeline::reflectance::ring_ids(&t.cloud, &job.input, log);
    let n = &g.normals;
    let scan = crate::reflectance::selfcal::Scan {
        cloud: &t.cloud,
        normals: [&n.nx, &n.ny, &n.nz],
        range: &g.range,
        incidence_deg: &g.incidence_deg,
        ring: ring.as_deref(),
    };
    let c = &t.cloud;
    let keep = |i: usize| {
        t.core.get(i).copied().unwrap_or(false) && in_noise_sample(c.x[i], c.y[i], c.z[i], thin)
    };
    pooled.add(&scan, &keep, options);
}

/// The one solve over every tile's patches, written with its plots.
fn solve_and_write(
    job: &ReflectanceJob,
    r: &Rounds,
    pooled: &PooledSamples,
    path: &Path,
    log: &mut Log,
) -> Result<()> {
    let CalibrationSource::SelfCalibrate(o) = &job.calibration else {
        return Ok(());
    };
    let options = crate::pipeline::selfcal::solve_options(o, &[&ring_probe(&r.meta)]);
    let Some(cal) = pooled.solve(&options) else {
        return Err(Error::bad_input(
            &job.input,
            "too few points in surface patches to self-calibrate",
        ));
    };
    log.info(format!(
        "{}: self-calibrated over {} tiles ({} patches, {} points pooled)",
        job.input.display(),
        r.tiles.len(),
        pooled.patches,
        pooled.len()
    ));
    crate::pipeline::selfcal::warn_of_what_was_not_separated(&cal, log);
    crate::pipeline::selfcal::write_self_calibration(path, &cal, log)
}

/// Round 1b (after a self-calibration): the spreads of the noise sample
/// under the fitted response, from each tile and its cached geometry.
fn spreads_round(job: &ReflectanceJob, r: &Rounds, log: &mut Log) -> Result<Vec<f32>> {
    let quiet = super::super::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let label = format!("noise in {} tiles", r.tiles.len());
    log.with_progress(&label, r.tiles.len(), |p| -> Result<Vec<f32>> {
        let mut spreads = Vec::new();
        for (k, tile) in r.tiles.iter().enumerate() {
            let t = load_tile(r.stored(k), tile, &r.meta)?;
            let cached = read_cache(r.path(1, k), t.index.len())?;
            let g = TileGeometry {
                normals: Default::default(),
                range: cached.range,
                incidence_deg: cached.incidence_deg,
                past_halo: 0,
            };
            let frame = (r.survey.points, r.survey.frame());
            spreads.extend(tile_spreads(job, t, g, frame, &mut quiet)?);
            p(1);
        }
        Ok(spreads)
    })
}

/// Round 2: k_d tile by tile under the whole cloud's noise scale.
fn kd_round(job: &ReflectanceJob, r: &Rounds, noise: f64, log: &mut Log) -> Result<Vec<KdTally>> {
    let quiet = super::super::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let label = format!("k_d in {} tiles", r.tiles.len());
    let starts = input_starts(&r.survey.counts);
    log.with_progress(&label, r.tiles.len(), |p| -> Result<Vec<KdTally>> {
        let mut tallies: Vec<KdTally> = r.src.inputs.iter().map(|_| KdTally::default()).collect();
        for (k, tile) in r.tiles.iter().enumerate() {
            let t = load_tile(r.stored(k), tile, &r.meta)?;
            let g = read_cache(r.path(1, k), t.index.len())?;
            let frame = (noise, r.survey.frame());
            let out = (r.path(2, k), &starts[..]);
            kd_of_tile(job, (t, g), frame, out, &mut tallies, &mut quiet)?;
            p(1);
        }
        Ok(tallies)
    })
}

/// The last pass: every input with its geometry and k_d fields.
fn write_kd_outputs(
    r: &Rounds,
    (outputs, write): (&[std::path::PathBuf], &WriteOptions),
    log: &mut Log,
) -> Result<()> {
    let open = |round: usize, width: usize| -> Result<Vec<Cursor>> {
        (0..r.tiles.len())
            .map(|k| Cursor::open(r.path(round, k), width))
            .collect()
    };
    let mut groups = [
        Group {
            names: &GEOMETRY_FIELDS,
            cursors: open(0, GEOMETRY_FIELDS.len())?,
        },
        Group {
            names: &KD_FIELDS,
            cursors: open(2, KD_FIELDS.len())?,
        },
    ];
    let lost = write_output(r.src, (outputs, write), &mut groups)?;
    for l in &lost {
        log.warn(format!(
            "{}: not kept as it was: {l}",
            r.src.name().display()
        ));
    }
    Ok(())
}

/// The input index of each input's first point.
fn input_starts(counts: &[usize]) -> Vec<u64> {
    counts
        .iter()
        .scan(0u64, |at, &n| {
            let start = *at;
            *at += n as u64;
            Some(start)
        })
        .collect()
}

/// Which input the point of input index `index` is from.
fn input_of(starts: &[u64], index: u64) -> usize {
    starts.partition_point(|&s| s <= index).saturating_sub(1)
}

/// What a tiled k_d map cannot do, said before any work.
fn check_reflectance(job: &ReflectanceJob) -> Result<()> {
    let refuse = |what: &str| Err(Error::Usage(format!("--max-memory: {what}")));
    if job.materials.is_some() {
        return refuse("--materials is not supported in tiles yet; run it without --max-memory");
    }
    if job.model == super::super::reflectance::AUTO {
        return Err(Error::Usage(
            "--model auto grows segments over the whole cloud at once: not in tiles (--max-memory, or LAS/LAZ tiles read with their halos; --no-halos maps each file alone)".into(),
        ));
    }
    if job.read.write_trajectory.is_some() {
        return refuse(
            "--write-trajectory reconstructs flight lines from the whole file; run it without --max-memory",
        );
    }
    Ok(())
}

/// The tile as a prepared scan: its cloud, geometry and rings.
fn scan_of(
    job: &ReflectanceJob,
    t: TileCloud,
    g: (Vec<f32>, Vec<f32>),
    log: &mut Log,
) -> PreparedScan {
    let ring = crate::pipeline::reflectance::ring_ids(&t.cloud, &job.input, log);
    PreparedScan {
        input: job.input.clone(),
        group: None,
        cloud: t.cloud,
        geometry: Geometry {
            range: g.0,
            incidence_deg: g.1,
            computed: true,
        },
        ring,
        sensor_position: super::super::trajectory::position_source(&job.read, true, true),
    }
}

fn response_of(
    job: &ReflectanceJob,
    scan: &PreparedScan,
) -> Result<Option<crate::pipeline::selfcal::Response>> {
    match &job.calibration {
        CalibrationSource::File(p) => {
            crate::pipeline::selfcal::stored_response(p, scan.ring.as_deref(), None)
        }
        _ => Ok(None),
    }
}

/// Spreads around the tile's core points of the noise sample.
fn tile_spreads(
    job: &ReflectanceJob,
    t: TileCloud,
    g: TileGeometry,
    (points, frame): (usize, Frame),
    log: &mut Log,
) -> Result<Vec<f32>> {
    let stride = noise_stride(points);
    let c = &t.cloud;
    let sampled: Vec<bool> = (0..t.index.len())
        .map(|i| t.core[i] && in_noise_sample(c.x[i], c.y[i], c.z[i], stride))
        .collect();
    let scan = scan_of(job, t, (g.range, g.incidence_deg), log);
    let response = response_of(job, &scan)?;
    let mut setup = kd_setup(job, &scan, response.as_ref(), log)?;
    setup.options.frame = Some(frame);
    Ok(noise_spreads(
        &scan.cloud,
        (&scan.geometry.range, &scan.geometry.incidence_deg),
        &setup.attenuation,
        &setup.options,
        &|i| sampled.get(i).copied().unwrap_or(false),
    ))
}

/// The k_d map of one tile under the whole cloud's `noise`: its core
/// points' k_d, k_d standard error and k_s to `out`.
fn kd_of_tile(
    job: &ReflectanceJob,
    (t, g): (TileCloud, CachedGeometry),
    (noise, frame): (f64, Frame),
    (out, starts): (&Path, &[u64]),
    tallies: &mut [KdTally],
    log: &mut Log,
) -> Result<()> {
    let (index, core) = (t.index.clone(), t.core.clone());
    let mut scan = scan_of(job, t, (g.range, g.incidence_deg), log);
    // As in memory, where the geometry stage adds them before the map.
    use crate::cloud::names::{NX, NY, NZ, PLANARITY};
    let [nx, ny, nz] = g.normal;
    for (name, v) in [(NX, nx), (NY, ny), (NZ, nz), (PLANARITY, g.planarity)] {
        scan.cloud.set_field(name, crate::cloud::FieldData::F32(v));
    }
    let response = response_of(job, &scan)?;
    let frame = (response.as_ref(), Some(noise), Some(frame));
    let summary = map_kd_with_noise(job, &mut scan, frame, out, log)?;
    let column = |name: &str| {
        scan.cloud
            .field(name)
            .map(|f| f.data.to_f64_vec())
            .unwrap_or_default()
    };
    let cols: Vec<Vec<f64>> = KD_FIELDS.iter().map(|n| column(n)).collect();
    let mut w = RecordWriter::create(out)?;
    for i in (0..index.len()).filter(|&i| core[i]) {
        let row: Vec<f32> = cols
            .iter()
            .map(|c| c.get(i).copied().unwrap_or(f64::NAN) as f32)
            .collect();
        w.push(index[i], &row)?;
        let Some(tally) = tallies.get_mut(input_of(starts, index[i])) else {
            continue;
        };
        count_core_point(
            tally,
            &scan,
            (i, index[i]),
            (row[0], row[2]),
            job.grazing_limit_deg,
        );
    }
    w.finish()?;
    if let Some(t) = tallies.first_mut() {
        t.summary.get_or_insert(summary);
    }
    Ok(())
}

fn count_core_point(
    tally: &mut KdTally,
    scan: &PreparedScan,
    (i, input_index): (usize, u64),
    (kd, ks): (f32, f32),
    grazing_limit_deg: f64,
) {
    let incidence = scan
        .geometry
        .incidence_deg
        .get(i)
        .copied()
        .unwrap_or(f32::NAN);
    let range = scan.geometry.range.get(i).copied().unwrap_or(f32::NAN);
    if kd.is_finite() {
        tally.with_kd += 1;
        if input_index.is_multiple_of(KD_SAMPLE) {
            tally.kd_sample.push(kd);
        }
    }
    tally.with_ks += usize::from(ks.is_finite());
    if !(incidence.is_finite() && range.is_finite()) {
        tally.no_geometry += 1;
    } else if incidence as f64 > grazing_limit_deg {
        tally.grazing += 1;
        tally.grazing_filled += usize::from(kd.is_finite());
    }
}

/// What the k_d round reads of a tile's geometry: range, incidence, the
/// normal and the planarity of every point (the grazing fill compares
/// normals, and a crease point's fit takes its centre from its neighbours
/// on a surface, as in memory).
struct CachedGeometry {
    range: Vec<f32>,
    incidence_deg: Vec<f32>,
    normal: [Vec<f32>; 3],
    planarity: Vec<f32>,
}

/// Floats per point in the cache: range, incidence, nx, ny, nz, planarity.
const CACHE_WORDS: usize = 6;

/// Range, incidence, normal and planarity of every point of a tile, for
/// the second round.
fn write_cache(g: &TileGeometry, path: &Path) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    let n = &g.normals;
    let normal = |v: &[f32], i: usize| v.get(i).copied().unwrap_or(f32::NAN);
    for (i, (r, t)) in g.range.iter().zip(&g.incidence_deg).enumerate() {
        let planarity = normal(&n.planarity, i);
        for v in [
            *r,
            *t,
            normal(&n.nx, i),
            normal(&n.ny, i),
            normal(&n.nz, i),
            planarity,
        ] {
            w.write_all(&v.to_le_bytes())
                .map_err(|e| Error::io(path, e))?;
        }
    }
    w.flush().map_err(|e| Error::io(path, e))
}

fn read_cache(path: &Path, n: usize) -> Result<CachedGeometry> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.len() != 4 * CACHE_WORDS * n {
        return Err(Error::io(
            path,
            std::io::Error::other("a tile's geometry cache does not match its points"),
        ));
    }
    let word = |c: &[u8], k: usize| {
        let b = c.get(4 * k..4 * k + 4).unwrap_or(&[0xff; 4]);
        f32::from_le_bytes([b[0], b[1], b[2], b[3]])
    };
    let column = |k: usize| -> Vec<f32> {
        bytes
            .chunks_exact(4 * CACHE_WORDS)
            .map(|c| word(c, k))
            .collect()
    };
    Ok(CachedGeometry {
        range: column(0),
        incidence_deg: column(1),
        normal: [column(2), column(3), column(4)],
        planarity: column(5),
    })
}

fn finish_summary(
    (input, output, points): (&Path, &Path, usize),
    s: &Survey,
    noise: f64,
    mut t: KdTally,
    tiles: usize,
) -> Result<ReflectanceSummary> {
    let Some(mut summary) = t.summary.take() else {
        return Err(Error::bad_input(input, "no points to map"));
    };
    let (p05, p50, p95) = crate::pipeline::reflectance::kd_percentiles(&t.kd_sample);
    summary.input = input.display().to_string();
    summary.output = output.display().to_string();
    summary.points = points;
    summary.with_kd = t.with_kd;
    summary.with_ks = t.with_ks;
    summary.grazing = t.grazing;
    summary.grazing_filled = t.grazing_filled;
    // Invalid points are not in any tile: what the inputs' valid points
    // leave is this input's share only when there is one input.
    let invalid = if s.counts.len() == 1 {
        s.points - s.valid
    } else {
        0
    };
    summary.no_geometry = t.no_geometry + invalid;
    summary.relative_noise = noise;
    (summary.kd_p05, summary.kd_median, summary.kd_p95) = (p05, p50, p95);
    summary.tiles = Some(tiles);
    summary.points_past_halo = Some(t.past_halo);
    Ok(summary)
}
