//! Readers and writers.
//!
//! Every reader keeps the point order and every channel of the file; every
//! writer writes to a temporary file in the target folder and renames it when
//! done, and returns the list of what the target format could not hold.

mod columns;
pub mod csv;
pub mod e57;
pub mod kitti;
pub mod las;
pub mod lzf;
pub mod mesh;
pub mod nuscenes;
pub mod pcd;
pub mod ply;
mod text;

use crate::cloud::{names, FieldData, Grid, PointCloud, SensorOrigin};
use crate::error::{Error, FormatError, Result};
use std::io::Write;
use std::path::Path;

/// The file formats albedo reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    Las,
    Laz,
    E57,
    Ply,
    Pcd,
    /// KITTI / SemanticKITTI Velodyne `.bin`: x, y, z, intensity as f32.
    Kitti,
    /// nuScenes `.pcd.bin`: x, y, z, intensity, ring as f32 (read only).
    Nuscenes,
    /// CSV or whitespace-separated ASCII XYZ.
    Csv,
}

impl Format {
    pub const ALL: [Format; 8] = [
        Format::Las,
        Format::Laz,
        Format::E57,
        Format::Ply,
        Format::Pcd,
        Format::Kitti,
        Format::Nuscenes,
        Format::Csv,
    ];

    /// The name used by `--format` and `albedo info`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Las => "las",
            Format::Laz => "laz",
            Format::E57 => "e57",
            Format::Ply => "ply",
            Format::Pcd => "pcd",
            Format::Kitti => "kitti",
            Format::Nuscenes => "nuscenes",
            Format::Csv => "csv",
        }
    }

    pub fn from_name(name: &str) -> Option<Format> {
        let lower = name.to_ascii_lowercase();
        Format::ALL
            .into_iter()
            .find(|f| f.name() == lower)
            .or(match lower.as_str() {
                "xyz" | "txt" | "asc" | "ascii" => Some(Format::Csv),
                "bin" => Some(Format::Kitti),
                _ => None,
            })
    }

    /// The format a file name implies: `.pcd.bin` is nuScenes, any other
    /// `.bin` is KITTI, `.xyz`/`.txt`/`.asc` are CSV.
    pub fn from_path(path: &Path) -> Option<Format> {
        let name = path.file_name()?.to_str()?.to_ascii_lowercase();
        if name.ends_with(".pcd.bin") {
            return Some(Format::Nuscenes);
        }
        let ext = path.extension()?.to_str()?;
        Format::from_name(ext)
    }

    pub fn can_write(self) -> bool {
        self != Format::Nuscenes
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Intensity channel names, in order of preference.
pub const INTENSITY_NAMES: [&str; 4] = ["intensity", "signal", "remission", "reflectance"];

/// Taken as the intensity when none of [`INTENSITY_NAMES`] is there, with a note.
const REFLECTIVITY: &str = "reflectivity";

/// How to read a file.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Override the format the extension implies.
    pub format: Option<Format>,
    /// Take intensity from this channel instead of the obvious one.
    pub intensity_field: Option<String>,
    /// The sensor origin, overriding whatever the file says.
    pub origin: Option<[f64; 3]>,
    /// Refuse a malformed file that can still be read (a LAS header that
    /// counts more points than the file holds) instead of reading what is
    /// there with a note.
    pub strict: bool,
    /// A trajectory CSV (`time,x,y,z[,line]`) giving the sensor's
    /// position at each point's gps_time, overriding what the file says.
    /// The readers ignore it; the pipeline applies it after reading.
    pub trajectory: Option<std::path::PathBuf>,
    /// Where the geometry stage writes a trajectory it reconstructs from
    /// the points (CSV `time,x,y,z,line`). The readers ignore it.
    pub write_trajectory: Option<std::path::PathBuf>,
}

/// A cloud as read, with the format it came from and any notes for the user.
#[derive(Clone, Debug)]
pub struct ReadOutput {
    pub cloud: PointCloud,
    pub format: Format,
    /// Things the user should know (e.g. a sidecar label file that was found).
    pub notes: Vec<String>,
}

