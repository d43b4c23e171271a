//! Out-of-core runs (`albedo normals|reflectance --max-memory SIZE`): the
//! cloud is cut into spatial tiles (x, y), each computed with a halo around
//! it, and only one tile's work is held at a time. A LAS/LAZ input is read chunk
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
use crate::geometry::neighbours::Frame;
use crate::geometry::{estimate_normals, range_and_incidence};
use crate::io::WriteOptions;
use std::io::{BufReader, BufWriter, Read, Write};

mod reflectance;
mod segment;
mod source;
mod store;
pub use reflectance::{run_reflectance, run_reflectance_tiles};
pub use segment::run_segment;
use source::Source;
pub use source::TileInput;
use std::path::Path;
use store::{distribute, gather_from_store, load_tile, save_tile, TileMeta};

/// Points per chunk read from a LAS/LAZ file.
pub(super) const CHUNK: usize = 1 << 20;
/// Bytes a point costs while its tile is computed (the light tile cloud,
/// the k-d trees, the fits and the output columns: a 12M-point reflectance
/// run in four tiles of 3.3M points peaked at 776 MB).
pub(super) const BYTES_PER_TILE_POINT: u64 = 200;
/// Memory kept aside for a chunk of the input with all its fields and the
/// LAS/LAZ reader's and writer's buffers.
pub(super) const FIXED_BYTES: u64 = 128 << 20;
/// Every this-many-th point is kept to plan the tiles.
pub(super) const SAMPLE_STRIDE: usize = 16;
/// The geometry fields a tile writes per core point, in the order of
/// `set_geometry_fields`.
pub(super) const GEOMETRY_FIELDS: [&str; 7] = crate::cloud::names::GEOMETRY;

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
pub(super) struct Tile {
    pub core: [f64; 4],
    pub halo: f64,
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
pub(super) struct Survey {
    pub points: usize,
    pub valid: usize,
    pub sample: Vec<[f64; 2]>,
    /// Bounds of the finite points, low and high.
    pub bounds: ([f64; 3], [f64; 3]),
    /// Whether every input's first chunk knows its sensor positions.
    pub origin_known: bool,
    /// Points per input, in order.
    pub counts: Vec<usize>,
}

impl Survey {
    /// The whole cloud's frame, for every tile's neighbour search.
    pub fn frame(&self) -> Frame {
        Frame {
            bounds: self.bounds,
            points: self.points,
        }
    }
}

pub(super) fn survey(src: Source, log: &mut Log) -> Result<Survey> {
    survey_with(src, log, &mut |_, _| Ok(()))
}

/// [`survey`], with `each` also given every chunk (and its first point's
/// index), for a run that keeps some columns of the whole cloud.
pub(super) fn survey_with(
    src: Source,
    log: &mut Log,
    each: &mut dyn FnMut(u64, &PointCloud) -> Result<()>,
) -> Result<Survey> {
    let mut s = Survey {
        points: 0,
        valid: 0,
        sample: Vec::new(),
        bounds: ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
        origin_known: true,
        counts: vec![0; src.inputs.len()],
    };
    let mut first = vec![true; src.inputs.len()];
    let notes = src.chunks(log, &mut |start, k, c| {
        if let Some(f) = first.get_mut(k).filter(|f| **f) {
            s.origin_known &= c.origin.is_known();
            *f = false;
        }
        s.valid += (0..c.len()).filter(|&i| c.is_valid(i)).count();
        if let Some((lo, hi)) = c.bounds() {
            for a in 0..3 {
                s.bounds.0[a] = s.bounds.0[a].min(lo[a]);
                s.bounds.1[a] = s.bounds.1[a].max(hi[a]);
            }
        }
        for i in 0..c.len() {
            if (start as usize + i).is_multiple_of(SAMPLE_STRIDE) && c.is_finite(i) {
                s.sample.push([c.x[i], c.y[i]]);
            }
        }
        s.points += c.len();
        if let Some(n) = s.counts.get_mut(k) {
            *n += c.len();
        }
        each(start, &c)
    })?;
    notes.into_iter().for_each(|n| log.note(n));
    Ok(s)
}

/// Splits the sample at its median along the wider axis until each part
/// holds at most `max_points` (scaled from the sample); the rectangles
/// cover the plane (the outer ones reach to infinity).
pub(super) fn plan(sample: &mut [[f64; 2]], max_points: usize) -> Vec<[f64; 4]> {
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

/// A tile's points: core and halo, coordinates and sensor origins (and,
/// for a k_d map, intensity and rings).
pub(super) struct TileCloud {
    pub cloud: PointCloud,
    /// Input index of each point.
    pub index: Vec<u64>,
    pub core: Vec<bool>,
}

/// The tile's sensor origins: per point a slot of `origins` (u32::MAX: unknown).
pub(super) fn origin_of(origins: Vec<[f64; 3]>, scans: Vec<u32>) -> SensorOrigin {
    if scans.iter().all(|&s| s == u32::MAX) {
        SensorOrigin::Unknown
    } else {
        SensorOrigin::PerScan {
            origins,
            scan: scans,
        }
    }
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

/// A tile's geometry: normals, range and incidence of every point of the
/// tile (core and halo), and how many core points' neighbourhoods reached
/// past the halo (`reach_factor` × the farthest neighbour's distance is
/// checked: 2 for a k_d map, whose neighbours' normals must be exact too).
pub(super) struct TileGeometry {
    pub normals: crate::geometry::Normals,
    pub range: Vec<f32>,
    pub incidence_deg: Vec<f32>,
    pub past_halo: usize,
}

pub(super) fn tile_geometry(
    src: Source,
    t: &TileCloud,
    (tile, frame, reach_factor): (&Tile, Frame, f64),
    options: &crate::geometry::NormalOptions,
) -> Result<TileGeometry> {
    let options = crate::geometry::NormalOptions {
        frame: Some(frame),
        ..super::geometry::options_for_scan(options, &t.cloud, src.name())
    };
    let normals =
        super::inputs::in_file(src.name(), estimate_normals(&t.cloud, &options, &|_| {}))?;
    let g = range_and_incidence(&t.cloud, &normals);
    let past_halo = (0..t.index.len())
        .filter(|&i| t.core[i])
        .filter(|&i| {
            reach_factor * normals.reach[i] as f64 > tile.margin(t.cloud.x[i], t.cloud.y[i])
        })
        .count();
    Ok(TileGeometry {
        normals,
        range: g.range,
        incidence_deg: g.incidence_deg,
        past_halo,
    })
}

/// Per core point: its input index and a row of f32, to a spill file.
pub(super) struct RecordWriter {
    w: BufWriter<std::fs::File>,
    path: std::path::PathBuf,
}

impl RecordWriter {
    pub fn create(path: &Path) -> Result<RecordWriter> {
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(RecordWriter {
            w: BufWriter::with_capacity(1 << 20, file),
            path: path.to_path_buf(),
        })
    }

    pub fn push(&mut self, index: u64, row: &[f32]) -> Result<()> {
        let path = &self.path;
        self.w
            .write_all(&index.to_le_bytes())
            .map_err(|e| Error::io(path, e))?;
        for v in row {
            self.w
                .write_all(&v.to_le_bytes())
                .map_err(|e| Error::io(path, e))?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// The geometry fields of a tile's core points, to `out`.
fn write_geometry(t: &TileCloud, g: &TileGeometry, out: &Path) -> Result<()> {
    let mut w = RecordWriter::create(out)?;
    let n = &g.normals;
    for i in (0..t.index.len()).filter(|&i| t.core[i]) {
        let row = [
            n.nx[i],
            n.ny[i],
            n.nz[i],
            n.curvature[i],
            n.planarity[i],
            g.range[i],
            g.incidence_deg[i],
        ];
        w.push(t.index[i], &row)?;
    }
    w.finish()
}

fn tally_of(t: &TileCloud, g: &TileGeometry) -> Tally {
    let mut tally = Tally {
        past_halo: g.past_halo,
        ..Default::default()
    };
    for i in (0..t.index.len()).filter(|&i| t.core[i]) {
        if g.normals.nx[i].is_nan() {
            tally.degenerate += usize::from(t.cloud.is_valid(i));
        } else {
            tally.with_normal += 1;
            tally.facing_away += usize::from(g.incidence_deg[i] > 90.0);
        }
    }
    tally
}

/// Reads one tile's records back in input order.
pub(super) struct Cursor {
    reader: BufReader<std::fs::File>,
    width: usize,
    next: Option<(u64, Vec<f32>)>,
}

impl Cursor {
    pub fn open(path: &Path, width: usize) -> Result<Cursor> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut c = Cursor {
            reader: BufReader::with_capacity(1 << 16, file),
            width,
            next: None,
        };
        c.advance();
        Ok(c)
    }

    fn advance(&mut self) {
        let mut buf = vec![0u8; 8 + 4 * self.width];
        self.next = self.reader.read_exact(&mut buf).ok().map(|_| {
            let word = |k: usize| {
                let mut b = [0u8; 4];
                b.copy_from_slice(&buf[8 + 4 * k..12 + 4 * k]);
                f32::from_le_bytes(b)
            };
            let mut idx = [0u8; 8];
            idx.copy_from_slice(&buf[..8]);
            (u64::from_le_bytes(idx), (0..self.width).map(word).collect())
        });
    }
}

/// Fields written from spill files: their names, and a cursor per tile.
pub(super) struct Group {
    pub names: &'static [&'static str],
    pub cursors: Vec<Cursor>,
}

/// The tiles' spill files, removed when the run ends (or fails).
pub(super) struct Spill(pub Vec<std::path::PathBuf>);

impl Drop for Spill {
    fn drop(&mut self) {
        for p in &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// A spill file beside the output (hidden, removed at the end).
pub(super) fn spill_path(output: &Path, what: &str, tile: usize) -> std::path::PathBuf {
    let name = output
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    output.with_file_name(format!(".{name}.albedo-{what}-{tile}.tmp"))
}

/// The points a tile may hold within `budget` (ALBEDO_TILE_POINTS sets it
/// instead, for tests on small files).
pub(super) fn tile_points(budget: u64) -> usize {
    std::env::var("ALBEDO_TILE_POINTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or((budget.saturating_sub(FIXED_BYTES) / BYTES_PER_TILE_POINT) as usize)
}

/// Runs the normals job in tiles within `budget` bytes.
pub fn run_normals(job: &NormalsJob, budget: u64, log: &mut Log) -> Result<NormalsReport> {
    check_normals(job)?;
    let inputs = [TileInput {
        path: job.input.clone(),
        read: job.read.clone(),
    }];
    let src = Source { inputs: &inputs };
    let output = (std::slice::from_ref(&job.output), &job.write);
    let (s, rects) = survey_and_plan(src, output, budget, job.normals.orient, log)?;
    let spill = Spill(
        ["normals", "tile"]
            .iter()
            .flat_map(|what| (0..rects.len()).map(move |k| spill_path(&job.output, what, k)))
            .collect(),
    );
    let (results, stored) = spill.0.split_at(rects.len());
    let k_query = job.normals.k.unwrap_or(job.normals.k_max);
    let quiet = super::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let mut tiles = first_tiles(&rects, k_query, &s);
    let meta = distribute(src, &tiles, stored, &mut quiet)?;
    let label = format!("normals in {} tiles", rects.len());
    let tally = log.with_progress(&label, rects.len(), |p| -> Result<Tally> {
        let mut tally = Tally::default();
        for (k, result) in results.iter().enumerate() {
            let frame = (s.frame(), 1.0);
            let store = (k, &mut tiles[..], stored, &meta);
            let (t, g) = tile_with_geometry(src, store, frame, &job.normals)?;
            write_geometry(&t, &g, result)?;
            let one = tally_of(&t, &g);
            tally.with_normal += one.with_normal;
            tally.degenerate += one.degenerate;
            tally.facing_away += one.facing_away;
            tally.past_halo += one.past_halo;
            p(1);
        }
        Ok(tally)
    })?;
    warn_past_halo(&job.input, tally.past_halo, log);
    let cursors = results
        .iter()
        .map(|p| Cursor::open(p, GEOMETRY_FIELDS.len()))
        .collect::<Result<Vec<_>>>()?;
    let mut groups = [Group {
        names: &GEOMETRY_FIELDS,
        cursors,
    }];
    let lost = write_output(
        src,
        (std::slice::from_ref(&job.output), &job.write),
        &mut groups,
    )?;
    drop(spill);
    for l in &lost {
        log.warn(format!("{}: not kept as it was: {l}", job.output.display()));
    }
    Ok(report(job, &s, &tally, rects.len()))
}

/// What every tiled run does first: checks the budget and the output,
/// surveys the input (refusing one without sensor positions when they are
/// needed) and plans the tiles' cores.
pub(super) fn survey_and_plan(
    src: Source,
    (outputs, write): (&[std::path::PathBuf], &WriteOptions),
    budget: u64,
    needs_positions: bool,
    log: &mut Log,
) -> Result<(Survey, Vec<[f64; 4]>)> {
    check_budget(budget)?;
    for output in outputs {
        check_las_output(output, write)?;
    }
    let mut s = survey(src, log)?;
    if needs_positions && !s.origin_known {
        return Err(no_positions(src.name()));
    }
    // The halo takes a share of each tile: plan cores of three quarters.
    let rects = plan(&mut s.sample, tile_points(budget) * 3 / 4);
    Ok((s, rects))
}

/// The tiles of the plan, each with a first halo.
pub(super) fn first_tiles(rects: &[[f64; 4]], k_query: usize, s: &Survey) -> Vec<Tile> {
    rects
        .iter()
        .map(|r| Tile {
            core: *r,
            halo: first_halo(k_query, r, s),
        })
        .collect()
}

/// A tile read from its file and its geometry; where too many
/// neighbourhoods reach past the halo, the tile is gathered again with a
/// wider one from the tiles' files (`cores`, `stored`: every tile's core
/// and file), and its file replaced, for a later round.
fn tile_with_geometry(
    src: Source,
    (k, tiles, stored, meta): (usize, &mut [Tile], &[std::path::PathBuf], &TileMeta),
    (frame, reach): (Frame, f64),
    options: &crate::geometry::NormalOptions,
) -> Result<(TileCloud, TileGeometry)> {
    let cores: Vec<[f64; 4]> = tiles.iter().map(|t| t.core).collect();
    let (Some(tile), Some(path)) = (tiles.get_mut(k), stored.get(k)) else {
        return Err(Error::Usage(format!("tiles: no tile {k} (internal error)")));
    };
    let mut t = load_tile(path, tile, meta)?;
    for attempt in 1.. {
        let g = tile_geometry(src, &t, (tile, frame, reach), options)?;
        if !redo_with_wider_halo(tile, &t, (g.past_halo, attempt)) {
            if attempt > 1 {
                save_tile(path, &t)?;
            }
            return Ok((t, g));
        }
        t = gather_from_store(&cores, stored, tile, meta)?;
    }
    Err(Error::Usage(
        "tiles: no attempt ran (internal error)".into(),
    ))
}

/// True (and the halo doubled) while more than one core point in 10⁴ had
/// a neighbourhood past it, for at most four attempts.
pub(super) fn redo_with_wider_halo(
    tile: &mut Tile,
    t: &TileCloud,
    (past, attempt): (usize, usize),
) -> bool {
    let core = t.core.iter().filter(|c| **c).count();
    if past * 10_000 <= core || attempt >= 4 {
        return false;
    }
    tile.halo *= 2.0;
    true
}

pub(super) fn warn_past_halo(input: &Path, past: usize, log: &mut Log) {
    if past > 0 {
        log.warn(format!(
            "{}: {past} points' neighbourhoods reached past their tile's halo: their results may differ from an in-memory run",
            input.display(),
        ));
    }
}

pub(super) fn no_positions(input: &Path) -> Error {
    Error::bad_input(
        input,
        "--max-memory: the sensor positions are not in the file, and reconstructing them from the flight lines needs the whole file: write them once with `albedo normals IN OUT --write-trajectory track.csv` (in memory), then give --trajectory track.csv; or --origin x,y,z, or --unoriented",
    )
}

/// A first halo: eight times the radius holding the largest neighbourhood
/// at the tile's mean density in x, y, at most an eighth of the tile's
/// smaller side. (Four times was too little wherever the density in x, y
/// is far from even — walls, far surfaces — and a tile whose halo falls
/// short is computed twice: on room scans of 10M and 12M points every
/// tile was; with eight times, none and three of four.)
pub(super) fn first_halo(k_query: usize, rect: &[f64; 4], s: &Survey) -> f64 {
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
    let side = (hi[0] - lo[0]).min(hi[1] - lo[1]);
    let h = (8.0 * (k_query as f64 * area / (count * std::f64::consts::PI)).sqrt()).min(side / 8.0);
    if h.is_finite() && h > 0.0 {
        h
    } else {
        1.0
    }
}

pub(super) fn check_budget(budget: u64) -> Result<()> {
    if budget < FIXED_BYTES + (64 << 20) {
        return Err(Error::Usage(format!(
            "--max-memory: at least {} MiB (a chunk of the input and the readers' buffers take {} MiB)",
            (FIXED_BYTES >> 20) + 64,
            FIXED_BYTES >> 20
        )));
    }
    Ok(())
}

pub(super) fn check_las_output(output: &Path, write: &WriteOptions) -> Result<()> {
    if !matches!(
        write
            .format
            .or_else(|| crate::io::Format::from_path(output)),
        Some(crate::io::Format::Las | crate::io::Format::Laz)
    ) {
        return Err(Error::Usage(format!(
            "{}: --max-memory writes LAS or LAZ (chunk by chunk); give a .las or .laz output",
            output.display()
        )));
    }
    Ok(())
}

fn check_normals(job: &NormalsJob) -> Result<()> {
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
    Ok(())
}

/// The last pass: every chunk of each input with the spilled fields,
/// group by group, in the groups' order, to that input's output.
pub(super) fn write_output(
    src: Source,
    (outputs, write): (&[std::path::PathBuf], &WriteOptions),
    groups: &mut [Group],
) -> Result<Vec<String>> {
    let quiet = super::log::Quiet;
    let mut quiet = Log::new(&quiet);
    let mut lost = Vec::new();
    let mut start = 0u64;
    for (input, output) in src.inputs.iter().zip(outputs) {
        let one = Source {
            inputs: std::slice::from_ref(input),
        };
        lost.extend(crate::io::write_las_chunks(output, write, |sink| {
            one.chunks(&mut quiet, &mut |_, _, mut c| {
                let end = start + c.len() as u64;
                for g in groups.iter_mut() {
                    let mut cols = vec![crate::cloud::filled(c.len(), f32::NAN); g.names.len()];
                    for cur in g.cursors.iter_mut() {
                        drain_until(cur, (start, end), &mut cols);
                    }
                    for (name, col) in g.names.iter().zip(cols) {
                        c.set_field(name, crate::cloud::FieldData::F32(col));
                    }
                }
                start = end;
                sink(&c)
            })
            .map(|_| ())
        })?);
    }
    Ok(lost)
}

/// Moves a cursor's records below `end` into the chunk's columns.
fn drain_until(cur: &mut Cursor, (start, end): (u64, u64), cols: &mut [Vec<f32>]) {
    while let Some((idx, row)) = &cur.next {
        if *idx >= end {
            break;
        }
        let at = idx.saturating_sub(start) as usize;
        for (col, value) in cols.iter_mut().zip(row) {
            if let Some(slot) = col.get_mut(at) {
                *slot = *value;
            }
        }
        cur.advance();
    }
}

fn report(job: &NormalsJob, s: &Survey, t: &Tally, tiles: usize) -> NormalsReport {
    let facing = t.with_normal.saturating_sub(t.facing_away);
    NormalsReport {
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        points: s.points,
        valid_points: s.valid,
        with_normal: t.with_normal,
        degenerate: t.degenerate,
        facing_sensor: facing,
        share_with_normal: t.with_normal as f64 / s.valid.max(1) as f64,
        share_facing_sensor: facing as f64 / t.with_normal.max(1) as f64,
        method: job.method_name.clone(),
        neighbours: job.neighbours_name.clone(),
        k: job.normals.k,
        sensor_position: super::trajectory::position_source(&job.read, true, true),
        tiles: Some(tiles),
        points_past_halo: Some(t.past_halo),
    }
}
