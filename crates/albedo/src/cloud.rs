//! The in-memory point cloud: a struct of arrays.
//!
//! Positions are `f64` because LAS and E57 coordinates are georeferenced and
//! `f32` loses millimetres at 10^6 m. Intensity is normalised to [0, 1] with the
//! source scale remembered, so a writer can restore the raw values. Every other
//! channel a file carries is kept as a named [`Field`] of its own type.

use std::fmt;

/// Field names that outside scripts rely on (the public contract).
mod subset;

pub mod names {
    pub const X: &str = "x";
    pub const Y: &str = "y";
    pub const Z: &str = "z";
    pub const INTENSITY: &str = "intensity";
    pub const RED: &str = "red";
    pub const GREEN: &str = "green";
    pub const BLUE: &str = "blue";
    pub const ROW: &str = "row";
    pub const COLUMN: &str = "column";
    /// The grid's row and column when the cloud has `row`/`column` fields of its own.
    pub const GRID_ROW: &str = "grid_row";
    pub const GRID_COLUMN: &str = "grid_column";
    pub const RING: &str = "ring";
    pub const NX: &str = "nx";
    pub const NY: &str = "ny";
    pub const NZ: &str = "nz";
    pub const CURVATURE: &str = "curvature";
    pub const RANGE: &str = "range";
    pub const INCIDENCE_DEG: &str = "incidence_deg";
    pub const KD: &str = "kd";
    pub const KD_STDERR: &str = "kd_stderr";
    pub const KS: &str = "ks";
    pub const SEGMENT: &str = "segment";
    pub const MATERIAL: &str = "material";
    pub const LABEL: &str = "label";
    pub const INSTANCE: &str = "instance";
    /// Index of the scan a point came from, when a file holds several scans.
    pub const SCAN_INDEX: &str = "scan_index";
    pub const PLANARITY: &str = "planarity";
    /// The geometry stage's fields, in the order it adds them.
    pub const GEOMETRY: [&str; 7] = [NX, NY, NZ, CURVATURE, PLANARITY, RANGE, INCIDENCE_DEG];
}

/// Names under which the grid is written as fields: `row`/`column`, or
/// `grid_row`/`grid_column` when the cloud has fields of those names already
/// (Ouster files carry their own `column`).
pub fn grid_field_names(cloud: &PointCloud) -> (&'static str, &'static str) {
    if cloud.field(names::ROW).is_some() || cloud.field(names::COLUMN).is_some() {
        (names::GRID_ROW, names::GRID_COLUMN)
    } else {
        (names::ROW, names::COLUMN)
    }
}

/// The storage type of a scalar field, as the source file had it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ScalarType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F32,
    F64,
}

impl ScalarType {
    /// Size in bytes of one value.
    pub fn size(self) -> usize {
        match self {
            ScalarType::U8 | ScalarType::I8 => 1,
            ScalarType::U16 | ScalarType::I16 => 2,
            ScalarType::U32 | ScalarType::I32 | ScalarType::F32 => 4,
            ScalarType::U64 | ScalarType::I64 | ScalarType::F64 => 8,
        }
    }

    /// The type of a short name (`u16`, `f32`, ...), as [`ScalarType::name`] gives.
    pub fn from_name(name: &str) -> Option<ScalarType> {
        ScalarType::ALL.into_iter().find(|t| t.name() == name)
    }

    pub const ALL: [ScalarType; 10] = [
        ScalarType::U8,
        ScalarType::I8,
        ScalarType::U16,
        ScalarType::I16,
        ScalarType::U32,
        ScalarType::I32,
        ScalarType::U64,
        ScalarType::I64,
        ScalarType::F32,
        ScalarType::F64,
    ];

