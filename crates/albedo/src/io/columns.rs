//! The cloud seen as a flat list of typed columns, for the writers of
//! self-describing formats (PLY, PCD, CSV).

use crate::cloud::{scatter_records, FieldData, PointCloud, ScalarType};
use std::borrow::Cow;

pub(crate) struct Column<'a> {
    pub name: String,
    pub data: ColumnData<'a>,
}

impl Column<'_> {
    pub fn scalar_type(&self) -> ScalarType {
        self.data.scalar_type()
    }
}

/// A column's values: a field, or the cloud's f64 coordinates written as
/// f32 or f64 straight from the cloud (a converted copy of the three
/// coordinates was a sixth of a PLY write's memory).
pub(crate) enum ColumnData<'a> {
    Field(Cow<'a, FieldData>),
    Coordinate(&'a [f64], ScalarType),
    /// A grid's rows or columns, u32 (not copied into a field).
    Index(&'a [u32]),
}

impl ColumnData<'_> {
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            ColumnData::Field(f) => f.scalar_type(),
            ColumnData::Coordinate(_, ty) => *ty,
            ColumnData::Index(_) => ScalarType::U32,
        }
    }

    /// Values `rows` as fixed-size records (see
    /// [`FieldData::scatter_bytes`]).
    pub fn scatter_bytes(
        &self,
        rows: std::ops::Range<usize>,
        out: &mut [u8],
        stride: usize,
        offset: usize,
        big_endian: bool,
    ) {
        let to = (out, stride, offset);
        macro_rules! scatter {
            ($v:expr) => {
                scatter_records(
                    $v,
                    |x| {
                        if big_endian {
                            x.to_be_bytes()
                        } else {
                            x.to_le_bytes()
                        }
                    },
                    to,
                )
            };
        }
        match self {
            ColumnData::Field(f) => f.scatter_bytes(rows, to.0, stride, offset, big_endian),
            ColumnData::Coordinate(v, ty) => {
                let v = v.get(rows).unwrap_or_default();
                if *ty == ScalarType::F32 {
                    scatter!(v.iter().map(|&x| x as f32))
                } else {
                    scatter!(v.iter())
                }
            }
            ColumnData::Index(v) => scatter!(v.get(rows).unwrap_or_default().iter()),
        }
    }

    /// Value i as text at full precision.
    pub fn fmt_value(&self, i: usize, out: &mut String) {
        match self {
            ColumnData::Field(f) => f.fmt_value(i, out),
            ColumnData::Coordinate(v, ty) => {
                let x = v.get(i).copied().unwrap_or(f64::NAN);
                let _ = crate::cloud::write_float(out, x, *ty == ScalarType::F32);
            }
            ColumnData::Index(v) => {
                use std::fmt::Write;
                let _ = write!(out, "{}", v.get(i).copied().unwrap_or(0));
            }
        }
    }

    /// Appends value i's little-endian bytes.
    pub fn write_le(&self, i: usize, out: &mut Vec<u8>) {
        match self {
            ColumnData::Field(f) => f.write_le(i, out),
            ColumnData::Coordinate(v, ty) => {
                let x = v.get(i).copied().unwrap_or(f64::NAN);
                if *ty == ScalarType::F32 {
                    out.extend_from_slice(&(x as f32).to_le_bytes())
                } else {
                    out.extend_from_slice(&x.to_le_bytes())
                }
            }
            ColumnData::Index(v) => {
                out.extend_from_slice(&v.get(i).copied().unwrap_or(0).to_le_bytes())
            }
        }
    }
}

/// Largest |coordinate| that is still written as f32: its quantum there is
/// 0.5 mm, below the noise of any scanner.
const F32_COORDINATE_LIMIT: f64 = 1.0e4;

/// F32 for sensor-frame clouds, F64 for georeferenced ones.
pub(crate) fn coordinate_type(cloud: &PointCloud) -> ScalarType {
    use rayon::prelude::*;
    let far = [&cloud.x, &cloud.y, &cloud.z].iter().any(|c| {
        c.par_iter()
            .with_min_len(1 << 14)
            .any(|v| v.is_finite() && v.abs() > F32_COORDINATE_LIMIT)
    });
    if far {
        ScalarType::F64
    } else {
        ScalarType::F32
    }
}

fn coordinate_column<'a>(name: &str, values: &'a [f64], ty: ScalarType) -> Column<'a> {
    Column {
        name: name.to_string(),
        data: ColumnData::Coordinate(values, ty),
    }
}

/// How colour is laid out in the output.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum ColourLayout {
    /// `red green blue` columns of u8 (or u16 for 16-bit colour).
    Separate,
    /// PCL's packed `rgb` float for 8-bit colour.
    PackedPcl,
}