/// Reads any supported file.
pub fn read(path: impl AsRef<Path>, options: &ReadOptions) -> Result<ReadOutput> {
    let path = path.as_ref();
    let format = match options.format.or_else(|| Format::from_path(path)) {
        Some(f) => f,
        None => {
            return Err(Error::bad_input(
                path,
                "cannot tell the format from the file name; use --format (las, laz, e57, ply, pcd, kitti, nuscenes, csv)",
            ))
        }
    };
    let bad = |e: FormatError| Error::bad_input(path, e.0);
    let mut notes = Vec::new();
    let mut cloud = match format {
        Format::Las | Format::Laz => {
            let (c, n) = las::read(path, options.strict)?;
            notes.extend(n);
            c
        }
        Format::E57 => {
            let (c, n) = e57::read(path)?;
            notes.extend(n);
            c
        }
        Format::Ply => {
            let (c, n) = ply::read_file(path)?;
            notes.extend(n);
            c
        }
        other => {
            let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            if bytes.is_empty() {
                return Err(Error::bad_input(path, "the file is empty"));
            }
            match other {
                Format::Pcd => pcd::parse(&bytes).map_err(bad)?,
                Format::Csv => csv::parse(&bytes).map_err(bad)?,
                Format::Kitti => {
                    let mut c = kitti::parse(&bytes).map_err(bad)?;
                    if let Some(note) = kitti::attach_labels(path, &mut c)? {
                        notes.push(note);
                    }
                    c
                }
                _ => nuscenes::parse(&bytes).map_err(bad)?,
            }
        }
    };
    finish_read(&mut cloud, options, &mut notes).map_err(bad)?;
    Ok(ReadOutput {
        cloud,
        format,
        notes,
    })
}

/// Steps shared by every reader: rebuild a grid and per-scan origins from
/// `row`/`column`/`scan_index` fields, pick the intensity channel, apply a
/// user origin.
fn finish_read(
    cloud: &mut PointCloud,
    options: &ReadOptions,
    notes: &mut Vec<String>,
) -> Result<(), FormatError> {
    if cloud.grid.is_none() {
        grid_from_fields(cloud, None);
    }
    if let Some(name) = &options.intensity_field {
        cloud.select_intensity(name).map_err(FormatError)?;
    } else if cloud.intensity.is_none() {
        // The usual names, exact first, else in any case (`Intensity`).
        let exact = INTENSITY_NAMES
            .iter()
            .find(|n| cloud.field(n).is_some())
            .map(|n| n.to_string());
        let any_case = || {
            INTENSITY_NAMES.iter().find_map(|n| {
                cloud
                    .fields
                    .iter()
                    .find(|f| f.name.eq_ignore_ascii_case(n))
                    .map(|f| f.name.clone())
            })
        };
        if let Some(name) = exact.or_else(any_case) {
            cloud.select_intensity(&name).map_err(FormatError)?;
        } else if cloud.field(REFLECTIVITY).is_some() {
            // Ouster's low-bandwidth profile keeps reflectivity, not signal.
            cloud.select_intensity(REFLECTIVITY).map_err(FormatError)?;
            notes.push(
                "no intensity or signal channel: reflectivity (already range-corrected by the sensor) is taken as the intensity".into(),
            );
        }
    }
    if let Some(o) = options.origin {
        cloud.origin = SensorOrigin::Single(o);
    }
    cloud.check_lengths().map_err(FormatError)
}

pub use crate::cloud::grid_field_names;
use crate::cloud::names::{GRID_COLUMN, GRID_ROW};