    /// Short lowercase name, as `albedo info` prints it.
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::U8 => "u8",
            ScalarType::I8 => "i8",
            ScalarType::U16 => "u16",
            ScalarType::I16 => "i16",
            ScalarType::U32 => "u32",
            ScalarType::I32 => "i32",
            ScalarType::U64 => "u64",
            ScalarType::I64 => "i64",
            ScalarType::F32 => "f32",
            ScalarType::F64 => "f64",
        }
    }

    pub fn is_float(self) -> bool {
        matches!(self, ScalarType::F32 | ScalarType::F64)
    }
}

impl fmt::Display for ScalarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The values of one field, in their source type.
#[derive(Clone, Debug, PartialEq)]
pub enum FieldData {
    U8(Vec<u8>),
    I8(Vec<i8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
    U32(Vec<u32>),
    I32(Vec<i32>),
    U64(Vec<u64>),
    I64(Vec<i64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// `n` copies of `value`, written in parallel: `vec![value; n]` fills a
/// large non-zero vector on one thread (every page faulted in serially).
pub fn filled<T: Copy + Send + Sync>(n: usize, value: T) -> Vec<T> {
    use rayon::prelude::*;
    let mut out = Vec::with_capacity(n);
    out.par_extend(rayon::iter::repeat_n(value, n));
    out
}

macro_rules! each_variant {
    ($data:expr, $v:ident => $body:expr) => {
        match $data {
            FieldData::U8($v) => $body,
            FieldData::I8($v) => $body,
            FieldData::U16($v) => $body,
            FieldData::I16($v) => $body,
            FieldData::U32($v) => $body,
            FieldData::I32($v) => $body,
            FieldData::U64($v) => $body,
            FieldData::I64($v) => $body,
            FieldData::F32($v) => $body,
            FieldData::F64($v) => $body,
        }
    };
}

impl FieldData {
    /// An empty column of the given type with room for `capacity` values.
    pub fn with_capacity(ty: ScalarType, capacity: usize) -> Self {
        match ty {
            ScalarType::U8 => FieldData::U8(Vec::with_capacity(capacity)),
            ScalarType::I8 => FieldData::I8(Vec::with_capacity(capacity)),
            ScalarType::U16 => FieldData::U16(Vec::with_capacity(capacity)),
            ScalarType::I16 => FieldData::I16(Vec::with_capacity(capacity)),
            ScalarType::U32 => FieldData::U32(Vec::with_capacity(capacity)),
            ScalarType::I32 => FieldData::I32(Vec::with_capacity(capacity)),
            ScalarType::U64 => FieldData::U64(Vec::with_capacity(capacity)),
            ScalarType::I64 => FieldData::I64(Vec::with_capacity(capacity)),
            ScalarType::F32 => FieldData::F32(Vec::with_capacity(capacity)),
            ScalarType::F64 => FieldData::F64(Vec::with_capacity(capacity)),
        }
    }

    pub fn scalar_type(&self) -> ScalarType {
        match self {
            FieldData::U8(_) => ScalarType::U8,
            FieldData::I8(_) => ScalarType::I8,
            FieldData::U16(_) => ScalarType::U16,
            FieldData::I16(_) => ScalarType::I16,
            FieldData::U32(_) => ScalarType::U32,
            FieldData::I32(_) => ScalarType::I32,
            FieldData::U64(_) => ScalarType::U64,
            FieldData::I64(_) => ScalarType::I64,
            FieldData::F32(_) => ScalarType::F32,
            FieldData::F64(_) => ScalarType::F64,
        }
    }

    pub fn len(&self) -> usize {
        each_variant!(self, v => v.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The i-th value widened to f64 (exact for every type but 64-bit integers
    /// beyond 2^53).
    #[inline]
    #[allow(clippy::unnecessary_cast)]
    pub fn get_f64(&self, i: usize) -> f64 {
        each_variant!(self, v => v[i] as f64)
    }

    /// A column of type `ty` whose i-th value is `value(i)`, converted as by
    /// [`FieldData::push_f64`]; filled in parallel.
    pub fn from_fn_f64(ty: ScalarType, n: usize, value: impl Fn(usize) -> f64 + Sync) -> Self {
        use rayon::prelude::*;
        macro_rules! fill {
            ($variant:ident, $conv:expr) => {
                FieldData::$variant(
                    (0..n)
                        .into_par_iter()
                        .with_min_len(1 << 14)
                        .map(|i| $conv(value(i)))
                        .collect(),
                )
            };
        }
        match ty {
            ScalarType::U8 => fill!(U8, |v: f64| v.round() as u8),
            ScalarType::I8 => fill!(I8, |v: f64| v.round() as i8),
            ScalarType::U16 => fill!(U16, |v: f64| v.round() as u16),
            ScalarType::I16 => fill!(I16, |v: f64| v.round() as i16),
            ScalarType::U32 => fill!(U32, |v: f64| v.round() as u32),
            ScalarType::I32 => fill!(I32, |v: f64| v.round() as i32),
            ScalarType::U64 => fill!(U64, |v: f64| v.round() as u64),
            ScalarType::I64 => fill!(I64, |v: f64| v.round() as i64),
            ScalarType::F32 => fill!(F32, |v: f64| v as f32),
            ScalarType::F64 => fill!(F64, |v: f64| v),
        }
    }

    /// Appends a value given as f64, converted to the column's type
    /// (rounded and saturated for integers; NaN becomes 0 for integers).
    #[inline]
    pub fn push_f64(&mut self, value: f64) {
        match self {
            FieldData::U8(v) => v.push(value.round() as u8),
            FieldData::I8(v) => v.push(value.round() as i8),
            FieldData::U16(v) => v.push(value.round() as u16),
            FieldData::I16(v) => v.push(value.round() as i16),
            FieldData::U32(v) => v.push(value.round() as u32),
            FieldData::I32(v) => v.push(value.round() as i32),
            FieldData::U64(v) => v.push(value.round() as u64),
            FieldData::I64(v) => v.push(value.round() as i64),
            FieldData::F32(v) => v.push(value as f32),
            FieldData::F64(v) => v.push(value),
        }
    }

    /// Appends the little-endian bytes of the i-th value to `out`.
    #[inline]
    pub fn write_le(&self, i: usize, out: &mut Vec<u8>) {
        each_variant!(self, v => out.extend_from_slice(&v[i].to_le_bytes()))
    }

    /// Reads `n` values of type `ty` out of fixed-size records (value i at
    /// `i * stride + offset`; the caller has checked that `data` holds
    /// them), little- or big-endian. One match per column, not per value:
    /// the binary readers' inner loop.
    pub fn from_records(
        ty: ScalarType,
        data: &[u8],
        n: usize,
        stride: usize,
        offset: usize,
        big_endian: bool,
    ) -> Self {
        let mut out = FieldData::with_capacity(ty, n);
        out.extend_from_records(data, n, stride, offset, big_endian);
        out
    }

    /// Appends the values at `offset` of up to `n` fixed-size records of
    /// `stride` bytes (a chunked reader's step: one match per chunk).
    pub fn extend_from_records(
        &mut self,
        data: &[u8],
        n: usize,
        stride: usize,
        offset: usize,
        big_endian: bool,
    ) {
        macro_rules! read {
            ($v:expr, $t:ty) => {{
                const SIZE: usize = std::mem::size_of::<$t>();
                let records = data.get(offset..).unwrap_or_default();
                let stride = stride.max(1);
                // Whole values counted first: a known length extends faster.
                let whole = records
                    .len()
                    .checked_sub(SIZE)
                    .map_or(0, |rest| rest / stride + 1)
                    .min(n);
                $v.extend(records.chunks(stride).take(whole).map(|r| {
                    let mut a = [0u8; SIZE];
                    if let Some(bytes) = r.get(..SIZE) {
                        a.copy_from_slice(bytes);
                    }
                    if big_endian {
                        <$t>::from_be_bytes(a)
                    } else {
                        <$t>::from_le_bytes(a)
                    }
                }))
            }};
        }
        match self {
            FieldData::U8(v) => read!(v, u8),
            FieldData::I8(v) => read!(v, i8),
            FieldData::U16(v) => read!(v, u16),
            FieldData::I16(v) => read!(v, i16),
            FieldData::U32(v) => read!(v, u32),
            FieldData::I32(v) => read!(v, i32),
            FieldData::U64(v) => read!(v, u64),
            FieldData::I64(v) => read!(v, i64),
            FieldData::F32(v) => read!(v, f32),
            FieldData::F64(v) => read!(v, f64),
        }
    }

    /// Writes values `rows` into `out` as fixed-size records: value i at
    /// `(i - rows.start) * stride + offset`, little- or big-endian. One
    /// match per column, not per value: the binary writers' inner loop.
    pub fn scatter_bytes(
        &self,
        rows: std::ops::Range<usize>,
        out: &mut [u8],
        stride: usize,
        offset: usize,
        big_endian: bool,
    ) {
        each_variant!(self, v => {
            for (record, x) in out.chunks_exact_mut(stride).zip(&v[rows]) {
                let bytes = if big_endian { x.to_be_bytes() } else { x.to_le_bytes() };
                record[offset..offset + bytes.len()].copy_from_slice(&bytes);
            }
        })
    }

    /// Appends the big-endian bytes of the i-th value to `out`.
    #[inline]
    pub fn write_be(&self, i: usize, out: &mut Vec<u8>) {
        each_variant!(self, v => out.extend_from_slice(&v[i].to_be_bytes()))
    }

    /// Decodes one value from little- or big-endian bytes (`bytes.len()` must be
    /// the type's size) and appends it.
    #[inline]
    pub fn push_bytes(&mut self, bytes: &[u8], big_endian: bool) {
        macro_rules! push {
            ($v:ident, $t:ty) => {{
                let mut a = [0u8; std::mem::size_of::<$t>()];
                a.copy_from_slice(bytes);
                $v.push(if big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                })
            }};
        }
        match self {
            FieldData::U8(v) => push!(v, u8),
            FieldData::I8(v) => push!(v, i8),
            FieldData::U16(v) => push!(v, u16),
            FieldData::I16(v) => push!(v, i16),
            FieldData::U32(v) => push!(v, u32),
            FieldData::I32(v) => push!(v, i32),
            FieldData::U64(v) => push!(v, u64),
            FieldData::I64(v) => push!(v, i64),
            FieldData::F32(v) => push!(v, f32),
            FieldData::F64(v) => push!(v, f64),
        }
    }

    /// The values as f64, without a copy where they already are.
    pub fn into_f64_vec(self) -> Vec<f64> {
        match self {
            FieldData::F64(v) => v,
            other => other.to_f64_vec(),
        }
    }

    /// The values as f64, for analysis.
    #[allow(clippy::unnecessary_cast)]
    pub fn to_f64_vec(&self) -> Vec<f64> {
        use rayon::prelude::*;
        each_variant!(self, v => v.par_iter().with_min_len(1 << 14).map(|&x| x as f64).collect())
    }

    /// Writes the i-th value as text at full precision (`nan` for NaN).
    pub fn fmt_value(&self, i: usize, out: &mut String) {
        use std::fmt::Write;
        let _ = match self {
            FieldData::F32(v) => write_float(out, v[i] as f64, true),
            FieldData::F64(v) => write_float(out, v[i], false),
            other => {
                each_variant!(other, v => write!(out, "{}", v[i]))
            }
        };
    }
}

/// Shortest text that reads back to the same float; `nan`, `inf`, `-inf`.
pub fn write_float(out: &mut String, value: f64, as_f32: bool) -> fmt::Result {
    use std::fmt::Write;
    if value.is_nan() {
        out.push_str("nan");
        Ok(())
    } else if value.is_infinite() {
        out.push_str(if value > 0.0 { "inf" } else { "-inf" });
        Ok(())
    } else if as_f32 {
        write!(out, "{}", value as f32)
    } else {
        write!(out, "{value}")
    }
}

/// A named scalar field.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    pub name: String,
    pub data: FieldData,
}

/// What the raw intensity of the source file was, so that `raw = normalised *
/// full_scale` restores it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IntensityKind {
    /// An 8-bit integer channel.
    U8,
    /// A 16-bit integer channel (LAS, Ouster `signal`).
    U16,
    /// Photon or digitiser counts with no fixed full scale; `full_scale` is
    /// the file's largest value.
    Counts,
    /// A floating-point channel; `full_scale` is 1 for data already in [0, 1].
    Float,
}

/// The normalised intensity channel and how to restore its source values.
#[derive(Clone, Debug, PartialEq)]
pub struct Intensity {
    /// Name of the channel in the source file (`intensity`, `signal`, ...).
    pub source_name: String,
    /// Values in [0, 1] (NaN where the file marks intensity invalid).
    pub values: Vec<f32>,
    pub kind: IntensityKind,
    /// Storage type in the source file.
    pub source_type: ScalarType,
    /// `raw = offset + normalised * full_scale`.
    pub full_scale: f64,
    pub offset: f64,
}

impl Intensity {
    /// Normalises `raw` values: the full scale comes from the type for 8- and
    /// 16-bit integers whose values fill more than 8 bits, else from the data.
    pub fn from_raw(source_name: &str, raw: &FieldData) -> Intensity {
        let ty = raw.scalar_type();
        let n = raw.len();
        use rayon::prelude::*;
        let max = (0..n)
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(|i| raw.get_f64(i))
            .filter(|v| v.is_finite())
            .fold(|| 0.0f64, f64::max)
            .reduce(|| 0.0, f64::max);
        let (kind, full_scale) = match ty {
            ScalarType::U8 => (IntensityKind::U8, 255.0),
            // LAS asks for 16-bit intensity, but many writers store 0..255.
            ScalarType::U16 if max <= 255.0 => (IntensityKind::U8, 255.0),
            ScalarType::U16 if source_name == "signal" => (IntensityKind::Counts, max.max(1.0)),
            ScalarType::U16 => (IntensityKind::U16, 65535.0),
            // Floats keep a round full scale so that the values stay recognisable.
            ScalarType::F32 | ScalarType::F64 => {
                let scale = [1.0, 255.0, 65535.0]
                    .into_iter()
                    .find(|&s| max <= s)
                    .unwrap_or(max);
                (IntensityKind::Float, scale)
            }
            _ => (IntensityKind::Counts, max.max(1.0)),
        };
        let values = (0..n)
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(|i| (raw.get_f64(i) / full_scale) as f32)
            .collect();
        Intensity {
            source_name: source_name.to_string(),
            values,
            kind,
            source_type: ty,
            full_scale,
            offset: 0.0,
        }
    }

    /// The i-th value in source units.
    #[inline]
    pub fn raw(&self, i: usize) -> f64 {
        let v = self.offset + self.values[i] as f64 * self.full_scale;
        // Integer sources are restored exactly: f32 holds 24 bits, u16 needs 16.
        if self.source_type.is_float() {
            v
        } else {
            v.round()
        }
    }

    /// The whole channel back in its source type.
    pub fn to_raw(&self) -> FieldData {
        FieldData::from_fn_f64(self.source_type, self.values.len(), |i| self.raw(i))
    }
}

/// Colour channels; `bits` is 8 or 16 (LAS stores 16-bit colour).
#[derive(Clone, Debug, PartialEq)]
pub struct Rgb {
    pub r: Vec<u16>,
    pub g: Vec<u16>,
    pub b: Vec<u16>,
    pub bits: u8,
}

impl Rgb {
    /// The i-th colour as 8 bits per channel.
    #[inline]
    pub fn rgb8(&self, i: usize) -> [u8; 3] {
        let s = if self.bits > 8 { 8 } else { 0 };
        [
            (self.r[i] >> s) as u8,
            (self.g[i] >> s) as u8,
            (self.b[i] >> s) as u8,
        ]
    }
}

/// Where the scanner was. Never a silent (0, 0, 0).
#[derive(Clone, Debug, PartialEq, Default)]
pub enum SensorOrigin {
    /// The file does not say and the user did not either.
    #[default]
    Unknown,
    /// One origin for every point.
    Single([f64; 3]),
    /// Several scans: `scan[i]` indexes `origins` for point i.
    PerScan {
        origins: Vec<[f64; 3]>,
        scan: Vec<u32>,
    },
}

impl SensorOrigin {
    /// The origin of point i, if known.
    #[inline]
    pub fn of_point(&self, i: usize) -> Option<[f64; 3]> {
        match self {
            SensorOrigin::Unknown => None,
            SensorOrigin::Single(o) => Some(*o),
            SensorOrigin::PerScan { origins, scan } => {
                scan.get(i).and_then(|&s| origins.get(s as usize)).copied()
            }
        }
    }

    pub fn is_known(&self) -> bool {
        !matches!(self, SensorOrigin::Unknown)
    }
}

/// The scan grid of an organized cloud: point i sits at (`row[i]`, `col[i]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub rows: u32,
    pub cols: u32,
    pub row: Vec<u32>,
    pub col: Vec<u32>,
}

impl Grid {
    /// rows × cols, where that is a table worth building for `points`
    /// points: None where it overflows or far exceeds them (a header's
    /// dimensions, not the scan's, must not size a cell table).
    pub fn cells_for(&self, points: usize) -> Option<usize> {
        (self.rows as usize)
            .checked_mul(self.cols as usize)
            .filter(|&c| c <= 16 * points + 1024)
    }

    /// A dense row-major grid where point i is at (i / cols, i % cols).
    pub fn dense(rows: u32, cols: u32) -> Grid {
        let n = rows as usize * cols as usize;
        let c = cols.max(1);
        Grid {
            rows,
            cols,
            row: (0..n as u32).map(|i| i / c).collect(),
            col: (0..n as u32).map(|i| i % c).collect(),
        }
    }

    /// True when point i is at cell i of a row-major grid holding every cell.
    pub fn is_dense(&self) -> bool {
        let c = self.cols as usize;
        self.row.len() == self.rows as usize * c
            && (0..self.row.len())
                .all(|i| self.row[i] as usize == i / c && self.col[i] as usize == i % c)
    }
}

/// A point cloud as a struct of arrays. The n-th point out of any stage is the
/// n-th point in.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub intensity: Option<Intensity>,
    pub rgb: Option<Rgb>,
    /// Every other channel, in file order.
    pub fields: Vec<Field>,
    pub origin: SensorOrigin,
    pub grid: Option<Grid>,
    /// Quantum of the stored coordinates when the source had one (LAS scale,
    /// E57 scaled integers), so a LAS writer can keep it.
    pub coordinate_resolution: Option<[f64; 3]>,
    /// Offset of the stored coordinates when the source had one (LAS offset).
    pub coordinate_offset: Option<[f64; 3]>,
}

impl PointCloud {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Point i has finite coordinates.
    #[inline]
    pub fn is_finite(&self, i: usize) -> bool {
        self.x[i].is_finite() && self.y[i].is_finite() && self.z[i].is_finite()
    }

