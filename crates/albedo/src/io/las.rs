//! LAS 1.0–1.4 and LAZ, through the `las` crate.
//!
//! Every attribute of the point format becomes a field (classification,
//! return numbers, flags, scan angle, user data, point source id, gps time,
//! NIR), extra bytes are decoded from their VLR descriptors, and RGB becomes
//! the cloud's colour. LAS has no place for a sensor origin or a scan grid, so
//! albedo keeps them in a VLR of its own (user id `albedo`, record 1, text).

use crate::cloud::{names, Field, FieldData, Intensity, PointCloud, Rgb, ScalarType};
use crate::error::{Error, Result};
use std::io;
use std::path::Path;

const ALBEDO_VLR_USER: &str = "albedo";
const ALBEDO_VLR_RECORD: u16 = 1;
const EXTRA_BYTES_USER: &str = "LASF_Spec";
const EXTRA_BYTES_RECORD: u16 = 4;
/// The legacy "overlap" class, which LAS 1.4 moved to a flag.
const OVERLAP_CLASS: u8 = 12;

/// Standard attribute fields, by the names albedo gives them.
pub const STANDARD_FIELDS: [&str; 15] = [
    "classification",
    "return_number",
    "number_of_returns",
    "scan_direction",
    "edge_of_flight_line",
    "synthetic",
    "key_point",
    "withheld",
    "overlap",
    "scanner_channel",
    "scan_angle",
    "user_data",
    "point_source_id",
    "gps_time",
    "nir",
];

struct ExtraDescriptor {
    name: String,
    ty: Option<ScalarType>,
    size: usize,
    scale: Option<f64>,
    offset: Option<f64>,
}

mod chunks;
pub use chunks::{header_bounds, point_count, read_chunks, ChunkWriter};

fn descriptor_type(code: u8) -> Option<ScalarType> {
    Some(match code {
        1 => ScalarType::U8,
        2 => ScalarType::I8,
        3 => ScalarType::U16,
        4 => ScalarType::I16,
        5 => ScalarType::U32,
        6 => ScalarType::I32,
        7 => ScalarType::U64,
        8 => ScalarType::I64,
        9 => ScalarType::F32,
        10 => ScalarType::F64,
        _ => return None,
    })
}

fn type_code(ty: ScalarType) -> u8 {
    match ty {
        ScalarType::U8 => 1,
        ScalarType::I8 => 2,
        ScalarType::U16 => 3,
        ScalarType::I16 => 4,
        ScalarType::U32 => 5,
        ScalarType::I32 => 6,
        ScalarType::U64 => 7,
        ScalarType::I64 => 8,
        ScalarType::F32 => 9,
        ScalarType::F64 => 10,
    }
}

fn parse_descriptors(data: &[u8]) -> Vec<ExtraDescriptor> {
    data.chunks_exact(192)
        .map(|d| {
            let code = d[2];
            let options = d[3];
            let name = String::from_utf8_lossy(&d[4..36])
                .trim_end_matches('\0')
                .to_string();
            let f64_at = |at: usize| {
                let mut a = [0u8; 8];
                a.copy_from_slice(&d[at..at + 8]);
                f64::from_le_bytes(a)
            };
            let ty = descriptor_type(code);
            ExtraDescriptor {
                name,
                ty,
                size: ty.map_or(options as usize, |t| t.size()),
                scale: (options & 0x08 != 0).then(|| f64_at(112)),
                offset: (options & 0x10 != 0).then(|| f64_at(136)),
            }
        })
        .collect()
}

fn descriptor_bytes(name: &str, ty: ScalarType) -> Vec<u8> {
    let mut d = vec![0u8; 192];
    d[2] = type_code(ty);
    let n = name.len().min(32);
    d[4..4 + n].copy_from_slice(&name.as_bytes()[..n]);
    let desc = b"written by albedo";
    d[160..160 + desc.len()].copy_from_slice(desc);
    d
}