/// Turns integer `grid_row`/`grid_column` (or `row`/`column`) fields into the cloud's grid. `dims`
/// gives rows × cols when the file recorded them; otherwise max + 1.
pub(crate) fn grid_from_fields(cloud: &mut PointCloud, dims: Option<(u32, u32)>) {
    let (row_name, col_name) =
        if cloud.field(GRID_ROW).is_some() && cloud.field(GRID_COLUMN).is_some() {
            (GRID_ROW, GRID_COLUMN)
        } else {
            (names::ROW, names::COLUMN)
        };
    let (Some(r), Some(c)) = (cloud.field(row_name), cloud.field(col_name)) else {
        return;
    };
    if r.data.scalar_type().is_float() || c.data.scalar_type().is_float() {
        return;
    }
    // In parallel, and a u32 field is moved, not copied: on a large
    // organized scan this pass was a tenth of reading it.
    use rayon::prelude::*;
    let indices = |data: &FieldData| {
        matches!(data, FieldData::U32(_))
            || (0..data.len())
                .into_par_iter()
                .with_min_len(1 << 14)
                .all(|i| (0.0..=u32::MAX as f64).contains(&data.get_f64(i)))
    };
    if !(indices(&r.data) && indices(&c.data)) {
        return;
    }
    let (Some(r), Some(c)) = (cloud.take_field(row_name), cloud.take_field(col_name)) else {
        return;
    };
    let index = |data: FieldData| -> Vec<u32> {
        match data {
            FieldData::U32(v) => v,
            data => (0..data.len())
                .into_par_iter()
                .with_min_len(1 << 14)
                .map(|i| data.get_f64(i) as u32)
                .collect(),
        }
    };
    let (row, col) = (index(r.data), index(c.data));
    let max_r = row.par_iter().max().map_or(0, |&m| m + 1);
    let max_c = col.par_iter().max().map_or(0, |&m| m + 1);
    let (rows, cols) = match dims {
        Some((dr, dc)) if dr >= max_r && dc >= max_c => (dr, dc),
        _ => (max_r, max_c),
    };
    cloud.grid = Some(Grid {
        rows,
        cols,
        row,
        col,
    });
}

/// Rebuilds per-scan origins from a `scan_index` field and a list of origins.
pub(crate) fn per_scan_origin(cloud: &mut PointCloud, origins: Vec<[f64; 3]>) {
    if origins.is_empty() {
        return;
    }
    let Some(f) = cloud.field(names::SCAN_INDEX) else {
        if origins.len() == 1 {
            cloud.origin = SensorOrigin::Single(origins[0]);
        }
        return;
    };
    let scan: Vec<u32> = (0..f.data.len())
        .map(|i| f.data.get_f64(i) as u32)
        .collect();
    if scan.iter().any(|&s| s as usize >= origins.len()) {
        return;
    }
    cloud.origin = SensorOrigin::PerScan { origins, scan };
}

/// Encoding for formats that have several.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Encoding {
    Ascii,
    #[default]
    Binary,
    /// PLY binary big endian.
    BinaryBigEndian,
    /// PCD binary_compressed (LZF).
    Compressed,
}

impl Encoding {
    pub fn from_name(name: &str) -> Option<Encoding> {
        match name {
            "ascii" => Some(Encoding::Ascii),
            "binary" | "binary_little_endian" => Some(Encoding::Binary),
            "binary_big_endian" => Some(Encoding::BinaryBigEndian),
            "binary_compressed" | "compressed" => Some(Encoding::Compressed),
            _ => None,
        }
    }
}

/// How to write a file.
#[derive(Clone, Debug, Default)]
pub struct WriteOptions {
    pub format: Option<Format>,
    /// PLY: ascii, binary (little endian) or binary_big_endian. PCD: ascii,
    /// binary or binary_compressed.
    pub encoding: Option<Encoding>,
}

/// Writes a cloud atomically. Returns what the format could not hold.
pub fn write(
    path: impl AsRef<Path>,
    cloud: &PointCloud,
    options: &WriteOptions,
) -> Result<Vec<String>> {
    let path = path.as_ref();
    let format = options
        .format
        .or_else(|| Format::from_path(path))
        .ok_or_else(|| {
            Error::Usage(format!(
                "{}: cannot tell the format from the file name; use --to",
                path.display()
            ))
        })?;
    cloud
        .check_lengths()
        .map_err(|m| Error::Usage(format!("{}: {m}", path.display())))?;
    let encoding = options.encoding;
    match format {
        Format::Las | Format::Laz => {
            atomic_write_file(path, |f| las::write(cloud, format == Format::Laz, f))
        }
        Format::E57 => atomic_write_file(path, |f| e57::write(cloud, f)),
        Format::Ply => atomic_write(path, |w| ply::write(cloud, encoding.unwrap_or_default(), w)),
        Format::Pcd => atomic_write(path, |w| pcd::write(cloud, encoding.unwrap_or_default(), w)),
        Format::Csv => atomic_write(path, |w| csv::write(cloud, w)),
        Format::Kitti => {
            let lost = atomic_write(path, |w| kitti::write(cloud, w))?;
            kitti::write_labels(path, cloud)?;
            Ok(lost)
        }
        Format::Nuscenes => Err(Error::Usage(format!(
            "{}: albedo reads {format} but does not write it; write kitti (.bin) or another format",
            path.display()
        ))),
    }
}

