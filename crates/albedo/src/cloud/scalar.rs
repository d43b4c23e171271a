//! Scalar fields' storage: the type a file had ([`ScalarType`]) and the
//! column of values ([`FieldData`]), with conversions and their text form.

use std::fmt;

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
        each_variant!(self, v => scatter_records(
            v.get(rows).unwrap_or_default().iter(),
            |x| if big_endian { x.to_be_bytes() } else { x.to_le_bytes() },
            (out, stride, offset),
        ))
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

/// Writes each value's bytes (`to_bytes`: its endianness) into `out` as
/// fixed-size records, value i at `i * stride + offset`; a record too short
/// for the value is left as it is.
pub fn scatter_records<T, const N: usize>(
    values: impl Iterator<Item = T>,
    to_bytes: impl Fn(T) -> [u8; N],
    (out, stride, offset): (&mut [u8], usize, usize),
) {
    for (record, x) in out.chunks_exact_mut(stride.max(1)).zip(values) {
        if let Some(slot) = record.get_mut(offset..offset + N) {
            slot.copy_from_slice(&to_bytes(x));
        }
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
