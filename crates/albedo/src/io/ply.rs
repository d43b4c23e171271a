//! PLY: ascii, binary little endian and binary big endian, any vertex
//! properties. Other elements (faces, edges) are skipped when reading.
//!
//! albedo records what PLY has no place for in comments:
//! `comment albedo_origin x y z`, `comment albedo_scan_origin i x y z` and
//! `comment albedo_grid rows cols`.

use super::columns::{assemble, columns, decode_columns, write_rows, ColourLayout, RowEncoding};
use super::text::{parse_value, Tokens};
use crate::bail_format;
use crate::cloud::{FieldData, PointCloud, ScalarType, SensorOrigin};
use crate::error::{Error, FormatError};
use std::io::{self, Read, Write};
use std::path::Path;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum PlyFormat {
    Ascii,
    LittleEndian,
    BigEndian,
}

#[derive(Debug)]
enum Property {
    Scalar(String, ScalarType),
    /// A list: count type, item type.
    List(String, ScalarType, ScalarType),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

impl Element {
    /// Bytes of the scalar properties of one binary record.
    fn scalar_bytes(&self) -> usize {
        self.properties
            .iter()
            .map(|p| match p {
                Property::Scalar(_, t) => t.size(),
                Property::List(..) => 0,
            })
            .sum()
    }
}

fn scalar_type(name: &str) -> Option<ScalarType> {
    Some(match name {
        "char" | "int8" => ScalarType::I8,
        "uchar" | "uint8" => ScalarType::U8,
        "short" | "int16" => ScalarType::I16,
        "ushort" | "uint16" => ScalarType::U16,
        "int" | "int32" => ScalarType::I32,
        "uint" | "uint32" => ScalarType::U32,
        "float" | "float32" => ScalarType::F32,
        "double" | "float64" => ScalarType::F64,
        // Not in the PLY spec, but written by some tools (bool as one byte).
        "bool" => ScalarType::U8,
        "int64" => ScalarType::I64,
        "uint64" => ScalarType::U64,
        _ => return None,
    })
}

fn type_name(ty: ScalarType) -> &'static str {
    match ty {
        ScalarType::I8 => "char",
        ScalarType::U8 => "uchar",
        ScalarType::I16 => "short",
        ScalarType::U16 => "ushort",
        ScalarType::I32 => "int",
        ScalarType::U32 => "uint",
        ScalarType::F32 => "float",
        ScalarType::F64 => "double",
        ScalarType::I64 => "int64",
        ScalarType::U64 => "uint64",
    }
}

struct Header {
    format: PlyFormat,
    elements: Vec<Element>,
    comments: Vec<String>,
    body_start: usize,
}

