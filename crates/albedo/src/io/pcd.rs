//! PCD v0.5–0.7: ascii, binary and binary_compressed (LZF, column-wise),
//! VIEWPOINT and organized (WIDTH × HEIGHT) clouds.
//!
//! Fields with COUNT > 1 become `name_0`, `name_1`, ...; PCL's `_` padding
//! fields hold no data and are skipped. A packed `rgb`/`rgba` field becomes
//! the cloud's colour.

use super::columns::{assemble, columns, decode_column, write_rows, ColourLayout, RowEncoding};
use super::text::{parse_value, Tokens};
use crate::bail_format;
use crate::cloud::{FieldData, Grid, PointCloud, Rgb, ScalarType, SensorOrigin};
use crate::error::FormatError;
use std::io::{self, Write};

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum DataKind {
    Ascii,
    Binary,
    Compressed,
}

struct PcdField {
    name: String,
    ty: ScalarType,
    count: usize,
}

struct Header {
    fields: Vec<PcdField>,
    width: usize,
    height: usize,
    points: usize,
    viewpoint: Option<[f64; 7]>,
    data: DataKind,
    body_start: usize,
}

fn field_type(kind: &str, size: &str) -> Option<ScalarType> {
    Some(match (kind, size) {
        ("I", "1") => ScalarType::I8,
        ("I", "2") => ScalarType::I16,
        ("I", "4") => ScalarType::I32,
        ("I", "8") => ScalarType::I64,
        ("U", "1") => ScalarType::U8,
        ("U", "2") => ScalarType::U16,
        ("U", "4") => ScalarType::U32,
        ("U", "8") => ScalarType::U64,
        ("F", "4") => ScalarType::F32,
        ("F", "8") => ScalarType::F64,
        _ => return None,
    })
}

fn type_code(ty: ScalarType) -> (&'static str, usize) {
    let kind = match ty {
        ScalarType::I8 | ScalarType::I16 | ScalarType::I32 | ScalarType::I64 => "I",
        ScalarType::U8 | ScalarType::U16 | ScalarType::U32 | ScalarType::U64 => "U",
        ScalarType::F32 | ScalarType::F64 => "F",
    };
    (kind, ty.size())
}

/// The header's lines as read, before they are checked against each other.
#[derive(Default)]
struct RawHeader {
    names: Vec<String>,
    sizes: Vec<String>,
    types: Vec<String>,
    counts: Vec<usize>,
    width: Option<usize>,
    height: Option<usize>,
    points: Option<usize>,
    viewpoint: Option<[f64; 7]>,
    data: Option<DataKind>,
    seen_any: bool,
}

impl RawHeader {
    /// Takes one header line (not blank, not a comment).
    fn take(&mut self, line: &str) -> Result<(), FormatError> {
        let mut words = line.split_ascii_whitespace();
        let key = words.next().unwrap_or("");
        let rest: Vec<&str> = words.collect();
        let words = || rest.iter().map(|s| s.to_string()).collect();
        let number = |what: &str| -> Result<usize, FormatError> {
            rest.first()
                .and_then(|w| w.parse::<usize>().ok())
                .ok_or_else(|| {
                    FormatError::new(format!("{what} is not a count: '{}'", rest.join(" ")))
                })
        };
        match key {
            "VERSION" => {}
            "FIELDS" | "COLUMNS" => self.names = words(),
            "SIZE" => self.sizes = words(),
            "TYPE" => self.types = words(),
            "COUNT" => {
                self.counts = rest
                    .iter()
                    .map(|s| s.parse::<usize>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| {
                        FormatError::new(format!(
                            "COUNT is not a list of counts: '{}'",
                            rest.join(" ")
                        ))
                    })?
            }
            "WIDTH" => self.width = Some(number("WIDTH")?),
            "HEIGHT" => self.height = Some(number("HEIGHT")?),
            "POINTS" => self.points = Some(number("POINTS")?),
            "VIEWPOINT" => {
                let v: Vec<f64> = rest.iter().filter_map(|s| s.parse().ok()).collect();
                let Ok(a) = <[f64; 7]>::try_from(v.as_slice()) else {
                    bail_format!("VIEWPOINT needs 7 numbers, has '{}'", rest.join(" "));
                };
                self.viewpoint = Some(a);
            }
            "DATA" => {
                self.data = Some(match rest.first().copied() {
                    Some("ascii") => DataKind::Ascii,
                    Some("binary") => DataKind::Binary,
                    Some("binary_compressed") => DataKind::Compressed,
                    other => bail_format!("unknown DATA kind '{}'", other.unwrap_or("")),
                })
            }
            _ if !self.seen_any => bail_format!("not a PCD file (first header line is '{line}')"),
            _ => bail_format!("unknown header line '{line}'"),
        }
        self.seen_any = true;
        Ok(())
    }