/// Runs `body` on a temporary file next to `path`, then renames it into place;
/// on error the temporary file is removed and `path` is untouched.
pub fn atomic_write<T>(
    path: &Path,
    body: impl FnOnce(&mut std::io::BufWriter<&mut std::fs::File>) -> std::io::Result<T>,
) -> Result<T> {
    let mut tmp = temp_beside(path)?;
    let value = {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
        let v = body(&mut w).map_err(|e| Error::io(path, e))?;
        w.flush().map_err(|e| Error::io(path, e))?;
        v
    };
    if is_special(path) {
        copy_into_special(tmp, path)?;
    } else {
        tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    }
    Ok(value)
}

/// Reads a cloud a chunk at a time: LAS and LAZ `chunk` points at a time
/// (each chunk with every field, the file's origins and `options`
/// applied); other formats are read whole and handed over as one chunk.
/// Returns the format and the readers' notes.
pub fn read_chunks(
    path: &Path,
    options: &ReadOptions,
    chunk: usize,
    f: &mut dyn FnMut(PointCloud) -> Result<()>,
) -> Result<(Format, Vec<String>)> {
    let format = options.format.or_else(|| Format::from_path(path));
    if !matches!(format, Some(Format::Las | Format::Laz)) {
        let read = read(path, options)?;
        f(read.cloud)?;
        return Ok((read.format, read.notes));
    }
    let mut notes = Vec::new();
    let mut first_notes = true;
    let read_notes = las::read_chunks(path, options.strict, chunk, &mut |mut cloud| {
        let mut n = Vec::new();
        finish_read(&mut cloud, options, &mut n).map_err(|e| Error::bad_input(path, e.0))?;
        if first_notes {
            notes.extend(n);
            first_notes = false;
        }
        f(cloud)
    })?;
    notes.extend(read_notes);
    Ok((format.unwrap_or(Format::Las), notes))
}

/// Whether [`read_chunks`] streams this file (LAS, LAZ) rather than
/// reading it whole.
pub fn streams(path: &Path, options: &ReadOptions) -> bool {
    matches!(
        options.format.or_else(|| Format::from_path(path)),
        Some(Format::Las | Format::Laz)
    )
}

/// The number of points of a LAS/LAZ file from its header (None for other
/// formats, which are read whole).
pub fn point_count(path: &Path, options: &ReadOptions) -> Result<Option<u64>> {
    if streams(path, options) {
        las::point_count(path).map(Some)
    } else {
        Ok(None)
    }
}

/// The x, y bounds a LAS/LAZ header states, `[x0, y0, x1, y1]` (None for
/// other formats).
pub fn header_bounds(path: &Path, options: &ReadOptions) -> Result<Option<[f64; 4]>> {
    if streams(path, options) {
        las::header_bounds(path).map(Some)
    } else {
        Ok(None)
    }
}