fn bad(path: &Path, e: las::Error) -> Error {
    match e {
        las::Error::Io(io) if io.kind() != io::ErrorKind::UnexpectedEof => Error::io(path, io),
        other => {
            let msg = other.to_string();
            if msg.contains("fill whole buffer") {
                Error::bad_input(
                    path,
                    "truncated: the file ends inside its header or point data",
                )
            } else {
                Error::bad_input(path, msg)
            }
        }
    }
}

/// For uncompressed LAS, the points the header promises and the records
/// the file's bytes hold, when the bytes hold fewer.
fn short_count(path: &Path, file: &mut std::fs::File, len: u64) -> Result<Option<(u64, u64)>> {
    use std::io::Seek;
    let raw = las::raw::Header::read_from(&mut *file).map_err(|e| bad(path, e))?;
    file.rewind().map_err(|e| Error::io(path, e))?;
    let compressed =
        raw.point_data_record_format & 0x80 != 0 || raw.point_data_record_format & 0x40 != 0;
    let promised = raw
        .large_file
        .map_or(raw.number_of_point_records as u64, |l| {
            l.number_of_point_records
                .max(raw.number_of_point_records as u64)
        });
    let record = raw.point_data_record_length as u64;
    if compressed || record == 0 {
        return Ok(None);
    }
    let offset = raw.offset_to_point_data as u64;
    let held = len.saturating_sub(offset) / record;
    Ok((held < promised).then_some((promised, held)))
}

/// Opens a LAS/LAZ file after checking its signature; returns it with
/// (promised, held) when an uncompressed file holds fewer points than its
/// header says.
fn open_checked(path: &Path) -> Result<(std::fs::File, Option<(u64, u64)>)> {
    use std::io::{Read, Seek};
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len == 0 {
        return Err(Error::bad_input(path, "the file is empty"));
    }
    let mut magic = [0u8; 4];
    if file.read_exact(&mut magic).is_err() || &magic != b"LASF" {
        return Err(Error::bad_input(
            path,
            "not a LAS file (no 'LASF' signature)",
        ));
    }
    file.rewind().map_err(|e| Error::io(path, e))?;
    let short = short_count(path, &mut file, len)?;
    Ok((file, short))
}

/// The point records' attributes as columns.
struct LasColumns {
    format: las::point::Format,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    intensity: Vec<u16>,
    /// The ten one-byte attributes, in the order of `STANDARD_FIELDS`.
    u8_fields: Vec<Vec<u8>>,
    scan_angle: Vec<f32>,
    user_data: Vec<u8>,
    source_id: Vec<u16>,
    gps: Vec<f64>,
    nir: Vec<u16>,
    rgb: [Vec<u16>; 3],
    extra: Vec<FieldData>,
    undocumented: Vec<Vec<u8>>,
    documented_len: usize,
    /// The number of points, for the columns' capacity.
    n: usize,
}

impl LasColumns {
    fn new(format: las::point::Format, descriptors: &[ExtraDescriptor], n: usize) -> Self {
        LasColumns {
            format,
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            intensity: Vec::with_capacity(n),
            u8_fields: (0..10).map(|_| Vec::with_capacity(n)).collect(),
            scan_angle: Vec::with_capacity(n),
            user_data: Vec::with_capacity(n),
            source_id: Vec::with_capacity(n),
            gps: Vec::with_capacity(if format.has_gps_time { n } else { 0 }),
            nir: Vec::with_capacity(if format.has_nir { n } else { 0 }),
            rgb: [Vec::new(), Vec::new(), Vec::new()],
            extra: descriptors
                .iter()
                .map(|d| FieldData::with_capacity(d.ty.unwrap_or(ScalarType::U8), n))
                .collect(),
            undocumented: Vec::new(),
            documented_len: descriptors.iter().map(|d| d.size).sum(),
            n,
        }
    }