    /// The fields, their FIELDS, SIZE, TYPE and COUNT lines checked against
    /// each other.
    fn fields(&mut self) -> Result<Vec<PcdField>, FormatError> {
        let names = &self.names;
        if names.is_empty() {
            bail_format!("header has no FIELDS line");
        }
        if self.counts.is_empty() {
            self.counts = vec![1; names.len()];
        }
        let (sizes, types, counts) = (&self.sizes, &self.types, &self.counts);
        if sizes.len() != names.len() || types.len() != names.len() || counts.len() != names.len() {
            bail_format!(
                "header lists {} FIELDS but {} SIZE, {} TYPE and {} COUNT entries",
                names.len(),
                sizes.len(),
                types.len(),
                counts.len()
            );
        }
        // PCL's widest descriptors (SHOT) have a few hundred elements.
        const MAX_ELEMENTS: usize = 1 << 16;
        if counts
            .iter()
            .try_fold(0usize, |a, &c| a.checked_add(c))
            .is_none_or(|t| t > MAX_ELEMENTS)
        {
            bail_format!("COUNT asks for more than {MAX_ELEMENTS} values per point");
        }
        let mut fields = Vec::with_capacity(names.len());
        for (((name, ty), size), &count) in names.iter().zip(types).zip(sizes).zip(counts) {
            let Some(t) = field_type(ty, size) else {
                bail_format!("unknown field type for '{name}': TYPE {ty} SIZE {size}");
            };
            fields.push(PcdField {
                name: name.clone(),
                ty: t,
                count,
            });
        }
        Ok(fields)
    }
}

fn parse_header(bytes: &[u8]) -> Result<Header, FormatError> {
    let mut pos = 0;
    let mut raw = RawHeader::default();
    while raw.data.is_none() {
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            if raw.seen_any {
                bail_format!("truncated header: no DATA line");
            }
            bail_format!("not a PCD file (no header lines)");
        };
        let line = &bytes[pos..pos + len];
        pos += len + 1;
        let Ok(line) = std::str::from_utf8(line) else {
            bail_format!("not a PCD file (the header is not text)");
        };
        let line = line.trim();
        if !line.is_empty() && !line.starts_with('#') {
            raw.take(line)?;
        }
    }
    let fields = raw.fields()?;
    let width = raw
        .width
        .ok_or_else(|| FormatError::new("header has no WIDTH"))?;
    let height = raw.height.unwrap_or(1);
    let points = raw.points.unwrap_or(width.saturating_mul(height));
    if width.checked_mul(height) != Some(points) {
        bail_format!("WIDTH {width} × HEIGHT {height} does not match POINTS {points}");
    }
    Ok(Header {
        fields,
        width,
        height,
        points,
        viewpoint: raw.viewpoint,
        data: raw.data.unwrap_or(DataKind::Ascii),
        body_start: pos,
    })
}

fn read_u32(b: &[u8], at: usize) -> Option<usize> {
    let s = b.get(at..at + 4)?;
    Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize)
}

