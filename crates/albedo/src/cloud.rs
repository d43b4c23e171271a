//! The in-memory point cloud: a struct of arrays.
//!
//! Positions are `f64` because LAS and E57 coordinates are georeferenced and
//! `f32` loses millimetres at 10^6 m. Intensity is normalised to [0, 1] with the
//! source scale remembered, so a writer can restore the raw values. Every other
//! channel a file carries is kept as a named [`Field`] of its own type.

mod scalar;
mod subset;

pub use scalar::{filled, scatter_records, write_float, FieldData, ScalarType};

/// Field names that outside scripts rely on (the public contract).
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