    fn push(&mut self, p: &las::Point, descriptors: &[ExtraDescriptor]) {
        let format = self.format;
        self.x.push(p.x);
        self.y.push(p.y);
        self.z.push(p.z);
        self.intensity.push(p.intensity);
        let mut class = u8::from(p.classification);
        if !format.is_extended && p.is_overlap {
            class = OVERLAP_CLASS;
        }
        let flags = [
            class,
            p.return_number,
            p.number_of_returns,
            matches!(p.scan_direction, las::point::ScanDirection::LeftToRight) as u8,
            p.is_edge_of_flight_line as u8,
            p.is_synthetic as u8,
            p.is_key_point as u8,
            p.is_withheld as u8,
            (format.is_extended && p.is_overlap) as u8,
            p.scanner_channel,
        ];
        for (f, v) in self.u8_fields.iter_mut().zip(flags) {
            f.push(v);
        }
        self.scan_angle.push(p.scan_angle);
        self.user_data.push(p.user_data);
        self.source_id.push(p.point_source_id);
        // Every point of a format with the attribute gets a value, so the
        // columns stay as long as the cloud (a reader may leave a zero out).
        if format.has_gps_time {
            self.gps.push(p.gps_time.unwrap_or(0.0));
        }
        if format.has_nir {
            self.nir.push(p.nir.unwrap_or(0));
        }
        if let Some(c) = p.color {
            self.rgb[0].push(c.red);
            self.rgb[1].push(c.green);
            self.rgb[2].push(c.blue);
        }
        self.push_extra_bytes(&p.extra_bytes, descriptors);
    }

    fn push_extra_bytes(&mut self, extra_bytes: &[u8], descriptors: &[ExtraDescriptor]) {
        let mut at = 0;
        for (d, col) in descriptors.iter().zip(self.extra.iter_mut()) {
            let Some(bytes) = extra_bytes.get(at..at + d.size) else {
                break;
            };
            if d.ty.is_some() {
                col.push_bytes(bytes, false);
            } else if let FieldData::U8(v) = col {
                v.push(bytes.first().copied().unwrap_or(0));
            }
            at += d.size;
        }
        // Bytes no descriptor describes are kept one field per byte.
        let documented = self.documented_len;
        let rest = extra_bytes.len().saturating_sub(documented);
        if self.undocumented.len() < rest {
            let n = self.n;
            self.undocumented
                .resize_with(rest, || Vec::with_capacity(n));
        }
        for (k, col) in self.undocumented.iter_mut().enumerate() {
            col.push(extra_bytes.get(documented + k).copied().unwrap_or(0));
        }
    }

    /// The cloud: coordinates, intensity, colour and every attribute as a field.
    fn into_cloud(self, descriptors: &[ExtraDescriptor]) -> PointCloud {
        let (format, n) = (self.format, self.x.len());
        let mut cloud = PointCloud {
            x: self.x,
            y: self.y,
            z: self.z,
            intensity: Some(Intensity::from_raw(
                names::INTENSITY,
                &FieldData::U16(self.intensity),
            )),
            ..Default::default()
        };
        let [r, g, b] = self.rgb;
        if r.len() == n && n > 0 || (format.has_color && n == 0) {
            // Many writers store 8-bit colour in LAS's 16-bit channels.
            let max = r.iter().chain(&g).chain(&b).copied().max().unwrap_or(0);
            let bits = if max <= 255 { 8 } else { 16 };
            cloud.rgb = Some(Rgb { r, g, b, bits });
        }
        let mut push = |name: &str, data: FieldData| {
            cloud.fields.push(Field {
                name: name.to_string(),
                data,
            })
        };
        let flag_names = &STANDARD_FIELDS[..10];
        for (k, (name, v)) in flag_names.iter().zip(self.u8_fields).enumerate() {
            // Legacy formats have no overlap flag or scanner channel.
            if !format.is_extended && (k == 8 || k == 9) {
                continue;
            }
            push(name, FieldData::U8(v));
        }
        push("scan_angle", FieldData::F32(self.scan_angle));
        push("user_data", FieldData::U8(self.user_data));
        push("point_source_id", FieldData::U16(self.source_id));
        if format.has_gps_time {
            push("gps_time", FieldData::F64(self.gps));
        }
        if format.has_nir {
            push("nir", FieldData::U16(self.nir));
        }
        for (d, col) in descriptors.iter().zip(self.extra) {
            let data = match (d.scale, d.offset) {
                (None, None) => col,
                (s, o) => {
                    let (s, o) = (s.unwrap_or(1.0), o.unwrap_or(0.0));
                    FieldData::F64((0..col.len()).map(|i| col.get_f64(i) * s + o).collect())
                }
            };
            if data.len() == n {
                push(&d.name, data);
            }
        }
        for (k, col) in self.undocumented.into_iter().enumerate() {
            push(&format!("extra_byte_{k}"), FieldData::U8(col));
        }
        cloud
    }
}

