//! Out-of-core normals (`albedo normals --max-memory SIZE`): the cloud is
//! cut into spatial tiles (x, y), each computed with a halo around it, and
//! only one tile's geometry is held at a time. A LAS/LAZ input is read chunk
//! by chunk in every pass and the output written chunk by chunk, in the
//! input's order with all its fields.
//!
//! Passes over the input: one to count and sample the points, one per tile
//! (its core and halo, coordinates and sensor origins only), one to write.
//! A tile's normals are those of the whole cloud where every neighbourhood
//! of its core lay inside core + halo: each point's farthest searched
//! neighbour is checked against its distance to the halo's edge, and a tile
//! with more than one point in 10⁴ past it is redone with twice the halo.

use super::normals::{NormalsJob, NormalsReport};
use super::Log;
use crate::cloud::{PointCloud, SensorOrigin};
use crate::error::{Error, Result};
use crate::geometry::{estimate_normals, range_and_incidence};
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

/// Points per chunk read from a LAS/LAZ file.
const CHUNK: usize = 1 << 20;
/// Bytes a point costs while its tile's normals are computed (the light
/// tile cloud, the k-d tree, the fits and the output columns; measured
/// about 150 at 1M–10M points).
const BYTES_PER_TILE_POINT: u64 = 200;
/// Memory kept aside for a chunk of the input with all its fields and the
/// LAS/LAZ reader's and writer's buffers.
const FIXED_BYTES: u64 = 256 << 20;
/// Every this-many-th point is kept to plan the tiles.
const SAMPLE_STRIDE: usize = 16;
/// Values written per core point: nx ny nz curvature planarity range incidence.
const RESULT_FIELDS: usize = 7;

/// Parses a memory size: `1GiB`, `512MiB`, `4G`, `800M`, `65536` (bytes).
pub fn parse_size(s: &str) -> std::result::Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let value: f64 = number
        .parse()
        .map_err(|_| format!("`{s}` is not a size (e.g. 1GiB, 512MiB, 4G)"))?;
    let scale = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1u64,
        "k" | "kb" | "kib" => 1 << 10,
        "m" | "mb" | "mib" => 1 << 20,
        "g" | "gb" | "gib" => 1 << 30,
        "t" | "tb" | "tib" => 1 << 40,
        other => return Err(format!("`{s}`: unknown unit `{other}` (use KiB, MiB, GiB)")),
    };
    Ok((value * scale as f64) as u64)
}

/// Half the memory the machine has available now (None where it cannot
/// tell): the budget of a run that was given none but would not fit.
pub fn default_budget() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024 / 2)
}

/// Whether an in-memory run of `points` would need more than `budget`.
pub fn needs_tiles(points: u64, budget: u64) -> bool {
    points * (BYTES_PER_TILE_POINT + 60) > budget
}

/// A tile: its core rectangle in x, y and its halo width.
#[derive(Clone, Debug)]
struct Tile {
    core: [f64; 4],
    halo: f64,
}

impl Tile {
    fn in_core(&self, x: f64, y: f64) -> bool {
        let [x0, y0, x1, y1] = self.core;
        x >= x0 && x < x1 && y >= y0 && y < y1
    }

    fn in_reach(&self, x: f64, y: f64) -> bool {
        let [x0, y0, x1, y1] = self.core;
        let h = self.halo;
        x >= x0 - h && x < x1 + h && y >= y0 - h && y < y1 + h
    }

    /// Distance from a core point to the edge of core + halo (in x, y).
    fn margin(&self, x: f64, y: f64) -> f64 {
        let [x0, y0, x1, y1] = self.core;
        let h = self.halo;
        (x - (x0 - h))
            .min(x1 + h - x)
            .min(y - (y0 - h))
            .min(y1 + h - y)
    }
}

/// What the first pass learns: the point count and every 16th point's x, y.
struct Survey {
    points: usize,
    valid: usize,
    sample: Vec<[f64; 2]>,
    /// Bounds of the finite points, low and high.
    bounds: ([f64; 3], [f64; 3]),
    /// Whether the first chunk's sensor positions are known.
    origin_known: bool,
}