fn parse_header(bytes: &[u8]) -> Result<Header, FormatError> {
    // The magic line is `ply`; some writers leave a space after it.
    let first_line = bytes.split(|&b| b == b'\n').next().unwrap_or(&[]);
    if first_line.trim_ascii() != b"ply" || first_line.len() == bytes.len() {
        bail_format!("not a PLY file (it does not start with 'ply')");
    }
    let mut pos = 0;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut comments = Vec::new();
    let mut line_no = 0;
    loop {
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            bail_format!("truncated header: no 'end_header' line");
        };
        let raw = &bytes[pos..pos + len];
        pos += len + 1;
        line_no += 1;
        let line = std::str::from_utf8(raw)
            .map_err(|_| FormatError::new(format!("header line {line_no} is not text")))?
            .trim_end_matches('\r');
        let mut words = line.split_ascii_whitespace();
        match words.next() {
            None | Some("ply") => {}
            Some("end_header") => break,
            Some("format") => {
                format = Some(match words.next() {
                    Some("ascii") => PlyFormat::Ascii,
                    Some("binary_little_endian") => PlyFormat::LittleEndian,
                    Some("binary_big_endian") => PlyFormat::BigEndian,
                    other => bail_format!("unknown PLY format '{}'", other.unwrap_or("")),
                })
            }
            Some("comment") | Some("obj_info") => {
                comments.push(line.split_once(' ').map_or("", |x| x.1).to_string())
            }
            Some("element") => {
                let name = words.next().unwrap_or("").to_string();
                let count = words
                    .next()
                    .and_then(|c| c.parse::<usize>().ok())
                    .ok_or_else(|| {
                        FormatError::new(format!("element '{name}' has no valid count"))
                    })?;
                elements.push(Element {
                    name,
                    count,
                    properties: Vec::new(),
                });
            }
            Some("property") => {
                let Some(element) = elements.last_mut() else {
                    bail_format!("property before any element on header line {line_no}");
                };
                let kind = words.next().unwrap_or("");
                let prop = if kind == "list" {
                    let count_ty = words.next().unwrap_or("");
                    let item_ty = words.next().unwrap_or("");
                    let name = words.next().unwrap_or("").to_string();
                    let (Some(c), Some(t)) = (scalar_type(count_ty), scalar_type(item_ty)) else {
                        bail_format!(
                            "unknown property type in list '{name}': '{count_ty} {item_ty}'"
                        );
                    };
                    if c.is_float() {
                        bail_format!("list '{name}' has a float count type");
                    }
                    Property::List(name, c, t)
                } else {
                    let name = words.next().unwrap_or("").to_string();
                    let Some(t) = scalar_type(kind) else {
                        bail_format!("unknown property type '{kind}' for '{name}'");
                    };
                    Property::Scalar(name, t)
                };
                element.properties.push(prop);
            }
            Some(other) => bail_format!("unexpected header line {line_no}: '{other}'"),
        }
    }
    let Some(format) = format else {
        bail_format!("header has no 'format' line");
    };
    Ok(Header {
        format,
        elements,
        comments,
        body_start: pos,
    })
}

/// Bytes taken by one record of a binary element whose lists start at `at`.
fn binary_record_len(
    element: &Element,
    data: &[u8],
    at: usize,
    big_endian: bool,
) -> Result<usize, FormatError> {
    let mut len = 0;
    for p in &element.properties {
        match p {
            Property::Scalar(_, t) => len += t.size(),
            Property::List(name, c, t) => {
                let start = at + len;
                let Some(raw) = data.get(start..start + c.size()) else {
                    bail_format!("truncated data in element '{}'", element.name);
                };
                let mut one = FieldData::with_capacity(*c, 1);
                one.push_bytes(raw, big_endian);
                let count = one.get_f64(0);
                if count < 0.0 {
                    bail_format!("negative list length in '{name}'");
                }
                len += c.size() + (count as usize).saturating_mul(t.size());
            }
        }
    }
    Ok(len)
}

/// The most header bytes looked at before giving up on reading in chunks.
const HEADER_PROBE_BYTES: u64 = 1 << 20;
/// Records decoded per chunk of a binary body (a few MB: the columns are
/// filled in parallel, one a task, while the chunk stays in cache).
const ROWS_PER_READ: usize = 1 << 16;
/// Records decoded at a time by one thread, every column of its group in
/// turn (about 16 KB of a 32-byte record: inside the L1 cache).
const BLOCK_ROWS: usize = 512;

/// Reads a PLY file. A binary file whose first element is the vertex
/// element, every property a scalar, is read in chunks of records straight
/// into its columns, so the file is never held in memory beside the cloud
/// (a 2M-point k_d map is 112 MB); any other file is read whole and parsed.
pub fn read_file(path: &Path) -> crate::Result<(PointCloud, Vec<String>)> {
    let io_error = |e| Error::io(path, e);
    let mut file = std::fs::File::open(path).map_err(io_error)?;
    let size = file.metadata().map_err(io_error)?.len();
    let mut bytes = Vec::new();
    (&mut file)
        .take(HEADER_PROBE_BYTES)
        .read_to_end(&mut bytes)
        .map_err(io_error)?;
    if let Some((header, stride)) = chunkable(&bytes, size) {
        let cols = read_vertices_in_chunks(&header, stride, &bytes, &mut file).map_err(io_error)?;
        return finish(&header, cols).map_err(|e| Error::bad_input(path, e.0));
    }
    file.read_to_end(&mut bytes).map_err(io_error)?;
    if bytes.is_empty() {
        return Err(Error::bad_input(path, "the file is empty"));
    }
    parse_with_notes(&bytes).map_err(|e| Error::bad_input(path, e.0))
}

