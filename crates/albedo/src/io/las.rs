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

/// For uncompressed LAS, compares the points the header promises with the
/// bytes present, so the error can give both counts.
fn check_size(path: &Path, file: &mut std::fs::File, len: u64) -> Result<()> {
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
        return Ok(());
    }
    let offset = raw.offset_to_point_data as u64;
    let held = len.saturating_sub(offset) / record;
    if held < promised {
        return Err(Error::bad_input(
            path,
            format!("header says {promised} points, data holds {held}"),
        ));
    }
    Ok(())
}

/// Reads a LAS or LAZ file, with notes on what albedo does not keep
/// (waveform packets).
pub fn read(path: &Path) -> Result<(PointCloud, Vec<String>)> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len == 0 {
        return Err(Error::bad_input(path, "the file is empty"));
    }
    let mut file = file;
    {
        use std::io::{Read, Seek};
        let mut magic = [0u8; 4];
        if file.read_exact(&mut magic).is_err() || &magic != b"LASF" {
            return Err(Error::bad_input(
                path,
                "not a LAS file (no 'LASF' signature)",
            ));
        }
        file.rewind().map_err(|e| Error::io(path, e))?;
    }
    check_size(path, &mut file, len)?;
    let options = las::ReaderOptions::default().with_laz_parallelism(las::LazParallelism::Yes);
    let mut reader =
        las::Reader::with_options(io::BufReader::new(file), options).map_err(|e| bad(path, e))?;
    let header = reader.header().clone();
    let expected = header.number_of_points() as usize;
    let format = *header.point_format();
    let data = reader.read_all().map_err(|e| bad(path, e))?;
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
    let n = data.len();
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    let mut z = Vec::with_capacity(n);
    let mut intensity = Vec::with_capacity(n);
    let mut u8_fields: Vec<Vec<u8>> = (0..10).map(|_| Vec::with_capacity(n)).collect();
    let mut scan_angle = Vec::with_capacity(n);
    let mut user_data = Vec::with_capacity(n);
    let mut source_id = Vec::with_capacity(n);
    let mut gps = Vec::with_capacity(if format.has_gps_time { n } else { 0 });
    let mut nir = Vec::with_capacity(if format.has_nir { n } else { 0 });
    let (mut r, mut g, mut b) = (Vec::new(), Vec::new(), Vec::new());
    let mut extra: Vec<FieldData> = descriptors
        .iter()
        .map(|d| FieldData::with_capacity(d.ty.unwrap_or(ScalarType::U8), n))
        .collect();
    let mut undocumented: Vec<Vec<u8>> = Vec::new();
    let documented_len: usize = descriptors.iter().map(|d| d.size).sum();
    for p in data.points() {
        let p = p.map_err(|e| bad(path, e))?;
        x.push(p.x);
        y.push(p.y);
        z.push(p.z);
        intensity.push(p.intensity);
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
        for (f, v) in u8_fields.iter_mut().zip(flags) {
            f.push(v);
        }
        scan_angle.push(p.scan_angle);
        user_data.push(p.user_data);
        source_id.push(p.point_source_id);
        if let Some(t) = p.gps_time {
            gps.push(t);
        }
        if let Some(v) = p.nir {
            nir.push(v);
        }
        if let Some(c) = p.color {
            r.push(c.red);
            g.push(c.green);
            b.push(c.blue);
        }
        let mut at = 0;
        for (d, col) in descriptors.iter().zip(extra.iter_mut()) {
            let Some(bytes) = p.extra_bytes.get(at..at + d.size) else {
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
        let rest = p.extra_bytes.len().saturating_sub(documented_len);
        if undocumented.len() < rest {
            undocumented.resize_with(rest, || Vec::with_capacity(n));
        }
        for (k, col) in undocumented.iter_mut().enumerate() {
            col.push(p.extra_bytes.get(documented_len + k).copied().unwrap_or(0));
        }
    }
    let mut cloud = PointCloud {
        x,
        y,
        z,
        intensity: Some(Intensity::from_raw(
            names::INTENSITY,
            &FieldData::U16(intensity),
        )),
        ..Default::default()
    };
    let t = header.transforms();
    cloud.coordinate_resolution = Some([t.x.scale, t.y.scale, t.z.scale]);
    cloud.coordinate_offset = Some([t.x.offset, t.y.offset, t.z.offset]);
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
    for (k, (name, v)) in flag_names.iter().zip(u8_fields).enumerate() {
        // Legacy formats have no overlap flag or scanner channel.
        if !format.is_extended && (k == 8 || k == 9) {
            continue;
        }
        push(name, FieldData::U8(v));
    }
    push("scan_angle", FieldData::F32(scan_angle));
    push("user_data", FieldData::U8(user_data));
    push("point_source_id", FieldData::U16(source_id));
    if format.has_gps_time {
        push("gps_time", FieldData::F64(gps));
    }
    if format.has_nir {
        push("nir", FieldData::U16(nir));
    }
    for (d, col) in descriptors.iter().zip(extra) {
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
    for (k, col) in undocumented.into_iter().enumerate() {
        push(&format!("extra_byte_{k}"), FieldData::U8(col));
    }
    // The origin and grid albedo recorded, if any.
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
    super::per_scan_origin(&mut cloud, origins);
    super::grid_from_fields(&mut cloud, dims);
    let mut notes = Vec::new();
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

/// Writes LAS 1.2 (point formats 0–3) when that holds everything, else LAS
/// 1.4 (formats 6–8, and extra bytes for every non-standard field).
pub fn write(cloud: &PointCloud, compress: bool, file: std::fs::File) -> io::Result<Vec<String>> {
    let mut lost = Vec::new();
    let n = cloud.len();
    let field = |name: &str| cloud.field(name).map(|f| &f.data);
    let all_fields = super::flat_fields(cloud, true);
    let extras: Vec<&(String, std::borrow::Cow<'_, FieldData>)> = all_fields
        .iter()
        .filter(|(name, _)| !STANDARD_FIELDS.contains(&name.as_str()))
        .collect();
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
    let has_rgb = cloud.rgb.is_some();
    let point_format = match (needs_extended, has_gps, has_rgb) {
        (true, _, false) => 6,
        (true, _, true) if field("nir").is_some() => 8,
        (true, _, true) => 7,
        (false, false, false) => 0,
        (false, true, false) => 1,
        (false, false, true) => 2,
        (false, true, true) => 3,
    };
    let mut format = las::point::Format::new(point_format).map_err(to_las_err)?;
    format.is_compressed = compress;
    let extra_len: usize = extras.iter().map(|(_, d)| d.scalar_type().size()).sum();
    format.extra_bytes = extra_len as u16;
    let version = if needs_extended || extra_len > 0 {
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
        for (name, d) in &extras {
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
        }
    }
    if !note.is_empty() {
        builder.vlrs.push(las::Vlr {
            user_id: ALBEDO_VLR_USER.into(),
            record_id: ALBEDO_VLR_RECORD,
            description: "albedo origin and grid".into(),
            data: note.into_bytes(),
        });
    }
    let header = builder.into_header().map_err(to_las_err)?;
    let options = las::WriterOptions::default().with_laz_parallelism(las::LazParallelism::Yes);
    let mut writer =
        las::Writer::with_options(io::BufWriter::with_capacity(1 << 20, file), header, options)
            .map_err(to_las_err)?;
    let get_u8 = |name: &str, i: usize| field(name).map_or(0, |d| d.get_f64(i) as u8);
    let intensity = cloud.intensity.as_ref();
    let integer_intensity =
        intensity.is_some_and(|c| !c.source_type.is_float() && c.full_scale <= 65535.0);
    let mut invalid = 0usize;
    for i in 0..n {
        let mut p = las::Point {
            x: cloud.x[i],
            y: cloud.y[i],
            z: cloud.z[i],
            ..Default::default()
        };
        if !cloud.is_finite(i) {
            invalid += 1;
            p.x = cloud.coordinate_offset.map_or(0.0, |o| o[0]);
            p.y = cloud.coordinate_offset.map_or(0.0, |o| o[1]);
            p.z = cloud.coordinate_offset.map_or(0.0, |o| o[2]);
            p.is_withheld = true;
        }
        p.intensity = match intensity {
            Some(c) if integer_intensity => c.raw(i).round().clamp(0.0, 65535.0) as u16,
            Some(c) => (c.values[i] as f64 * 65535.0).round().clamp(0.0, 65535.0) as u16,
            None => 0,
        };
        let class = get_u8("classification", i);
        if !needs_extended && class == OVERLAP_CLASS {
            p.is_overlap = true;
            p.classification = las::point::Classification::Unclassified;
        } else {
            p.classification = las::point::Classification::new(class)
                .unwrap_or(las::point::Classification::Unclassified);
        }
        p.return_number = get_u8("return_number", i);
        p.number_of_returns = get_u8("number_of_returns", i);
        if get_u8("scan_direction", i) != 0 {
            p.scan_direction = las::point::ScanDirection::LeftToRight;
        }
        p.is_edge_of_flight_line = get_u8("edge_of_flight_line", i) != 0;
        p.is_synthetic = get_u8("synthetic", i) != 0;
        p.is_key_point = get_u8("key_point", i) != 0;
        p.is_withheld |= get_u8("withheld", i) != 0;
        p.is_overlap |= get_u8("overlap", i) != 0;
        p.scanner_channel = get_u8("scanner_channel", i);
        p.scan_angle = field("scan_angle").map_or(0.0, |d| d.get_f64(i) as f32);
        p.user_data = get_u8("user_data", i);
        p.point_source_id = field("point_source_id").map_or(0, |d| d.get_f64(i) as u16);
        if has_gps || needs_extended {
            p.gps_time = Some(field("gps_time").map_or(0.0, |d| d.get_f64(i)));
        }
        if let Some(c) = &cloud.rgb {
            // Values are written as they are: 8-bit colour stays 0..255, as
            // in the 8-bit LAS files it usually comes from.
            p.color = Some(las::Color::new(c.r[i], c.g[i], c.b[i]));
        }
        if point_format == 8 {
            p.nir = Some(field("nir").map_or(0, |d| d.get_f64(i) as u16));
        }
        if extra_len > 0 {
            let mut bytes = Vec::with_capacity(extra_len);
            for (_, d) in &extras {
                d.write_le(i, &mut bytes);
            }
            p.extra_bytes = bytes;
        }
        writer.write_point(p).map_err(to_las_err)?;
    }
    writer.close().map_err(to_las_err)?;
    if invalid > 0 {
        lost.push(format!(
            "{invalid} points with NaN or infinite coordinates (LAS cannot store them: written at the offset and flagged withheld)"
        ));
    }
    if intensity.is_some() && !integer_intensity {
        lost.push("intensity is stored as 16-bit integers (normalised value × 65535)".into());
    }
    Ok(lost)
}

/// True when the source intensity is integral and fits LAS's u16 as it is.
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