    /// Point i is a measurement: finite, and not exactly at its sensor origin
    /// (where organized scans such as PCD frames store their no-return cells).
    #[inline]
    pub fn is_valid(&self, i: usize) -> bool {
        self.is_finite(i)
            && self
                .origin
                .of_point(i)
                .is_none_or(|o| o != [self.x[i], self.y[i], self.z[i]])
    }

    /// Number of points that are not measurements: NaN or infinite
    /// coordinates, or a point at its own sensor origin (range 0).
    pub fn invalid_count(&self) -> usize {
        (0..self.len()).filter(|&i| !self.is_valid(i)).count()
    }

    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }

    pub fn field_mut(&mut self, name: &str) -> Option<&mut Field> {
        self.fields.iter_mut().find(|f| f.name == name)
    }

    /// Removes and returns a field.
    pub fn take_field(&mut self, name: &str) -> Option<Field> {
        let i = self.fields.iter().position(|f| f.name == name)?;
        Some(self.fields.remove(i))
    }

    /// Adds a field, replacing one of the same name in place (so the field
    /// order stays stable when a stage recomputes a field).
    pub fn set_field(&mut self, name: &str, data: FieldData) {
        if let Some(f) = self.field_mut(name) {
            f.data = data;
        } else {
            self.fields.push(Field {
                name: name.to_string(),
                data,
            });
        }
    }