/// The header and record size of a binary file that starts with its
/// vertex element of scalars and holds all of its records; None for
/// anything the whole-file parser must see (it also words the errors).
fn chunkable(head: &[u8], file_size: u64) -> Option<(Header, usize)> {
    let header = parse_header(head).ok()?;
    let vertex = header.elements.first().filter(|e| e.name == "vertex")?;
    let scalars = vertex
        .properties
        .iter()
        .all(|p| matches!(p, Property::Scalar(..)));
    if header.format == PlyFormat::Ascii || vertex.properties.is_empty() || !scalars {
        return None;
    }
    let stride = vertex.scalar_bytes();
    let body = vertex.count.checked_mul(stride)? as u64;
    (file_size >= (header.body_start as u64).checked_add(body)?).then_some((header, stride))
}

/// The vertex columns, decoded chunk by chunk: the header probe's bytes
/// past the header first, then the rest of the file.
fn read_vertices_in_chunks(
    header: &Header,
    stride: usize,
    probe: &[u8],
    file: &mut std::fs::File,
) -> io::Result<Vec<(String, FieldData)>> {
    use rayon::prelude::*;
    let big = header.format == PlyFormat::BigEndian;
    let Some(vertex) = header.elements.first() else {
        return Ok(Vec::new());
    };
    let n = vertex.count;
    let layout = scalar_layout(vertex);
    // Float coordinates go straight into the cloud's f64 columns (no f32
    // column to convert and drop).
    let widened =
        |name: &str, t: ScalarType| t == ScalarType::F32 && ["x", "y", "z"].contains(&name);
    let mut cols: Vec<(String, FieldData)> = layout
        .iter()
        .map(|(name, _, t)| {
            let t = if widened(name, *t) {
                ScalarType::F64
            } else {
                *t
            };
            (name.clone(), FieldData::with_capacity(t, n))
        })
        .collect();
    let mut pending = probe.get(header.body_start..).unwrap_or_default().to_vec();
    let remaining = n.saturating_mul(stride).saturating_sub(pending.len());
    let mut body = file.take(remaining as u64);
    let mut done = 0;
    while done < n {
        let rows = ROWS_PER_READ.min(n - done);
        let need = rows * stride;
        let have = pending.len();
        if have < need {
            pending.resize(need, 0);
            body.read_exact(&mut pending[have..])?;
        }
        let chunk = &pending[..need];
        // The columns in one group per thread, each group walking the
        // chunk in blocks that fit the L1 cache: a record's bytes come from
        // memory once per group, not once per column (a record is about a
        // cache line, so a pass per column read the whole chunk each time).
        let group = cols
            .len()
            .div_ceil(rayon::current_num_threads().max(1))
            .max(1);
        cols.par_chunks_mut(group)
            .zip(layout.par_chunks(group))
            .for_each(|(cols, layout)| {
                for (b, block) in chunk.chunks(BLOCK_ROWS * stride).enumerate() {
                    let rows = BLOCK_ROWS.min(rows - b * BLOCK_ROWS);
                    for ((_, col), (name, at, t)) in cols.iter_mut().zip(layout) {
                        match col {
                            FieldData::F64(v) if widened(name, *t) => {
                                extend_widened(v, block, rows, stride, *at, big)
                            }
                            col => col.extend_from_records(block, rows, stride, *at, big),
                        }
                    }
                }
            });
        pending.drain(..need);
        done += rows;
    }
    Ok(cols)
}

/// Appends `rows` f32 values out of fixed-size records, as f64.
fn extend_widened(
    v: &mut Vec<f64>,
    records: &[u8],
    rows: usize,
    stride: usize,
    at: usize,
    big: bool,
) {
    let values = records.get(at..).unwrap_or_default().chunks(stride.max(1));
    let value = |r: &[u8]| -> Option<f64> {
        let bytes: [u8; 4] = r.get(..4)?.try_into().ok()?;
        Some(f64::from(if big {
            f32::from_be_bytes(bytes)
        } else {
            f32::from_le_bytes(bytes)
        }))
    };
    // The chunk holds every record whole; a short one would still keep
    // its place (NaN: not a measurement).
    v.extend(values.take(rows).map(|r| value(r).unwrap_or(f64::NAN)));
}