/// What albedo recorded in its VLR: the intensity's source name and scale,
/// the scans' origins and the grid's dimensions.
fn apply_albedo_vlr(header: &las::Header, cloud: &mut PointCloud) {
    let mut origins = Vec::new();
    let mut dims = None;
    if let Some(v) = header
        .all_vlrs()
        .find(|v| v.user_id == ALBEDO_VLR_USER && v.record_id == ALBEDO_VLR_RECORD)
    {
        for line in String::from_utf8_lossy(&v.data).lines() {
            let words: Vec<&str> = line.split_ascii_whitespace().collect();
            if let (["intensity", name, scale], Some(c)) =
                (words.as_slice(), cloud.intensity.as_mut())
            {
                if let Ok(scale) = scale.parse::<f64>() {
                    if scale > 0.0 {
                        let raw = c.to_raw();
                        *c = Intensity::from_raw(name, &raw);
                        c.full_scale = scale;
                        c.kind = crate::cloud::IntensityKind::Counts;
                        c.values = (0..raw.len())
                            .map(|i| (raw.get_f64(i) / scale) as f32)
                            .collect();
                    }
                }
                continue;
            }
            if let (["intensity_normalised", name, ty, full, offset], Some(c)) =
                (words.as_slice(), cloud.intensity.as_mut())
            {
                restore_normalised(c, name, ty, full, offset);
                continue;
            }
            let w: Vec<f64> = line
                .split_ascii_whitespace()
                .skip(1)
                .filter_map(|s| s.parse().ok())
                .collect();
            match (line.split_ascii_whitespace().next(), w.as_slice()) {
                (Some("origin"), [a, b, c]) => origins.push([*a, *b, *c]),
                (Some("grid"), [r, c]) => dims = Some((*r as u32, *c as u32)),
                _ => {}
            }
        }
    }
    super::per_scan_origin(cloud, origins);
    super::grid_from_fields(cloud, dims);
}

/// An intensity albedo wrote as normalised value × 65535: the source's
/// name, type, full scale and offset back, so that its units survive.
fn restore_normalised(c: &mut Intensity, name: &str, ty: &str, full: &str, offset: &str) {
    let (Some(ty), Ok(full), Ok(offset)) = (
        ScalarType::from_name(ty),
        full.parse::<f64>(),
        offset.parse::<f64>(),
    ) else {
        return;
    };
    if !(full > 0.0 && full.is_finite() && offset.is_finite()) {
        return;
    }
    let raw = c.to_raw();
    c.values = (0..raw.len())
        .map(|i| (raw.get_f64(i) / 65535.0) as f32)
        .collect();
    c.source_name = name.to_string();
    c.source_type = ty;
    c.kind = if ty.is_float() {
        crate::cloud::IntensityKind::Float
    } else {
        crate::cloud::IntensityKind::Counts
    };
    c.full_scale = full;
    c.offset = offset;
}

/// A reader over the points the file holds, whether the header promised
/// more (and how many it holds), and the note that says so (an error if
/// `strict`).
type Opened = (las::Reader, Option<(u64, u64)>, Vec<String>);

fn open_reader(path: &Path, strict: bool) -> Result<Opened> {
    let (file, short) = open_checked(path)?;
    let mut notes = Vec::new();
    if let Some((promised, held)) = short {
        if strict {
            return Err(Error::bad_input(
                path,
                format!("header says {promised} points, data holds {held}"),
            ));
        }
        notes.push(format!(
            "{}: the header says {promised} points but the file holds {held}: read the {held} present (--strict refuses such files)",
            path.display()
        ));
    }
    let options = las::ReaderOptions::default().with_laz_parallelism(las::LazParallelism::Yes);
    let reader =
        las::Reader::with_options(io::BufReader::new(file), options).map_err(|e| bad(path, e))?;
    Ok((reader, short, notes))
}