/// Every channel of the cloud, in a stable order: x y z, intensity (in its
/// source type and name), colour, grid, scan index, then the extra fields.
/// `grid_as_fields` is false for a format that holds the grid itself.
pub(crate) fn columns(
    cloud: &PointCloud,
    colour: ColourLayout,
    grid_as_fields: bool,
) -> Vec<Column<'_>> {
    let ty = coordinate_type(cloud);
    let mut out = vec![
        coordinate_column("x", &cloud.x, ty),
        coordinate_column("y", &cloud.y, ty),
        coordinate_column("z", &cloud.z, ty),
    ];
    if let Some(i) = &cloud.intensity {
        out.push(Column {
            name: i.source_name.clone(),
            data: ColumnData::Field(Cow::Owned(i.to_raw())),
        });
    }
    if let Some(c) = &cloud.rgb {
        if c.bits <= 8 && colour == ColourLayout::PackedPcl {
            let packed = (0..c.r.len())
                .map(|i| {
                    let [r, g, b] = c.rgb8(i);
                    f32::from_bits(((r as u32) << 16) | ((g as u32) << 8) | b as u32)
                })
                .collect();
            out.push(Column {
                name: "rgb".into(),
                data: ColumnData::Field(Cow::Owned(FieldData::F32(packed))),
            });
        } else {
            let make = |v: &Vec<u16>| {
                if c.bits <= 8 {
                    FieldData::U8(v.iter().map(|&x| x as u8).collect())
                } else {
                    FieldData::U16(v.clone())
                }
            };
            for (name, v) in [("red", &c.r), ("green", &c.g), ("blue", &c.b)] {
                out.push(Column {
                    name: name.into(),
                    data: ColumnData::Field(Cow::Owned(make(v))),
                });
            }
        }
    }
    // The grid first, as flat_fields orders it, borrowed.
    if let (Some(g), true) = (&cloud.grid, grid_as_fields) {
        let (row, col) = super::grid_field_names(cloud);
        for (name, v) in [(row, &g.row), (col, &g.col)] {
            out.push(Column {
                name: name.into(),
                data: ColumnData::Index(v),
            });
        }
    }
    for (name, data) in super::flat_fields(cloud, false) {
        out.push(Column {
            name,
            data: ColumnData::Field(data),
        });
    }
    out
}

/// Splits the conventional colour and coordinate columns out of a list of
/// parsed columns and fills the cloud; everything else becomes a field.
pub(crate) fn assemble(
    mut cols: Vec<(String, FieldData)>,
) -> Result<PointCloud, crate::FormatError> {
    // The exact name first, else any case (PDAL writes `X Y Z`, `Red`).
    let mut take = |name: &str| -> Option<FieldData> {
        let i = cols
            .iter()
            .position(|(n, _)| n == name)
            .or_else(|| cols.iter().position(|(n, _)| n.eq_ignore_ascii_case(name)))?;
        Some(cols.remove(i).1)
    };
    let (Some(x), Some(y), Some(z)) = (take("x"), take("y"), take("z")) else {
        crate::bail_format!("no x, y and z fields");
    };
    let mut cloud = PointCloud {
        x: x.into_f64_vec(),
        y: y.into_f64_vec(),
        z: z.into_f64_vec(),
        ..Default::default()
    };
    let colour = match (take("red"), take("green"), take("blue")) {
        (Some(r), Some(g), Some(b)) => Some((r, g, b)),
        (r, g, b) => {
            // A partial colour triple stays as plain fields.
            for (n, d) in [("red", r), ("green", g), ("blue", b)] {
                if let Some(d) = d {
                    cols.push((n.into(), d));
                }
            }
            None
        }
    };
    if let Some((r, g, b)) = colour {
        let bits = match (r.scalar_type(), g.scalar_type(), b.scalar_type()) {
            (ScalarType::U8, ScalarType::U8, ScalarType::U8) => 8,
            (ScalarType::U16, ScalarType::U16, ScalarType::U16) => 16,
            _ => 0,
        };
        if bits == 0 {
            cols.extend([("red".into(), r), ("green".into(), g), ("blue".into(), b)]);
        } else {
            let conv = |d: &FieldData| (0..d.len()).map(|i| d.get_f64(i) as u16).collect();
            cloud.rgb = Some(crate::cloud::Rgb {
                r: conv(&r),
                g: conv(&g),
                b: conv(&b),
                bits,
            });
        }
    }
    for (name, data) in cols {
        cloud.fields.push(crate::cloud::Field { name, data });
    }
    Ok(cloud)
}

/// Decodes one column out of fixed-size binary records.
pub(crate) fn decode_column(
    data: &[u8],
    n: usize,
    stride: usize,
    offset: usize,
    ty: ScalarType,
    big_endian: bool,
) -> FieldData {
    FieldData::from_records(ty, data, n, stride, offset, big_endian)
}