fn survey(job: &NormalsJob, log: &mut Log) -> Result<Survey> {
    let mut s = Survey {
        points: 0,
        valid: 0,
        sample: Vec::new(),
        bounds: ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
        origin_known: false,
    };
    let mut first = true;
    let (_, notes) = crate::io::read_chunks(&job.input, &job.read, CHUNK, &mut |mut c| {
        if let (Some(tr), true) = (&job.read.trajectory, first) {
            // Said once, for the first chunk; the later passes are quiet.
            super::trajectory::apply_given(&mut c, &job.input, tr, log)?;
        }
        if first {
            s.origin_known = c.origin.is_known();
        }
        first = false;
        s.valid += (0..c.len()).filter(|&i| c.is_valid(i)).count();
        if let Some((lo, hi)) = c.bounds() {
            for a in 0..3 {
                s.bounds.0[a] = s.bounds.0[a].min(lo[a]);
                s.bounds.1[a] = s.bounds.1[a].max(hi[a]);
            }
        }
        for i in 0..c.len() {
            if (s.points + i).is_multiple_of(SAMPLE_STRIDE) && c.is_finite(i) {
                s.sample.push([c.x[i], c.y[i]]);
            }
        }
        s.points += c.len();
        Ok(())
    })?;
    notes.into_iter().for_each(|n| log.note(n));
    Ok(s)
}

/// Splits the sample at its median along the wider axis until each part
/// holds at most `max_points` (scaled from the sample); the rectangles
/// cover the plane (the outer ones reach to infinity).
fn plan(sample: &mut [[f64; 2]], max_points: usize) -> Vec<[f64; 4]> {
    let inf = f64::INFINITY;
    let mut out = Vec::new();
    split(sample, [-inf, -inf, inf, inf], max_points, &mut out);
    out
}

fn split(pts: &mut [[f64; 2]], rect: [f64; 4], max_points: usize, out: &mut Vec<[f64; 4]>) {
    if pts.len() * SAMPLE_STRIDE <= max_points || pts.len() < 2 {
        out.push(rect);
        return;
    }
    let extent = |a: usize| {
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p[a]), h.max(p[a]))
            });
        hi - lo
    };
    let axis = if extent(0) >= extent(1) { 0 } else { 1 };
    let mid = pts.len() / 2;
    pts.select_nth_unstable_by(mid, |a, b| a[axis].total_cmp(&b[axis]));
    let cut = pts[mid][axis];
    let (mut lo, mut hi) = (rect, rect);
    lo[axis + 2] = cut;
    hi[axis] = cut;
    let (a, b) = pts.split_at_mut(mid);
    split(a, lo, max_points, out);
    split(b, hi, max_points, out);
}

/// A tile's points: core and halo, coordinates and sensor origins only.
struct TileCloud {
    cloud: PointCloud,
    /// Input index of each point.
    index: Vec<u64>,
    core: Vec<bool>,
}

fn gather_tile(job: &NormalsJob, tile: &Tile, log: &mut Log) -> Result<TileCloud> {
    let mut t = TileCloud {
        cloud: PointCloud::default(),
        index: Vec::new(),
        core: Vec::new(),
    };
    let (mut origins, mut scans) = (Vec::<[f64; 3]>::new(), Vec::<u32>::new());
    let mut start = 0u64;
    crate::io::read_chunks(&job.input, &job.read, CHUNK, &mut |mut c| {
        if let Some(tr) = &job.read.trajectory {
            super::trajectory::apply_given(&mut c, &job.input, tr, log)?;
        }
        for i in 0..c.len() {
            let (x, y) = (c.x[i], c.y[i]);
            if !c.is_finite(i) || !tile.in_reach(x, y) {
                continue;
            }
            t.cloud.x.push(x);
            t.cloud.y.push(y);
            t.cloud.z.push(c.z[i]);
            t.index.push(start + i as u64);
            t.core.push(tile.in_core(x, y));
            let o = c.origin.of_point(i);
            scans.push(match o {
                Some(o) => origin_slot(&mut origins, o),
                None => u32::MAX,
            });
        }
        start += c.len() as u64;
        Ok(())
    })?;
    t.cloud.origin = if scans.iter().all(|&s| s == u32::MAX) {
        SensorOrigin::Unknown
    } else {
        SensorOrigin::PerScan {
            origins,
            scan: scans,
        }
    };
    Ok(t)
}