/// Reads a LAS or LAZ file, with notes on what albedo does not keep
/// (waveform packets). A file whose header counts more points than it
/// holds is read as far as it goes, with a note, unless `strict`.
pub fn read(path: &Path, strict: bool) -> Result<(PointCloud, Vec<String>)> {
    let (mut reader, short, mut notes) = open_reader(path, strict)?;
    let header = reader.header().clone();
    let expected = short.map_or(header.number_of_points(), |(_, held)| held) as usize;
    let format = *header.point_format();
    let data = match short {
        Some((_, held)) => reader.read_points(held),
        None => reader.read_all(),
    }
    .map_err(|e| bad(path, e))?;
    if data.len() != expected {
        return Err(Error::bad_input(
            path,
            format!("header says {expected} points, data holds {}", data.len()),
        ));
    }
    let descriptors = header
        .all_vlrs()
        .find(|v| v.user_id == EXTRA_BYTES_USER && v.record_id == EXTRA_BYTES_RECORD)
        .map(|v| parse_descriptors(&v.data))
        .unwrap_or_default();
    let mut columns = LasColumns::new(format, &descriptors, data.len());
    for p in data.points() {
        columns.push(&p.map_err(|e| bad(path, e))?, &descriptors);
    }
    let mut cloud = columns.into_cloud(&descriptors);
    let t = header.transforms();
    cloud.coordinate_resolution = Some([t.x.scale, t.y.scale, t.z.scale]);
    cloud.coordinate_offset = Some([t.x.offset, t.y.offset, t.z.offset]);
    apply_albedo_vlr(&header, &mut cloud);
    if format.has_waveform {
        notes.push(
            "waveform packet descriptors (point formats 4, 5, 9, 10) are not kept".to_string(),
        );
    }
    Ok((cloud, notes))
}

fn to_las_err(e: las::Error) -> io::Error {
    io::Error::other(e)
}