pub fn parse(bytes: &[u8]) -> Result<PointCloud, FormatError> {
    parse_with_notes(bytes).map(|(c, _)| c)
}

/// Like [`parse`], with notes on what was not read (faces, edges).
pub fn parse_with_notes(bytes: &[u8]) -> Result<(PointCloud, Vec<String>), FormatError> {
    let header = parse_header(bytes)?;
    if header.elements.is_empty() {
        // A header that declares nothing holds no points: an empty cloud.
        let cloud = assemble(vec![
            ("x".into(), FieldData::F32(Vec::new())),
            ("y".into(), FieldData::F32(Vec::new())),
            ("z".into(), FieldData::F32(Vec::new())),
        ])?;
        return Ok((
            cloud,
            vec!["the PLY header declares no elements: 0 points".into()],
        ));
    }
    let Some(vertex_index) = header.elements.iter().position(|e| e.name == "vertex") else {
        bail_format!("no vertex element (a PLY with faces only holds no points)");
    };
    let vertex = &header.elements[vertex_index];
    if let Some(Property::List(name, ..)) = vertex
        .properties
        .iter()
        .find(|p| matches!(p, Property::List(..)))
    {
        bail_format!("vertex list property '{name}' is not supported");
    }
    if vertex.properties.is_empty() {
        bail_format!("the vertex element has no properties");
    }
    let body = &bytes[header.body_start..];
    let cols = match header.format {
        PlyFormat::Ascii => ascii_vertices(&header, vertex_index, body)?,
        PlyFormat::LittleEndian | PlyFormat::BigEndian => {
            binary_vertices(&header, vertex_index, body)?
        }
    };
    finish(&header, cols)
}

/// The cloud from its vertex columns and the header's comments, with a
/// note for every other element (not points, not read).
fn finish(
    header: &Header,
    cols: Vec<(String, FieldData)>,
) -> Result<(PointCloud, Vec<String>), FormatError> {
    let mut cloud = assemble(cols)?;
    apply_comments(&mut cloud, &header.comments);
    let notes = header
        .elements
        .iter()
        .filter(|e| e.name != "vertex" && e.count > 0)
        .map(|e| format!("{} '{}' records (not points) are not read", e.count, e.name))
        .collect();
    Ok((cloud, notes))
}

/// The vertex element's columns from ascii data.
fn ascii_vertices(
    header: &Header,
    vertex_index: usize,
    body: &[u8],
) -> Result<Vec<(String, FieldData)>, FormatError> {
    let vertex = &header.elements[vertex_index];
    let n = vertex.count;
    let mut cols: Vec<(String, FieldData)> = Vec::new();
    let text = std::str::from_utf8(body).map_err(|_| FormatError::new("ascii data is not text"))?;
    let mut tokens = Tokens::new(text);
    // Skip the elements before the vertices, line by line.
    for e in &header.elements[..vertex_index] {
        for _ in 0..e.count {
            if !tokens.skip_line() {
                bail_format!("truncated data in element '{}'", e.name);
            }
        }
    }
    let types: Vec<ScalarType> = vertex
        .properties
        .iter()
        .map(|p| match p {
            Property::Scalar(_, t) | Property::List(_, _, t) => *t,
        })
        .collect();
    let mut data: Vec<FieldData> = types
        .iter()
        .map(|&t| FieldData::with_capacity(t, n.min(text.len() / (2 * types.len().max(1)) + 1)))
        .collect();
    for i in 0..n {
        for (col, ty) in data.iter_mut().zip(&types) {
            let Some(tok) = tokens.next() else {
                bail_format!("header says {n} vertices, data holds {i}");
            };
            parse_value(tok, *ty, col).map_err(|e| FormatError::new(format!("vertex {i}: {e}")))?;
        }
    }
    for (p, d) in vertex.properties.iter().zip(data) {
        if let Property::Scalar(name, _) = p {
            cols.push((name.clone(), d));
        }
    }
    Ok(cols)
}