/// The slot of origin `o` (scans have few origins; trajectories many, so
/// only the last one is compared).
fn origin_slot(origins: &mut Vec<[f64; 3]>, o: [f64; 3]) -> u32 {
    if origins.last() != Some(&o) {
        origins.push(o);
    }
    (origins.len() - 1) as u32
}

/// Counts for the report, summed over the tiles' cores.
#[derive(Default)]
struct Tally {
    with_normal: usize,
    degenerate: usize,
    facing_away: usize,
    past_halo: usize,
}

/// Normals of one tile's core, written to `out` as (index, 7 × f32) records
/// in input order. Returns the points whose neighbourhood reached past the
/// halo (0 means the core's normals are the whole cloud's).
fn compute_tile(
    job: &NormalsJob,
    t: &TileCloud,
    (tile, centre): (&Tile, [f64; 3]),
    out: &Path,
) -> Result<Tally> {
    let options = crate::geometry::NormalOptions {
        frame_centre: Some(centre),
        ..job.normals.clone()
    };
    let normals =
        super::inputs::in_file(&job.input, estimate_normals(&t.cloud, &options, &|_| {}))?;
    let g = range_and_incidence(&t.cloud, &normals);
    let file = std::fs::File::create(out).map_err(|e| Error::io(out, e))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    let mut tally = Tally::default();
    for i in (0..t.index.len()).filter(|&i| t.core[i]) {
        let reach = normals.reach[i] as f64;
        if reach > tile.margin(t.cloud.x[i], t.cloud.y[i]) {
            tally.past_halo += 1;
        }
        if normals.nx[i].is_nan() {
            tally.degenerate += usize::from(t.cloud.is_valid(i));
        } else {
            tally.with_normal += 1;
            tally.facing_away += usize::from(g.incidence_deg[i] > 90.0);
        }
        let values = [
            normals.nx[i],
            normals.ny[i],
            normals.nz[i],
            normals.curvature[i],
            normals.planarity[i],
            g.range[i],
            g.incidence_deg[i],
        ];
        w.write_all(&t.index[i].to_le_bytes())
            .map_err(|e| Error::io(out, e))?;
        for v in values {
            w.write_all(&v.to_le_bytes())
                .map_err(|e| Error::io(out, e))?;
        }
    }
    w.flush().map_err(|e| Error::io(out, e))?;
    Ok(tally)
}

/// Reads one tile's records back in input order.
struct Cursor {
    reader: BufReader<std::fs::File>,
    next: Option<(u64, [f32; RESULT_FIELDS])>,
}

impl Cursor {
    fn open(path: &Path) -> Result<Cursor> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut c = Cursor {
            reader: BufReader::with_capacity(1 << 16, file),
            next: None,
        };
        c.advance();
        Ok(c)
    }

    fn advance(&mut self) {
        let mut buf = [0u8; 8 + 4 * RESULT_FIELDS];
        self.next = self.reader.read_exact(&mut buf).ok().map(|_| {
            let mut idx = [0u8; 8];
            idx.copy_from_slice(&buf[..8]);
            let mut v = [0f32; RESULT_FIELDS];
            for (k, slot) in v.iter_mut().enumerate() {
                let mut b = [0u8; 4];
                b.copy_from_slice(&buf[8 + 4 * k..12 + 4 * k]);
                *slot = f32::from_le_bytes(b);
            }
            (u64::from_le_bytes(idx), v)
        });
    }
}

/// The tiles' spill files, removed when the run ends (or fails).
struct Spill(Vec<std::path::PathBuf>);