type Extras<'a> = Vec<&'a (String, std::borrow::Cow<'a, FieldData>)>;

/// The point format that holds the cloud: LAS 1.2's 0–3 when it can, else
/// 1.4's 6–8 (NIR, scanner channels, classes above 31, more than 7 returns).
struct PointLayout {
    point_format: u8,
    needs_extended: bool,
    has_gps: bool,
    /// Bytes of extra fields per point.
    extra_len: usize,
    /// Intensity written in the source's counts (else normalised × 65535).
    raw_counts: bool,
}

impl PointLayout {
    fn of(cloud: &PointCloud, extras: &Extras) -> Self {
        let field = |name: &str| cloud.field(name).map(|f| &f.data);
        let max_of = |name: &str| {
            field(name).map_or(0.0, |d| {
                (0..d.len()).map(|i| d.get_f64(i)).fold(0.0, f64::max)
            })
        };
        let needs_extended = field("nir").is_some()
            || max_of("scanner_channel") > 0.0
            || max_of("classification") > 31.0
            || max_of("return_number") > 7.0
            || max_of("number_of_returns") > 7.0;
        let has_gps = field("gps_time").is_some();
        let point_format = match (needs_extended, has_gps, cloud.rgb.is_some()) {
            (true, _, false) => 6,
            (true, _, true) if field("nir").is_some() => 8,
            (true, _, true) => 7,
            (false, false, false) => 0,
            (false, true, false) => 1,
            (false, false, true) => 2,
            (false, true, true) => 3,
        };
        PointLayout {
            point_format,
            needs_extended,
            has_gps,
            extra_len: extras.iter().map(|(_, d)| d.scalar_type().size()).sum(),
            raw_counts: raw_counts_fit(cloud),
        }
    }
}

/// What LAS has no place for but albedo records in its VLR: the scans'
/// origins, the grid, and the intensity's source name and full scale.
fn albedo_note(cloud: &PointCloud) -> String {
    let mut note = String::new();
    for o in super::origins_of(cloud) {
        note += &format!("origin {} {} {}\n", o[0], o[1], o[2]);
    }
    if let Some(g) = &cloud.grid {
        note += &format!("grid {} {}\n", g.rows, g.cols);
    }
    // LAS intensity has no name or full scale; keep the source's for readers.
    if let Some(c) = &cloud.intensity {
        if integer_intensity(cloud) && c.full_scale != 65535.0 {
            note += &format!("intensity {} {}\n", c.source_name, c.full_scale);
        } else if !raw_counts_fit(cloud) {
            // Written as normalised value × 65535: how to get the source's units back.
            note += &format!(
                "intensity_normalised {} {} {} {}\n",
                c.source_name,
                c.source_type.name(),
                c.full_scale,
                c.offset
            );
        }
    }
    note
}

/// The header: version, point format, transforms, the extra-bytes VLR
/// and albedo's.
fn header_of(
    cloud: &PointCloud,
    layout: &PointLayout,
    extras: &Extras,
    compress: bool,
    lost: &mut Vec<String>,
) -> io::Result<las::Header> {
    let mut format = las::point::Format::new(layout.point_format).map_err(to_las_err)?;
    format.is_compressed = compress;
    format.extra_bytes = layout.extra_len as u16;
    let version = if layout.needs_extended || layout.extra_len > 0 {
        (1, 4)
    } else {
        (1, 2)
    };
    let mut builder = las::Builder::from(version);
    builder.point_format = format;
    builder.generating_software = "albedo".into();
    builder.transforms = transforms(cloud);
    if !extras.is_empty() {
        let mut data = Vec::with_capacity(extras.len() * 192);
        for (name, d) in extras {
            if name.len() > 32 {
                lost.push(format!(
                    "the name of extra field '{name}' is cut to 32 bytes"
                ));
            }
            data.extend(descriptor_bytes(name, d.scalar_type()));
        }
        builder.vlrs.push(las::Vlr {
            user_id: EXTRA_BYTES_USER.into(),
            record_id: EXTRA_BYTES_RECORD,
            description: "Extra bytes".into(),
            data,
        });
    }
    let note = albedo_note(cloud);
    if !note.is_empty() {
        builder.vlrs.push(las::Vlr {
            user_id: ALBEDO_VLR_USER.into(),
            record_id: ALBEDO_VLR_RECORD,
            description: "albedo origin and grid".into(),
            data: note.into_bytes(),
        });
    }
    builder.into_header().map_err(to_las_err)
}

/// Point i as a LAS record; a point with no finite position is written
/// at the offset and flagged withheld.
fn point_of(cloud: &PointCloud, i: usize, layout: &PointLayout, extras: &Extras) -> las::Point {
    let field = |name: &str| cloud.field(name).map(|f| &f.data);
    let get_u8 = |name: &str| field(name).map_or(0, |d| d.get_f64(i) as u8);
    let mut p = las::Point {
        x: cloud.x[i],
        y: cloud.y[i],
        z: cloud.z[i],
        ..Default::default()
    };
    if !cloud.is_finite(i) {
        p.x = cloud.coordinate_offset.map_or(0.0, |o| o[0]);
        p.y = cloud.coordinate_offset.map_or(0.0, |o| o[1]);
        p.z = cloud.coordinate_offset.map_or(0.0, |o| o[2]);
        p.is_withheld = true;
    }
    p.intensity = match &cloud.intensity {
        Some(c) if layout.raw_counts => c.raw(i).round().clamp(0.0, 65535.0) as u16,
        Some(c) => (c.values[i] as f64 * 65535.0).round().clamp(0.0, 65535.0) as u16,
        None => 0,
    };
    let class = get_u8("classification");
    if !layout.needs_extended && class == OVERLAP_CLASS {
        p.is_overlap = true;
        p.classification = las::point::Classification::Unclassified;
    } else {
        p.classification = las::point::Classification::new(class)
            .unwrap_or(las::point::Classification::Unclassified);
    }
    p.return_number = get_u8("return_number");
    p.number_of_returns = get_u8("number_of_returns");
    if get_u8("scan_direction") != 0 {
        p.scan_direction = las::point::ScanDirection::LeftToRight;
    }
    p.is_edge_of_flight_line = get_u8("edge_of_flight_line") != 0;
    p.is_synthetic = get_u8("synthetic") != 0;
    p.is_key_point = get_u8("key_point") != 0;
    p.is_withheld |= get_u8("withheld") != 0;
    p.is_overlap |= get_u8("overlap") != 0;
    p.scanner_channel = get_u8("scanner_channel");
    p.scan_angle = field("scan_angle").map_or(0.0, |d| d.get_f64(i) as f32);
    p.user_data = get_u8("user_data");
    p.point_source_id = field("point_source_id").map_or(0, |d| d.get_f64(i) as u16);
    if layout.has_gps || layout.needs_extended {
        p.gps_time = Some(field("gps_time").map_or(0.0, |d| d.get_f64(i)));
    }
    if let Some(c) = &cloud.rgb {
        // Values are written as they are: 8-bit colour stays 0..255, as
        // in the 8-bit LAS files it usually comes from.
        p.color = Some(las::Color::new(c.r[i], c.g[i], c.b[i]));
    }
    if layout.point_format == 8 {
        p.nir = Some(field("nir").map_or(0, |d| d.get_f64(i) as u16));
    }
    if layout.extra_len > 0 {
        let mut bytes = Vec::with_capacity(layout.extra_len);
        for (_, d) in extras {
            d.write_le(i, &mut bytes);
        }
        p.extra_bytes = bytes;
    }
    p
}

/// Writes LAS 1.2 (point formats 0–3) when that holds everything, else LAS
/// 1.4 (formats 6–8, and extra bytes for every non-standard field).
pub fn write(cloud: &PointCloud, compress: bool, file: std::fs::File) -> io::Result<Vec<String>> {
    let mut writer = ChunkWriter::new(cloud, compress, file)?;
    writer.write(cloud)?;
    writer.close()
}

fn extras_of<'a>(all_fields: &'a [(String, std::borrow::Cow<'a, FieldData>)]) -> Extras<'a> {
    all_fields
        .iter()
        .filter(|(name, _)| !STANDARD_FIELDS.contains(&name.as_str()))
        .collect()
}

/// True when the source intensity is integral and fits LAS's u16 as it is.
/// Whether the intensity's raw counts fit LAS's 16 bits as they are (the
/// points are then written in the source's counts).
fn raw_counts_fit(cloud: &PointCloud) -> bool {
    cloud
        .intensity
        .as_ref()
        .is_some_and(|c| !c.source_type.is_float() && c.full_scale <= 65535.0)
}

fn integer_intensity(cloud: &PointCloud) -> bool {
    cloud
        .intensity
        .as_ref()
        .is_some_and(|c| !c.source_type.is_float() && c.offset == 0.0 && c.full_scale <= 65535.0)
}

/// Scale and offset: the source's if it had them, else 0.1 mm (coarser
/// where the extent would overflow 32-bit integers) around the minimum.
fn transforms(cloud: &PointCloud) -> las::Vector<las::Transform> {
    let bounds = cloud.bounds().unwrap_or(([0.0; 3], [0.0; 3]));
    let axis = |k: usize| {
        let (lo, hi) = (bounds.0[k], bounds.1[k]);
        if let (Some(res), Some(off)) = (cloud.coordinate_resolution, cloud.coordinate_offset) {
            let fits =
                ((lo - off[k]) / res[k]).abs() < 2.0e9 && ((hi - off[k]) / res[k]).abs() < 2.0e9;
            if res[k] > 0.0 && fits {
                return las::Transform {
                    scale: res[k],
                    offset: off[k],
                };
            }
        }
        let offset = lo.floor();
        let mut scale = 1.0e-4;
        while (hi - offset) / scale > 2.0e9 {
            scale *= 10.0;
        }
        las::Transform { scale, offset }
    };
    las::Vector {
        x: axis(0),
        y: axis(1),
        z: axis(2),
    }
}