/// Decodes the columns `(name, offset, type)` of fixed-size records in
/// parallel, one column a task.
pub(crate) fn decode_columns(
    data: &[u8],
    n: usize,
    stride: usize,
    layout: &[(String, usize, ScalarType)],
    big_endian: bool,
) -> Vec<(String, FieldData)> {
    use rayon::prelude::*;
    layout
        .par_iter()
        .map(|(name, offset, ty)| {
            (
                name.clone(),
                decode_column(data, n, stride, *offset, *ty, big_endian),
            )
        })
        .collect()
}

/// How rows are encoded by [`write_rows`].
#[derive(Clone, Copy)]
pub(crate) enum RowEncoding {
    LittleEndian,
    BigEndian,
    /// Text with this separator, one line per row, full precision, `nan`.
    Text(char),
}

/// Writes every row of `cols`, encoded in parallel in windows of rows and
/// written in order (memory stays bounded by two windows, not the file);
/// the next window is encoded while the last one is being written.
pub(crate) fn write_rows<W: std::io::Write>(
    cols: &[Column<'_>],
    n: usize,
    encoding: RowEncoding,
    w: &mut W,
) -> std::io::Result<()> {
    use rayon::prelude::*;
    // A chunk's records fit in a core's L2 cache, so the column-by-column
    // passes over them stay there.
    const ROWS_PER_CHUNK: usize = 1 << 12;
    const CHUNKS_PER_WINDOW: usize = 16;
    let row_bytes: usize = cols.iter().map(|c| c.scalar_type().size()).sum();
    let encode = |range: std::ops::Range<usize>, buf: &mut Vec<u8>| {
        match encoding {
            RowEncoding::LittleEndian | RowEncoding::BigEndian => {
                // Column by column into fixed-size records. The columns
                // cover every byte of a record, so a reused buffer of the
                // right size is not cleared first (zeroing the whole output
                // once more was a tenth of a grid segment run).
                let big = matches!(encoding, RowEncoding::BigEndian);
                let need = range.len() * row_bytes;
                if buf.len() != need {
                    buf.clear();
                    buf.resize(need, 0);
                }
                let mut offset = 0;
                for c in cols {
                    c.data
                        .scatter_bytes(range.clone(), buf, row_bytes, offset, big);
                    offset += c.scalar_type().size();
                }
            }
            RowEncoding::Text(sep) => {
                buf.clear();
                let mut line = String::new();
                for i in range {
                    line.clear();
                    for (k, c) in cols.iter().enumerate() {
                        if k > 0 {
                            line.push(sep);
                        }
                        c.data.fmt_value(i, &mut line);
                    }
                    line.push('\n');
                    buf.extend_from_slice(line.as_bytes());
                }
            }
        }
    };
    let window = ROWS_PER_CHUNK * CHUNKS_PER_WINDOW;
    // Encodes the window at `start` into `bufs` (one per chunk), reusing
    // their memory: fresh buffers cost a page fault every 4 KiB.
    let encode_window = |start: usize, bufs: &mut Vec<Vec<u8>>| {
        let end = (start + window).min(n);
        let chunks = (end - start).div_ceil(ROWS_PER_CHUNK);
        bufs.resize_with(chunks, Vec::new);
        bufs.truncate(chunks);
        bufs.par_iter_mut().enumerate().for_each(|(c, buf)| {
            let a = start + c * ROWS_PER_CHUNK;
            encode(a..(a + ROWS_PER_CHUNK).min(end), buf)
        });
    };
    let mut pending: Vec<Vec<u8>> = Vec::new();
    let mut spare: Vec<Vec<u8>> = Vec::new();
    let mut start = 0;
    loop {
        let next = (start < n).then_some(start);
        // This thread writes (the writer need not be Send) while the pool
        // encodes the next window.
        let written = rayon::in_place_scope(|scope| {
            if let Some(a) = next {
                let bufs = &mut spare;
                scope.spawn(move |_| encode_window(a, bufs));
            }
            write_all_vectored(w, &pending)
        });
        written?;
        if next.is_none() {
            return Ok(());
        }
        std::mem::swap(&mut pending, &mut spare);
        start += window;
    }
}

/// Writes every buffer, in order, with vectored writes: a buffered writer
/// passes a window larger than its buffer straight to the file (one
/// `writev`), where buffer-sized writes were first copied into it (a
/// copy of the whole output).
fn write_all_vectored<W: std::io::Write>(w: &mut W, bufs: &[Vec<u8>]) -> std::io::Result<()> {
    use std::io::{ErrorKind, IoSlice};
    let mut slices: Vec<IoSlice<'_>> = bufs.iter().map(|b| IoSlice::new(b)).collect();
    let mut left = &mut slices[..];
    IoSlice::advance_slices(&mut left, 0);
    while !left.is_empty() {
        match w.write_vectored(left) {
            Ok(0) => return Err(ErrorKind::WriteZero.into()),
            Ok(n) => IoSlice::advance_slices(&mut left, n),
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}