impl Drop for Spill {
    fn drop(&mut self) {
        for p in &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

fn spill_path(output: &Path, tile: usize) -> std::path::PathBuf {
    let name = output
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    output.with_file_name(format!(".{name}.albedo-tile-{tile}.tmp"))
}

/// Runs the normals job in tiles within `budget` bytes (ALBEDO_TILE_POINTS
/// sets the points a tile may hold instead, for tests on small files).
pub fn run_normals(job: &NormalsJob, budget: u64, log: &mut Log) -> Result<NormalsReport> {
    check_job(job, budget)?;
    let mut s = survey(job, log)?;
    if job.normals.orient && !s.origin_known {
        return Err(Error::bad_input(
            &job.input,
            "--max-memory: the sensor positions are not in the file, and reconstructing them from the flight lines needs the whole file: write them once with `albedo normals IN OUT --write-trajectory track.csv` (in memory), then give --trajectory track.csv; or --origin x,y,z, or --unoriented",
        ));
    }
    let max_points = std::env::var("ALBEDO_TILE_POINTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(((budget - FIXED_BYTES) / BYTES_PER_TILE_POINT) as usize);
    // The halo takes a share of each tile: plan cores of two thirds.
    let rects = plan(&mut s.sample, max_points * 2 / 3);
    let spill = Spill(
        (0..rects.len())
            .map(|k| spill_path(&job.output, k))
            .collect(),
    );
    let label = format!("normals in {} tiles", rects.len());
    let tally = log.with_progress(&label, rects.len(), |p| -> Result<Tally> {
        let quiet = super::log::Quiet;
        let mut quiet = Log::new(&quiet);
        let mut tally = Tally::default();
        for (rect, path) in rects.iter().zip(&spill.0) {
            let t = run_tile(job, rect, &s, path, &mut quiet)?;
            tally.with_normal += t.with_normal;
            tally.degenerate += t.degenerate;
            tally.facing_away += t.facing_away;
            tally.past_halo += t.past_halo;
            p(1);
        }
        Ok(tally)
    })?;
    let mut cursors = spill
        .0
        .iter()
        .map(|p| Cursor::open(p))
        .collect::<Result<Vec<_>>>()?;
    if tally.past_halo > 0 {
        log.warn(format!(
            "{}: {} points' neighbourhoods reached past their tile's halo: their normals may differ from an in-memory run",
            job.input.display(),
            tally.past_halo
        ));
    }
    let lost = write_output(job, &mut cursors)?;
    drop(spill);
    for l in &lost {
        log.warn(format!("{}: not kept as it was: {l}", job.output.display()));
    }
    Ok(report(job, &s, &tally, rects.len()))
}

/// One tile, its halo doubled while too many neighbourhoods reach past it.
fn run_tile(
    job: &NormalsJob,
    rect: &[f64; 4],
    s: &Survey,
    path: &Path,
    log: &mut Log,
) -> Result<Tally> {
    let mut tile = Tile {
        core: *rect,
        halo: first_halo(job, rect, s),
    };
    for attempt in 0..4 {
        let t = gather_tile(job, &tile, log)?;
        let core = t.core.iter().filter(|c| **c).count();
        let (lo, hi) = s.bounds;
        let centre = [0, 1, 2].map(|a| (lo[a] + hi[a]) / 2.0);
        let tally = compute_tile(job, &t, (&tile, centre), path)?;
        if tally.past_halo * 10_000 <= core || attempt == 3 {
            return Ok(tally);
        }
        tile.halo *= 2.0;
    }
    Err(Error::Usage(
        "tiles: no attempt ran (internal error)".into(),
    ))
}

/// A first halo: four times the radius holding the largest neighbourhood
/// at the tile's mean density in x, y.
fn first_halo(job: &NormalsJob, rect: &[f64; 4], s: &Survey) -> f64 {
    let inside: Vec<&[f64; 2]> = s
        .sample
        .iter()
        .filter(|p| p[0] >= rect[0] && p[0] < rect[2] && p[1] >= rect[1] && p[1] < rect[3])
        .collect();
    let (lo, hi) = inside.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    );
    let area = ((hi[0] - lo[0]) * (hi[1] - lo[1])).max(1e-6);
    let count = (inside.len() * SAMPLE_STRIDE).max(1) as f64;
    let k = job.normals.k.unwrap_or(job.normals.k_max) as f64;
    let h = 4.0 * (k * area / (count * std::f64::consts::PI)).sqrt();
    if h.is_finite() && h > 0.0 {
        h
    } else {
        1.0
    }
}

fn check_job(job: &NormalsJob, budget: u64) -> Result<()> {
    if budget < FIXED_BYTES + (64 << 20) {
        return Err(Error::Usage(format!(
            "--max-memory: at least {} MiB (a chunk of the input and the readers' buffers take {} MiB)",
            (FIXED_BYTES >> 20) + 64,
            FIXED_BYTES >> 20
        )));
    }
    if job.normals.neighbours == crate::geometry::NeighbourMode::Grid {
        return Err(Error::Usage(
            "--max-memory: grid neighbours need the whole scan's grid; use knn neighbours, or no --max-memory".into(),
        ));
    }
    if job.read.write_trajectory.is_some() {
        return Err(Error::Usage(
            "--max-memory: --write-trajectory reconstructs flight lines from the whole file; run it without --max-memory".into(),
        ));
    }
    if !matches!(
        job.write
            .format
            .or_else(|| crate::io::Format::from_path(&job.output)),
        Some(crate::io::Format::Las | crate::io::Format::Laz)
    ) {
        return Err(Error::Usage(format!(
            "{}: --max-memory writes LAS or LAZ (chunk by chunk); give a .las or .laz output",
            job.output.display()
        )));
    }
    Ok(())
}

/// The last pass: every chunk of the input with its geometry fields.
fn write_output(job: &NormalsJob, cursors: &mut [Cursor]) -> Result<Vec<String>> {
    let quiet = super::log::Quiet;
    let mut quiet = Log::new(&quiet);
    crate::io::write_las_chunks(&job.output, &job.write, |sink| {
        let mut start = 0u64;
        crate::io::read_chunks(&job.input, &job.read, CHUNK, &mut |mut c| {
            if let Some(tr) = &job.read.trajectory {
                super::trajectory::apply_given(&mut c, &job.input, tr, &mut quiet)?;
            }
            let end = start + c.len() as u64;
            let mut cols = vec![crate::cloud::filled(c.len(), f32::NAN); RESULT_FIELDS];
            for cur in cursors.iter_mut() {
                while let Some((idx, v)) = cur.next {
                    if idx >= end {
                        break;
                    }
                    let at = idx.saturating_sub(start) as usize;
                    for (col, value) in cols.iter_mut().zip(v) {
                        if let Some(slot) = col.get_mut(at) {
                            *slot = value;
                        }
                    }
                    cur.advance();
                }
            }
            let mut it = cols.into_iter();
            let mut next = || it.next().unwrap_or_default();
            let normals = crate::geometry::Normals {
                nx: next(),
                ny: next(),
                nz: next(),
                curvature: next(),
                planarity: next(),
                ..Default::default()
            };
            let (range, incidence) = (next(), next());
            super::geometry::set_geometry_fields(&mut c, normals, range, incidence);
            start = end;
            sink(&c)
        })
        .map(|_| ())
    })
}

fn report(job: &NormalsJob, s: &Survey, t: &Tally, tiles: usize) -> NormalsReport {
    let valid_points = s.valid;
    let facing = t.with_normal.saturating_sub(t.facing_away);
    NormalsReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        points: s.points,
        valid_points,
        with_normal: t.with_normal,
        degenerate: t.degenerate,
        facing_sensor: facing,
        share_with_normal: t.with_normal as f64 / valid_points.max(1) as f64,
        share_facing_sensor: facing as f64 / t.with_normal.max(1) as f64,
        method: job.method_name.clone(),
        neighbours: job.neighbours_name.clone(),
        k: job.normals.k,
        sensor_position: super::trajectory::position_source(&job.read, true, true),
        tiles: Some(tiles),
        points_past_halo: Some(t.past_halo),
    }
}