pub fn parse(bytes: &[u8]) -> Result<PointCloud, FormatError> {
    let h = parse_header(bytes)?;
    let n = h.points;
    let body = &bytes[h.body_start..];
    // Each (field, element) becomes one column: (name, type, byte offset in a record).
    let mut layout: Vec<(String, ScalarType, usize, bool)> = Vec::new();
    let mut offset = 0;
    for f in &h.fields {
        for k in 0..f.count {
            let name = if f.count == 1 {
                f.name.clone()
            } else {
                format!("{}_{k}", f.name)
            };
            layout.push((name, f.ty, offset, f.name == "_"));
            offset += f.ty.size();
        }
    }
    let record = offset;
    if layout.is_empty() {
        bail_format!("header describes no values per point (all COUNTs are 0)");
    }
    let mut cols: Vec<(String, FieldData)> = Vec::new();
    match h.data {
        DataKind::Ascii => {
            let text = std::str::from_utf8(body)
                .map_err(|_| FormatError::new("ascii data is not text"))?;
            let mut tokens = Tokens::new(text);
            let mut data: Vec<FieldData> = layout
                .iter()
                .map(|l| {
                    FieldData::with_capacity(l.1, n.min(text.len() / (2 * layout.len().max(1)) + 1))
                })
                .collect();
            for i in 0..n {
                for (col, l) in data.iter_mut().zip(&layout) {
                    let Some(tok) = tokens.next() else {
                        bail_format!("header says {n} points, data holds {i}");
                    };
                    parse_value(tok, l.1, col)
                        .map_err(|e| FormatError::new(format!("point {i}: {e}")))?;
                }
            }
            for (l, d) in layout.iter().zip(data) {
                if !l.3 {
                    cols.push((l.0.clone(), d));
                }
            }
        }
        DataKind::Binary => {
            let available = body.len() / record.max(1);
            if available < n {
                bail_format!("header says {n} points, data holds {available}");
            }
            for l in layout.iter().filter(|l| !l.3) {
                cols.push((l.0.clone(), decode_column(body, n, record, l.2, l.1, false)));
            }
        }
        DataKind::Compressed => {
            let (Some(packed), Some(unpacked)) = (read_u32(body, 0), read_u32(body, 4)) else {
                bail_format!("truncated data: no compressed sizes");
            };
            let expected = n.saturating_mul(record);
            if unpacked != expected {
                bail_format!("header says {n} points ({expected} bytes), compressed data holds {unpacked} bytes");
            }
            // LZF expands at most 264 bytes per 2 input bytes: refuse before allocating.
            if unpacked > packed.saturating_mul(133) + 64 {
                bail_format!("compressed data of {packed} bytes cannot expand to {unpacked} bytes");
            }
            let Some(src) = body.get(8..8usize.saturating_add(packed)) else {
                bail_format!(
                    "truncated data: {packed} compressed bytes promised, {} present",
                    body.len().saturating_sub(8)
                );
            };
            let raw = super::lzf::decompress(src, unpacked)?;
            // Column-wise: all values of one field element, then the next.
            let mut start = 0;
            for l in &layout {
                let size = l.1.size();
                if !l.3 {
                    let slab = &raw[start..start + n * size];
                    cols.push((l.0.clone(), decode_column(slab, n, size, 0, l.1, false)));
                }
                start += n * size;
            }
        }
    }
    let packed_rgb = ["rgb", "rgba"].iter().find_map(|name| {
        cols.iter()
            .position(|(c, d)| c == name && d.scalar_type().size() == 4)
    });
    let rgb = packed_rgb.map(|i| cols.remove(i).1);
    let mut cloud = assemble(cols)?;
    if let Some(packed) = rgb {
        let bits = |i: usize| -> u32 {
            match &packed {
                FieldData::F32(v) => v[i].to_bits(),
                other => other.get_f64(i) as u32,
            }
        };
        let n = packed.len();
        cloud.rgb = Some(Rgb {
            r: (0..n).map(|i| ((bits(i) >> 16) & 0xff) as u16).collect(),
            g: (0..n).map(|i| ((bits(i) >> 8) & 0xff) as u16).collect(),
            b: (0..n).map(|i| (bits(i) & 0xff) as u16).collect(),
            bits: 8,
        });
    }
    if h.height > 1 {
        cloud.grid = Some(Grid::dense(h.height as u32, h.width as u32));
    }
    cloud.origin = origin_from_viewpoint(&cloud, h.viewpoint, h.height > 1);
    Ok(cloud)
}