/// (name, byte offset, type) of each scalar property of a fixed-size record.
fn scalar_layout(e: &Element) -> Vec<(String, usize, ScalarType)> {
    let mut layout = Vec::new();
    let mut offset = 0;
    for p in &e.properties {
        if let Property::Scalar(name, t) = p {
            layout.push((name.clone(), offset, *t));
            offset += t.size();
        }
    }
    layout
}

/// The vertex element's columns from binary data (either byte order).
fn binary_vertices(
    header: &Header,
    vertex_index: usize,
    body: &[u8],
) -> Result<Vec<(String, FieldData)>, FormatError> {
    let vertex = &header.elements[vertex_index];
    let n = vertex.count;
    let mut cols: Vec<(String, FieldData)> = Vec::new();
    let big = header.format == PlyFormat::BigEndian;
    let mut at = 0usize;
    for e in &header.elements[..vertex_index] {
        let has_lists = e.properties.iter().any(|p| matches!(p, Property::List(..)));
        if has_lists {
            for _ in 0..e.count {
                at = at.saturating_add(binary_record_len(e, body, at, big)?);
                if at > body.len() {
                    bail_format!("truncated data in element '{}'", e.name);
                }
            }
        } else {
            // Fixed-size records: skip them at once (a count of 10^18
            // empty records must not take 10^18 steps).
            at = at.saturating_add(e.count.saturating_mul(e.scalar_bytes()));
            if at > body.len() {
                bail_format!("truncated data in element '{}'", e.name);
            }
        }
    }
    if at > body.len() {
        bail_format!("truncated data before the vertex element");
    }
    let stride = vertex.scalar_bytes();
    let available = body.len().saturating_sub(at) / stride.max(1);
    if available < n {
        bail_format!("header says {n} vertices, data holds {available}");
    }
    let data = &body[at..];
    cols.extend(decode_columns(data, n, stride, &scalar_layout(vertex), big));
    Ok(cols)
}

/// A triangle mesh from a PLY: the vertex positions and the faces
/// (`vertex_indices` or `vertex_index` lists), polygons split into fans.
pub fn parse_mesh(bytes: &[u8]) -> Result<super::mesh::Mesh, FormatError> {
    let header = parse_header(bytes)?;
    let body = &bytes[header.body_start..];
    let big = header.format == PlyFormat::BigEndian;
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut tokens = match header.format {
        PlyFormat::Ascii => Some(Tokens::new(
            std::str::from_utf8(body).map_err(|_| FormatError::new("ascii data is not text"))?,
        )),
        _ => None,
    };
    let mut at = 0usize;
    // Reads one value of type `ty`, from text or bytes.
    let mut read = |ty: ScalarType, tokens: &mut Option<Tokens<'_>>| -> Result<f64, FormatError> {
        if let Some(t) = tokens.as_mut() {
            let tok = t.next().ok_or_else(|| FormatError::new("truncated data"))?;
            return super::text::parse_f64(tok)
                .ok_or_else(|| FormatError::new(format!("'{tok}' is not a number")));
        }
        let Some(raw) = body.get(at..at + ty.size()) else {
            bail_format!("truncated data");
        };
        at += ty.size();
        let mut one = FieldData::with_capacity(ty, 1);
        one.push_bytes(raw, big);
        Ok(one.get_f64(0))
    };
    for e in &header.elements {
        let is_vertex = e.name == "vertex";
        let is_face = e.name == "face";
        for _ in 0..e.count {
            let mut xyz = [f64::NAN; 3];
            for p in &e.properties {
                match p {
                    Property::Scalar(name, ty) => {
                        let v = read(*ty, &mut tokens)?;
                        if is_vertex {
                            match name.as_str() {
                                "x" => xyz[0] = v,
                                "y" => xyz[1] = v,
                                "z" => xyz[2] = v,
                                _ => {}
                            }
                        }
                    }
                    Property::List(name, count_ty, item_ty) => {
                        let count = read(*count_ty, &mut tokens)?;
                        if !(0.0..=1.0e6).contains(&count) {
                            bail_format!("list '{name}' has {count} items");
                        }
                        let mut items = Vec::with_capacity(count as usize);
                        for _ in 0..count as usize {
                            items.push(read(*item_ty, &mut tokens)?);
                        }
                        if is_face && (name == "vertex_indices" || name == "vertex_index") {
                            for k in 1..items.len().saturating_sub(1) {
                                let tri = [items[0], items[k], items[k + 1]];
                                if tri.iter().any(|&v| v < 0.0 || v > u32::MAX as f64) {
                                    bail_format!("face index out of range: {tri:?}");
                                }
                                triangles.push(tri.map(|v| v as u32));
                            }
                        }
                    }
                }
            }
            if is_vertex {
                vertices.push(xyz);
            }
        }
    }
    Ok((vertices, triangles))
}