    /// The names of every channel, in the order writers emit them.
    pub fn field_names(&self) -> Vec<String> {
        let mut out: Vec<String> = vec!["x".into(), "y".into(), "z".into()];
        if let Some(i) = &self.intensity {
            out.push(i.source_name.clone());
        }
        if self.rgb.is_some() {
            out.extend(["red".into(), "green".into(), "blue".into()]);
        }
        if self.grid.is_some() {
            let (row, column) = grid_field_names(self);
            out.extend([row.into(), column.into()]);
        }
        out.extend(self.fields.iter().map(|f| f.name.clone()));
        out
    }

    /// Makes `intensity` come from the named channel: the current intensity
    /// goes back to the extra fields in its source type, and the named field
    /// is normalised. Errors if no such field exists.
    pub fn select_intensity(&mut self, name: &str) -> Result<(), String> {
        if self.intensity.as_ref().map(|i| i.source_name.as_str()) == Some(name) {
            return Ok(());
        }
        let Some(field) = self.take_field(name) else {
            return Err(format!(
                "no field named '{name}' (fields: {})",
                self.field_names().join(", ")
            ));
        };
        if let Some(old) = self.intensity.take() {
            let raw = old.to_raw();
            self.fields.push(Field {
                name: old.source_name,
                data: raw,
            });
        }
        self.intensity = Some(Intensity::from_raw(name, &field.data));
        Ok(())
    }