/// PCL writes `VIEWPOINT 0 0 0 1 0 0 0` for every cloud, georeferenced or not,
/// so an identity viewpoint is trusted only for sensor-frame coordinates.
fn origin_from_viewpoint(
    cloud: &PointCloud,
    viewpoint: Option<[f64; 7]>,
    organized: bool,
) -> SensorOrigin {
    const GEOREFERENCED: f64 = 1.0e5;
    let georeferenced = cloud
        .bounds()
        .is_some_and(|(lo, hi)| lo.iter().chain(hi.iter()).any(|v| v.abs() > GEOREFERENCED));
    match viewpoint {
        Some(v) => {
            let identity = v == [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
            if identity && georeferenced {
                SensorOrigin::Unknown
            } else {
                SensorOrigin::Single([v[0], v[1], v[2]])
            }
        }
        None if organized && !georeferenced => SensorOrigin::Single([0.0; 3]),
        None => SensorOrigin::Unknown,
    }
}

/// Writes a PCD v0.7 file. A dense row-major grid is written as an organized
/// cloud; any other grid as `row`/`column` fields.
pub fn write<W: Write>(
    cloud: &PointCloud,
    encoding: super::Encoding,
    w: &mut W,
) -> io::Result<Vec<String>> {
    let mut lost = Vec::new();
    let organized = cloud.grid.as_ref().filter(|g| g.is_dense() && g.rows > 1);
    let cols = columns(cloud, ColourLayout::PackedPcl, organized.is_none());
    let n = cloud.len();
    let origin = match &cloud.origin {
        SensorOrigin::Single(o) => *o,
        SensorOrigin::Unknown => [0.0; 3],
        SensorOrigin::PerScan { origins, .. } => {
            lost.push(format!(
                "per-scan origins of {} scans (PCD has one VIEWPOINT; kept as the scan_index field)",
                origins.len()
            ));
            [0.0; 3]
        }
    };
    if matches!(cloud.origin, SensorOrigin::Unknown) {
        lost.push("unknown origin: PCD's VIEWPOINT is written as the default 0 0 0".into());
    }
    let mut head = String::from(
        "# .PCD v0.7 - Point Cloud Data file format (written by albedo)\nVERSION 0.7\nFIELDS",
    );
    for c in &cols {
        head.push(' ');
        head += &c.name;
    }
    head += "\nSIZE";
    for c in &cols {
        head += &format!(" {}", c.scalar_type().size());
    }
    head += "\nTYPE";
    for c in &cols {
        head += &format!(" {}", type_code(c.scalar_type()).0);
    }
    head += "\nCOUNT";
    for _ in &cols {
        head += " 1";
    }
    let (width, height) = match organized {
        Some(g) => (g.cols as usize, g.rows as usize),
        None => (n, 1),
    };
    head += &format!(
        "\nWIDTH {width}\nHEIGHT {height}\nVIEWPOINT {} {} {} 1 0 0 0\nPOINTS {n}\nDATA {}\n",
        origin[0],
        origin[1],
        origin[2],
        match encoding {
            super::Encoding::Ascii => "ascii",
            super::Encoding::Compressed => "binary_compressed",
            _ => "binary",
        }
    );
    w.write_all(head.as_bytes())?;
    match encoding {
        super::Encoding::Ascii => write_rows(&cols, n, RowEncoding::Text(' '), w)?,
        super::Encoding::Compressed => {
            let mut raw =
                Vec::with_capacity(n * cols.iter().map(|c| c.scalar_type().size()).sum::<usize>());
            for c in &cols {
                for i in 0..n {
                    c.data.write_le(i, &mut raw);
                }
            }
            let packed = super::lzf::compress(&raw);
            w.write_all(&(packed.len() as u32).to_le_bytes())?;
            w.write_all(&(raw.len() as u32).to_le_bytes())?;
            w.write_all(&packed)?;
        }
        _ => write_rows(&cols, n, RowEncoding::LittleEndian, w)?,
    }
    Ok(lost)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n";

    #[test]
    fn ascii_cloud_reads() {
        let text = format!("{HEAD}DATA ascii\n1 2 3 0.5\n4 5 6 nan\n");
        let c = parse(text.as_bytes()).unwrap();
        assert_eq!(c.x, vec![1.0, 4.0]);
        let i = &c.field("intensity").unwrap().data;
        assert_eq!(i.get_f64(0), 0.5);
        assert!(i.get_f64(1).is_nan());
        assert_eq!(c.origin, SensorOrigin::Unknown, "no VIEWPOINT, unorganized");
    }

    /// Found by `cargo fuzz run pcd`: a huge COUNT made the reader allocate gigabytes.
    #[test]
    fn regression_fuzz_huge_count() {
        let text = "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 999999991 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3 4\n";
        assert!(parse(text.as_bytes())
            .unwrap_err()
            .0
            .contains("COUNT asks for more"));
        let text = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 100000000000\nHEIGHT 1\nPOINTS 100000000000\nDATA ascii\n1 2 3\n";
        assert_eq!(
            parse(text.as_bytes()).unwrap_err().0,
            "header says 100000000000 points, data holds 1"
        );
    }

    #[test]
    fn unknown_type_is_named() {
        let text = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n";
        let e = parse(text.as_bytes()).unwrap_err();
        assert!(e.0.contains("unknown field type for 'z'"), "{e}");
    }

    #[test]
    fn short_binary_data_names_both_counts() {
        let mut bytes = format!("{HEAD}DATA binary\n").into_bytes();
        bytes.extend_from_slice(&[0u8; 20]);
        assert_eq!(
            parse(&bytes).unwrap_err().0,
            "header says 2 points, data holds 1"
        );
    }
}