fn parse_floats<const N: usize>(words: &[&str]) -> Option<[f64; N]> {
    if words.len() != N {
        return None;
    }
    let mut out = [0.0; N];
    for (o, w) in out.iter_mut().zip(words) {
        *o = w.parse().ok()?;
    }
    Some(out)
}

fn apply_comments(cloud: &mut PointCloud, comments: &[String]) {
    let mut scan_origins: Vec<(usize, [f64; 3])> = Vec::new();
    let mut dims = None;
    for c in comments {
        let words: Vec<&str> = c.split_ascii_whitespace().collect();
        match words.first().copied() {
            Some("albedo_origin") => {
                if let Some(o) = parse_floats::<3>(&words[1..]) {
                    cloud.origin = SensorOrigin::Single(o);
                }
            }
            Some("albedo_scan_origin") => {
                if let Some([i, x, y, z]) = parse_floats::<4>(&words[1..]) {
                    scan_origins.push((i as usize, [x, y, z]));
                }
            }
            Some("albedo_grid") => {
                if let Some([r, c]) = parse_floats::<2>(&words[1..]) {
                    dims = Some((r as u32, c as u32));
                }
            }
            _ => {}
        }
    }
    if !scan_origins.is_empty() {
        scan_origins.sort_by_key(|s| s.0);
        super::per_scan_origin(cloud, scan_origins.into_iter().map(|s| s.1).collect());
    }
    super::grid_from_fields(cloud, dims);
}

/// Writes a PLY file with one `vertex` element holding every channel.
pub fn write<W: Write>(
    cloud: &PointCloud,
    encoding: super::Encoding,
    w: &mut W,
) -> io::Result<Vec<String>> {
    let format = match encoding {
        super::Encoding::Ascii => PlyFormat::Ascii,
        super::Encoding::BinaryBigEndian => PlyFormat::BigEndian,
        _ => PlyFormat::LittleEndian,
    };
    let cols = columns(cloud, ColourLayout::Separate, true);
    let mut head = String::from("ply\n");
    head += match format {
        PlyFormat::Ascii => "format ascii 1.0\n",
        PlyFormat::LittleEndian => "format binary_little_endian 1.0\n",
        PlyFormat::BigEndian => "format binary_big_endian 1.0\n",
    };
    head += "comment written by albedo\n";
    match &cloud.origin {
        SensorOrigin::Unknown => {}
        SensorOrigin::Single([x, y, z]) => head += &format!("comment albedo_origin {x} {y} {z}\n"),
        SensorOrigin::PerScan { origins, .. } => {
            for (i, [x, y, z]) in origins.iter().enumerate() {
                head += &format!("comment albedo_scan_origin {i} {x} {y} {z}\n");
            }
        }
    }
    if let Some(g) = &cloud.grid {
        head += &format!("comment albedo_grid {} {}\n", g.rows, g.cols);
    }
    head += &format!("element vertex {}\n", cloud.len());
    for c in &cols {
        head += &format!("property {} {}\n", type_name(c.scalar_type()), c.name);
    }
    head += "end_header\n";
    w.write_all(head.as_bytes())?;
    let encoding = match format {
        PlyFormat::Ascii => RowEncoding::Text(' '),
        PlyFormat::LittleEndian => RowEncoding::LittleEndian,
        PlyFormat::BigEndian => RowEncoding::BigEndian,
    };
    write_rows(&cols, cloud.len(), encoding, w)?;
    Ok(Vec::new())
}

#[cfg(test)]
mod tests;