    /// Axis-aligned bounds of the finite points, or None if there are none.
    pub fn bounds(&self) -> Option<([f64; 3], [f64; 3])> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut any = false;
        for i in 0..self.len() {
            if !self.is_finite(i) {
                continue;
            }
            any = true;
            for (k, v) in [self.x[i], self.y[i], self.z[i]].into_iter().enumerate() {
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
        any.then_some((lo, hi))
    }

    /// Checks that every column has one value per point.
    pub fn check_lengths(&self) -> Result<(), String> {
        let n = self.len();
        let mut bad = Vec::new();
        if self.y.len() != n || self.z.len() != n {
            bad.push("y/z".to_string());
        }
        if let Some(i) = &self.intensity {
            if i.values.len() != n {
                bad.push(i.source_name.clone());
            }
        }
        if let Some(c) = &self.rgb {
            if c.r.len() != n || c.g.len() != n || c.b.len() != n {
                bad.push("rgb".into());
            }
        }
        if let Some(g) = &self.grid {
            if g.row.len() != n || g.col.len() != n {
                bad.push("grid".into());
            }
        }
        if let SensorOrigin::PerScan { scan, .. } = &self.origin {
            if scan.len() != n {
                bad.push("scan origin".into());
            }
        }
        for f in &self.fields {
            if f.data.len() != n {
                bad.push(f.name.clone());
            }
        }
        if bad.is_empty() {
            Ok(())
        } else {
            Err(format!("columns of the wrong length: {}", bad.join(", ")))
        }
    }
}

#[cfg(test)]
mod tests;