/// Writes a LAS/LAZ file (by `path`'s extension or `options`) from the
/// chunks `produce` passes to its sink, in order, atomically: nothing is
/// left at `path` if `produce` fails.
pub fn write_las_chunks(
    path: &Path,
    options: &WriteOptions,
    produce: impl FnOnce(&mut dyn FnMut(&PointCloud) -> Result<()>) -> Result<()>,
) -> Result<Vec<String>> {
    let format = options.format.or_else(|| Format::from_path(path));
    let compress = match format {
        Some(Format::Laz) => true,
        Some(Format::Las) => false,
        _ => {
            return Err(Error::Usage(format!(
                "{}: written chunk by chunk only as LAS or LAZ",
                path.display()
            )))
        }
    };
    let tmp = temp_beside(path)?;
    let file = tmp.as_file().try_clone().map_err(|e| Error::io(path, e))?;
    let mut file = Some(file);
    let mut writer: Option<las::ChunkWriter> = None;
    produce(&mut |chunk: &PointCloud| {
        chunk
            .check_lengths()
            .map_err(|m| Error::Usage(format!("{}: {m}", path.display())))?;
        if let Some(f) = file.take() {
            writer =
                Some(las::ChunkWriter::new(chunk, compress, f).map_err(|e| Error::io(path, e))?);
        }
        match writer.as_mut() {
            Some(w) => w.write(chunk).map_err(|e| Error::io(path, e)),
            None => Err(Error::io(path, std::io::Error::other("no writer"))),
        }
    })?;
    let lost = match writer {
        Some(w) => w.close().map_err(|e| Error::io(path, e))?,
        None => return Err(Error::bad_input(path, "nothing to write: no points")),
    };
    if is_special(path) {
        copy_into_special(tmp, path)?;
    } else {
        tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    }
    Ok(lost)
}

/// Like [`atomic_write`], for writers that need to own a seekable file.
pub fn atomic_write_file<T>(
    path: &Path,
    body: impl FnOnce(std::fs::File) -> std::io::Result<T>,
) -> Result<T> {
    let tmp = temp_beside(path)?;
    let file = tmp.as_file().try_clone().map_err(|e| Error::io(path, e))?;
    let value = body(file).map_err(|e| Error::io(path, e))?;
    if is_special(path) {
        copy_into_special(tmp, path)?;
    } else {
        tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    }
    Ok(value)
}

/// True when `path` exists and is not a regular file (a device such as
/// /dev/null or /dev/stdout, a FIFO): renaming over it would replace it.
fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// Copies a finished temporary file into a special target, then drops it.
fn copy_into_special(tmp: tempfile::NamedTempFile, path: &Path) -> Result<()> {
    let mut src = tmp.reopen().map_err(|e| Error::io(path, e))?;
    let mut dst = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    std::io::copy(&mut src, &mut dst).map_err(|e| Error::io(path, e))?;
    Ok(())
}

fn temp_beside(path: &Path) -> Result<tempfile::NamedTempFile> {
    if is_special(path) {
        return tempfile::Builder::new()
            .prefix(".albedo-")
            .suffix(".tmp")
            .tempfile()
            .map_err(|e| Error::io(path, e));
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".albedo-").suffix(".tmp");
    // Readable like any tool's output: the mode a plain create gives, which
    // the umask then trims (tempfile's default is 0600).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    builder.tempfile_in(dir).map_err(|e| Error::io(path, e))
}

/// The extra fields as (name, data) pairs, with the grid and per-scan index
/// added as `row`, `column` and `scan_index` for formats that store them as
/// ordinary fields.
pub(crate) fn flat_fields(
    cloud: &PointCloud,
    include_grid: bool,
) -> Vec<(String, std::borrow::Cow<'_, FieldData>)> {
    use std::borrow::Cow;
    let mut out: Vec<(String, Cow<'_, FieldData>)> = Vec::new();
    if let (Some(g), true) = (&cloud.grid, include_grid) {
        let (row, col) = grid_field_names(cloud);
        out.push((row.into(), Cow::Owned(FieldData::U32(g.row.clone()))));
        out.push((col.into(), Cow::Owned(FieldData::U32(g.col.clone()))));
    }
    if let SensorOrigin::PerScan { scan, .. } = &cloud.origin {
        if cloud.field(names::SCAN_INDEX).is_none() {
            out.push((
                names::SCAN_INDEX.into(),
                Cow::Owned(FieldData::U32(scan.clone())),
            ));
        }
    }
    for f in &cloud.fields {
        out.push((f.name.clone(), Cow::Borrowed(&f.data)));
    }
    out
}

/// Origins to record in a file header: one per scan.
pub(crate) fn origins_of(cloud: &PointCloud) -> Vec<[f64; 3]> {
    match &cloud.origin {
        SensorOrigin::Unknown => Vec::new(),
        SensorOrigin::Single(o) => vec![*o],
        SensorOrigin::PerScan { origins, .. } => origins.clone(),
    }
}
