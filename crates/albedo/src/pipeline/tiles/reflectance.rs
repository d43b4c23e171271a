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
use crate::geometry::NormalOptions;
use crate::pipeline::geometry::Geometry;
use crate::pipeline::reflectance::{
    kd_setup, map_kd_with_noise, CalibrationSource, PreparedScan, ReflectanceJob,
    ReflectanceReport, ReflectanceSummary,
};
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
    let mut summaries = run_reflectance_tiles(job, (&inputs, &outputs), budget, log)?;
    Ok(ReflectanceReport {
        summary: summaries.remove(0),
        calibration_written: None,
    })
}

/// The reflectance job over `inputs` read as one cloud (the tiles of one
/// survey: each point's neighbours are sought across the files' edges),
/// in tiles within `budget` bytes; each input written to its output, in
/// its order with all its fields. One summary per input.
pub fn run_reflectance_tiles(
    job: &ReflectanceJob,
    (inputs, outputs): (&[TileInput], &[std::path::PathBuf]),
    budget: u64,
    log: &mut Log,
) -> Result<Vec<ReflectanceSummary>> {
    check_reflectance(job)?;
    let src = Source { inputs };
    let job = &ReflectanceJob {
        input: src.name().to_path_buf(),
        output: outputs.first().cloned().unwrap_or_default(),
        ..job.clone()
    };
    let (s, rects) = survey_and_plan(src, (outputs, &job.write), budget, true, log)?;
    let spill = Spill(
        ["geometry", "cache", "kd", "tile"]
            .iter()
            .flat_map(|what| (0..rects.len()).map(move |k| spill_path(&job.output, what, k)))
            .collect(),
    );
    let paths = |round: usize, k: usize| &spill.0[round * rects.len() + k];
    let normals = NormalOptions {
        k: job.k_normals,
        ..Default::default()
    };
    let k_query = normals.k.unwrap_or(normals.k_max);
    // A core point's k_d needs its k_d neighbours (radius ≈ reach ×
    // √(k / k_normals) on a surface) and their normal neighbourhoods inside
    // the halo: checked with a margin of half as much again.
    let reach = 1.0 + 1.5 * (job.k as f64 / k_query as f64).sqrt().max(1.0);
    let quiet = super::super::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let stored: Vec<std::path::PathBuf> = (0..rects.len()).map(|k| paths(3, k).clone()).collect();
    let mut tiles = first_tiles(&rects, k_query, &s);
    let meta = distribute(src, &tiles, &stored, &mut quiet)?;
    // Round 1: geometry, and the noise sample.
    let label = format!("geometry in {} tiles", rects.len());
    let (spreads, past) = log.with_progress(&label, rects.len(), |p| -> Result<_> {
        let (mut spreads, mut past) = (Vec::new(), 0);
        for (k, tile) in tiles.iter_mut().enumerate() {
            let store = (&mut *tile, stored[k].as_path(), &meta);
            let (t, g) = tile_with_geometry(src, store, (s.frame(), reach), &normals)?;
            past += g.past_halo;
            write_geometry(&t, &g, paths(0, k))?;
            write_cache(&g, paths(1, k))?;
            let frame = (s.points, s.frame());
            spreads.extend(tile_spreads(job, t, g, frame, &mut quiet)?);
            p(1);
        }
        Ok((spreads, past))
    })?;
    let noise = noise_of(&mut { spreads });
    // Round 2: k_d under the whole cloud's noise scale.
    let label = format!("k_d in {} tiles", rects.len());
    let starts = input_starts(&s.counts);
    let mut tallies = log.with_progress(&label, rects.len(), |p| -> Result<Vec<KdTally>> {
        let mut tallies: Vec<KdTally> = inputs.iter().map(|_| KdTally::default()).collect();
        for (k, tile) in tiles.iter().enumerate() {
            let t = load_tile(&stored[k], tile, &meta)?;
            let g = read_cache(paths(1, k), t.index.len())?;
            let frame = (noise, s.frame());
            let out = (paths(2, k).as_path(), &starts[..]);
            kd_of_tile(job, (t, g), frame, out, &mut tallies, &mut quiet)?;
            p(1);
        }
        Ok(tallies)
    })?;
    warn_past_halo(&job.input, past, log);
    let open = |round: usize, width: usize| -> Result<Vec<Cursor>> {
        (0..rects.len())
            .map(|k| Cursor::open(paths(round, k), width))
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
    let lost = write_output(src, (outputs, &job.write), &mut groups)?;
    drop(spill);
    for l in &lost {
        log.warn(format!("{}: not kept as it was: {l}", job.output.display()));
    }
    let template = tallies.iter_mut().find_map(|t| t.summary.take());
    tallies
        .into_iter()
        .zip(inputs.iter().zip(outputs).zip(&s.counts))
        .enumerate()
        .map(|(k, (mut t, ((input, output), &points)))| {
            t.past_halo = if k == 0 { past } else { 0 };
            t.summary = template.clone();
            let one = (input.path.as_path(), output.as_path(), points);
            finish_summary(one, &s, noise, t, rects.len())
        })
        .collect()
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
    if matches!(job.calibration, CalibrationSource::SelfCalibrate(_)) {
        return refuse(
            "--self-calibrate fits one response to the whole cloud; calibrate in memory on a part of it (albedo reflectance PART.laz kd.laz --self-calibrate) and give --calibration PART_kd_calibration.toml",
        );
    }
    if job.materials.is_some() {
        return refuse("--materials is not supported in tiles yet; run it without --max-memory");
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
    (t, g): (TileCloud, (Vec<f32>, Vec<f32>)),
    (noise, frame): (f64, Frame),
    (out, starts): (&Path, &[u64]),
    tallies: &mut [KdTally],
    log: &mut Log,
) -> Result<()> {
    let (index, core) = (t.index.clone(), t.core.clone());
    let mut scan = scan_of(job, t, g, log);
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
    }
}

/// Range and incidence of every point of a tile, for the second round.
fn write_cache(g: &TileGeometry, path: &Path) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    for (r, t) in g.range.iter().zip(&g.incidence_deg) {
        w.write_all(&r.to_le_bytes())
            .and_then(|_| w.write_all(&t.to_le_bytes()))
            .map_err(|e| Error::io(path, e))?;
    }
    w.flush().map_err(|e| Error::io(path, e))
}

fn read_cache(path: &Path, n: usize) -> Result<(Vec<f32>, Vec<f32>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.len() != 8 * n {
        return Err(Error::io(
            path,
            std::io::Error::other("a tile's geometry cache does not match its points"),
        ));
    }
    let word = |c: &[u8]| f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    Ok(bytes
        .chunks_exact(8)
        .map(|c| (word(&c[..4]), word(&c[4..])))
        .unzip())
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
