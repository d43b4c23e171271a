//! ASTM E57 through the `e57` crate, read with its raw iterator so that no
//! attribute is lost: every scan, its pose (the scan's origin), intensity
//! normalised by the scan's intensity limits, colour, row/column grid,
//! invalid states, time stamps, return indices and extension attributes.

use crate::cloud::{
    Field, FieldData, Grid, Intensity, IntensityKind, PointCloud, Rgb, ScalarType, SensorOrigin,
};
use crate::error::{Error, Result};
use e57::{RecordDataType, RecordName, RecordValue};
use std::collections::HashMap;
use std::io;
use std::path::Path;

/// Namespace of the attributes albedo adds to E57 files.
const NAMESPACE: &str = "albedo";
const NAMESPACE_URL: &str = "https://github.com/albedo-lidar/albedo/e57";
/// Scan description albedo writes when the origin is unknown, since a scan
/// without a pose otherwise means "the scanner is at the file's origin".
const UNKNOWN_ORIGIN: &str = "albedo: sensor origin unknown";

fn field_name(name: &RecordName) -> String {
    match name {
        RecordName::CartesianInvalidState => "cartesian_invalid_state".into(),
        RecordName::SphericalRange => "spherical_range".into(),
        RecordName::SphericalAzimuth => "spherical_azimuth".into(),
        RecordName::SphericalElevation => "spherical_elevation".into(),
        RecordName::SphericalInvalidState => "spherical_invalid_state".into(),
        RecordName::IsIntensityInvalid => "intensity_invalid".into(),
        RecordName::IsColorInvalid => "color_invalid".into(),
        RecordName::ReturnCount => "return_count".into(),
        RecordName::ReturnIndex => "return_index".into(),
        RecordName::TimeStamp => "timestamp".into(),
        RecordName::IsTimeStampInvalid => "timestamp_invalid".into(),
        RecordName::Unknown { name, .. } => name.clone(),
        other => format!("{other:?}").to_ascii_lowercase(),
    }
}

fn storage_type(dt: &RecordDataType) -> ScalarType {
    match dt {
        RecordDataType::Single { .. } => ScalarType::F32,
        RecordDataType::Double { .. } | RecordDataType::ScaledInteger { .. } => ScalarType::F64,
        RecordDataType::Integer { min, max } => {
            if *min >= 0 && *max <= u8::MAX as i64 {
                ScalarType::U8
            } else if *min >= 0 && *max <= u16::MAX as i64 {
                ScalarType::U16
            } else if *min >= 0 && *max <= u32::MAX as i64 {
                ScalarType::U32
            } else if *min >= i32::MIN as i64 && *max <= i32::MAX as i64 {
                ScalarType::I32
            } else {
                ScalarType::I64
            }
        }
    }
}

fn limit(v: &Option<RecordValue>, dt: &RecordDataType) -> Option<f64> {
    v.as_ref().and_then(|v| v.to_f64(dt).ok())
}

fn type_range(dt: &RecordDataType) -> Option<(f64, f64)> {
    match dt {
        RecordDataType::Integer { min, max } => Some((*min as f64, *max as f64)),
        RecordDataType::ScaledInteger {
            min,
            max,
            scale,
            offset,
        } => Some((*min as f64 * scale + offset, *max as f64 * scale + offset)),
        RecordDataType::Single { min, max } => Some(((*min)? as f64, (*max)? as f64)),
        RecordDataType::Double { min, max } => Some(((*min)?, (*max)?)),
    }
}

fn rotation(q: &e57::Quaternion) -> [[f64; 3]; 3] {
    let (w, x, y, z) = (q.w, q.x, q.y, q.z);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Where a scan's prototype holds each attribute albedo handles itself.
struct Layout {
    cartesian: bool,
    xyz: [Option<usize>; 3],
    spherical: [Option<usize>; 3],
    cart_invalid: Option<usize>,
    sph_invalid: Option<usize>,
    intensity: Option<usize>,
    intensity_invalid: Option<usize>,
    colours: [Option<usize>; 3],
    row: Option<usize>,
    col: Option<usize>,
}

impl Layout {
    fn of(proto: &[e57::Record], path: &Path, scan_no: usize) -> Result<Layout> {
        let find = |n: RecordName| proto.iter().position(|p| p.name == n);
        let xyz = [
            find(RecordName::CartesianX),
            find(RecordName::CartesianY),
            find(RecordName::CartesianZ),
        ];
        let spherical = [
            find(RecordName::SphericalRange),
            find(RecordName::SphericalAzimuth),
            find(RecordName::SphericalElevation),
        ];
        let cartesian = xyz.iter().all(Option::is_some);
        if !cartesian && !spherical.iter().all(Option::is_some) {
            return Err(Error::bad_input(
                path,
                format!("scan {scan_no} has neither Cartesian nor spherical coordinates"),
            ));
        }
        Ok(Layout {
            cartesian,
            xyz,
            spherical,
            cart_invalid: find(RecordName::CartesianInvalidState),
            sph_invalid: find(RecordName::SphericalInvalidState),
            intensity: find(RecordName::Intensity),
            intensity_invalid: find(RecordName::IsIntensityInvalid),
            colours: [
                find(RecordName::ColorRed),
                find(RecordName::ColorGreen),
                find(RecordName::ColorBlue),
            ],
            row: find(RecordName::RowIndex),
            col: find(RecordName::ColumnIndex),
        })
    }

    fn has_grid(&self) -> bool {
        self.row.is_some() && self.col.is_some()
    }

    /// The records read into albedo's own arrays (the rest become fields).
    fn handled(&self) -> Vec<usize> {
        let [cx, cy, cz] = self.xyz;
        [cx, cy, cz, self.intensity, self.row, self.col]
            .into_iter()
            .chain(self.colours)
            .chain(if self.cartesian {
                [None; 3]
            } else {
                self.spherical
            })
            .flatten()
            .collect()
    }
}

/// Intensity normalisation (offset, span) from the scan's limits, else its
/// type's range.
fn intensity_norm(scan: &e57::PointCloud, layout: &Layout) -> Option<(f64, f64)> {
    layout.intensity.map(|i| {
        let dt = &scan.prototype[i].data_type;
        let lim = scan.intensity_limits.as_ref();
        let lo = lim.and_then(|l| limit(&l.intensity_min, dt));
        let hi = lim.and_then(|l| limit(&l.intensity_max, dt));
        let (tlo, thi) = type_range(dt).unwrap_or((0.0, 1.0));
        let (lo, hi) = (lo.unwrap_or(tlo), hi.unwrap_or(thi));
        (lo, if hi > lo { hi - lo } else { 1.0 })
    })
}

/// The colour's full scale from the scan's limits, else its type's range.
fn colour_limit(scan: &e57::PointCloud, layout: &Layout) -> Option<f64> {
    let i = layout.colours[0]?;
    let dt = &scan.prototype[i].data_type;
    Some(
        scan.color_limits
            .as_ref()
            .and_then(|l| limit(&l.red_max, dt))
            .or_else(|| type_range(dt).map(|r| r.1))
            .unwrap_or(255.0),
    )
}

/// The columns of every scan, filled scan by scan.
#[derive(Default)]
struct Columns {
    cloud: PointCloud,
    intensity: Vec<f32>,
    intensity_scale: Option<(f64, f64)>,
    rgb: [Vec<u16>; 3],
    colour_max: f64,
    row: Vec<u32>,
    col: Vec<u32>,
    fields: Vec<Field>,
    field_index: HashMap<String, usize>,
    origins: Vec<[f64; 3]>,
    scan_of_point: Vec<u32>,
    grid_dims: (u32, u32),
    unknown_origin: bool,
}

impl Columns {
    fn with_capacity(total: usize) -> Self {
        Columns {
            cloud: PointCloud {
                x: Vec::with_capacity(total),
                y: Vec::with_capacity(total),
                z: Vec::with_capacity(total),
                ..Default::default()
            },
            scan_of_point: Vec::with_capacity(total),
            ..Default::default()
        }
    }

    /// (record, field slot) of each attribute kept as a field; a new name
    /// gets a column of `total` capacity.
    fn other_fields(
        &mut self,
        proto: &[e57::Record],
        layout: &Layout,
        total: usize,
    ) -> Vec<(usize, usize)> {
        let handled = layout.handled();
        let mut out = Vec::new();
        for (k, rec) in proto
            .iter()
            .enumerate()
            .filter(|(k, _)| !handled.contains(k))
        {
            let name = field_name(&rec.name);
            let slot = match self.field_index.get(&name) {
                Some(&s) => s,
                None => {
                    self.fields.push(Field {
                        name: name.clone(),
                        data: FieldData::with_capacity(storage_type(&rec.data_type), total),
                    });
                    self.field_index.insert(name, self.fields.len() - 1);
                    self.fields.len() - 1
                }
            };
            out.push((k, slot));
        }
        out
    }

    /// Reads one scan's points into the columns.
    fn read_scan<R: io::Read + io::Seek>(
        &mut self,
        reader: &mut e57::E57Reader<R>,
        (scan, scan_no, scans): (&e57::PointCloud, usize, usize),
        (path, total): (&Path, usize),
    ) -> Result<()> {
        let bad = |e: e57::Error| Error::bad_input(path, e.to_string());
        let proto = &scan.prototype;
        let layout = Layout::of(proto, path, scan_no)?;
        let transform = scan.transform.clone().unwrap_or_default();
        let rot = rotation(&transform.rotation);
        let t = [
            transform.translation.x,
            transform.translation.y,
            transform.translation.z,
        ];
        self.origins.push(t);
        self.unknown_origin |=
            scan.transform.is_none() && scan.description.as_deref() == Some(UNKNOWN_ORIGIN);
        let inten_norm = intensity_norm(scan, &layout);
        if let Some(s) = inten_norm {
            self.intensity_scale.get_or_insert(s);
        }
        if let Some(hi) = colour_limit(scan, &layout) {
            self.colour_max = self.colour_max.max(hi);
        }
        if layout.has_grid() && scans == 1 {
            if let Some(ib) = &scan.index_bounds {
                self.grid_dims = (
                    ib.row_max.map_or(0, |m| (m + 1) as u32),
                    ib.column_max.map_or(0, |m| (m + 1) as u32),
                );
            }
        }
        let others = self.other_fields(proto, &layout, total);
        let start = self.cloud.x.len();
        for values in reader.pointcloud_raw(scan).map_err(bad)? {
            let values = values.map_err(bad)?;
            let get = |k: Option<usize>| -> f64 {
                k.and_then(|k| {
                    values
                        .get(k)
                        .and_then(|v| v.to_f64(&proto[k].data_type).ok())
                })
                .unwrap_or(f64::NAN)
            };
            self.push_point(&layout, &get, (&rot, &t), inten_norm, &others);
            self.scan_of_point.push(scan_no as u32);
        }
        let added = self.cloud.x.len() - start;
        if added as u64 != scan.records {
            return Err(Error::bad_input(
                path,
                format!(
                    "scan {scan_no}: header says {} points, data holds {added}",
                    scan.records
                ),
            ));
        }
        // Fields seen in an earlier scan but absent here get a neutral value.
        for f in self.fields.iter_mut() {
            while f.data.len() < self.cloud.x.len() {
                f.data.push_f64(f64::NAN);
            }
        }
        Ok(())
    }

    /// One point: its position in the file's frame (NaN where the scanner
    /// measured none), intensity, colour, grid cell and other attributes.
    fn push_point(
        &mut self,
        layout: &Layout,
        get: &impl Fn(Option<usize>) -> f64,
        (rot, t): (&[[f64; 3]; 3], &[f64; 3]),
        inten_norm: Option<(f64, f64)>,
        others: &[(usize, usize)],
    ) {
        let (mut px, mut py, mut pz) = if layout.cartesian {
            let [cx, cy, cz] = layout.xyz;
            (get(cx), get(cy), get(cz))
        } else {
            let [sr, sa, se] = layout.spherical;
            let (range, az, el) = (get(sr), get(sa), get(se));
            (
                range * el.cos() * az.cos(),
                range * el.cos() * az.sin(),
                range * el.sin(),
            )
        };
        let invalid_state = if layout.cartesian {
            get(layout.cart_invalid)
        } else {
            get(layout.sph_invalid)
        };
        // 1 = direction only, 2 = invalid: there is no measured position.
        if invalid_state >= 1.0 {
            (px, py, pz) = (f64::NAN, f64::NAN, f64::NAN);
        }
        self.cloud
            .x
            .push(rot[0][0] * px + rot[0][1] * py + rot[0][2] * pz + t[0]);
        self.cloud
            .y
            .push(rot[1][0] * px + rot[1][1] * py + rot[1][2] * pz + t[1]);
        self.cloud
            .z
            .push(rot[2][0] * px + rot[2][1] * py + rot[2][2] * pz + t[2]);
        if let Some((lo, span)) = inten_norm {
            let v = get(layout.intensity);
            let invalid = get(layout.intensity_invalid) >= 1.0;
            self.intensity.push(if invalid {
                f32::NAN
            } else {
                ((v - lo) / span) as f32
            });
        } else if self.intensity_scale.is_some() {
            self.intensity.push(f32::NAN);
        }
        if layout.colours.iter().all(Option::is_some) {
            for (c, &k) in self.rgb.iter_mut().zip(&layout.colours) {
                c.push(get(k).max(0.0) as u16);
            }
        }
        if layout.has_grid() {
            self.row.push(get(layout.row).max(0.0) as u32);
            self.col.push(get(layout.col).max(0.0) as u32);
        }
        for &(k, slot) in others {
            self.fields[slot].data.push_f64(get(Some(k)));
        }
    }

    /// The cloud: intensity, colour, grid (or row indices as a field when
    /// only some scans have them), fields and the scans' origins.
    fn finish(self) -> PointCloud {
        let mut cloud = self.cloud;
        let n = cloud.x.len();
        if let Some((lo, span)) = self.intensity_scale {
            let mut values = self.intensity;
            values.resize(n, f32::NAN);
            cloud.intensity = Some(Intensity {
                source_name: "intensity".into(),
                values,
                kind: IntensityKind::Float,
                source_type: ScalarType::F32,
                full_scale: span,
                offset: lo,
            });
        }
        let [r, g, b] = self.rgb;
        if r.len() == n && n > 0 {
            cloud.rgb = Some(Rgb {
                r,
                g,
                b,
                bits: if self.colour_max > 255.0 { 16 } else { 8 },
            });
        }
        let (row, col) = (self.row, self.col);
        if row.len() == n && n > 0 {
            let rows = self.grid_dims.0.max(row.iter().max().map_or(0, |m| m + 1));
            let cols = self.grid_dims.1.max(col.iter().max().map_or(0, |m| m + 1));
            cloud.grid = Some(Grid {
                rows,
                cols,
                row,
                col,
            });
        } else if !row.is_empty() {
            cloud.fields.push(Field {
                name: "row".into(),
                data: FieldData::U32(row),
            });
        }
        cloud.fields.extend(self.fields);
        let origins = self.origins;
        cloud.origin = if self.unknown_origin {
            SensorOrigin::Unknown
        } else if let [o] = origins[..] {
            SensorOrigin::Single(o)
        } else {
            SensorOrigin::PerScan {
                origins,
                scan: self.scan_of_point,
            }
        };
        cloud.coordinate_resolution = None;
        cloud
    }
}

/// Reads every scan, with notes on what albedo does not keep (images).
pub fn read(path: &Path) -> Result<(PointCloud, Vec<String>)> {
    let bad = |e: e57::Error| Error::bad_input(path, e.to_string());
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len == 0 {
        return Err(Error::bad_input(path, "the file is empty"));
    }
    let mut reader = e57::E57Reader::new(io::BufReader::new(file)).map_err(bad)?;
    let scans = reader.pointclouds();
    if scans.is_empty() {
        // A valid file with no scans (images only, say) holds 0 points.
        return Ok((
            PointCloud::default(),
            vec![format!("{}: no data3D scans: 0 points", path.display())],
        ));
    }
    let total = scans.iter().map(|s| s.records).sum::<u64>() as usize;
    let mut columns = Columns::with_capacity(total);
    for (scan_no, scan) in scans.iter().enumerate() {
        columns.read_scan(&mut reader, (scan, scan_no, scans.len()), (path, total))?;
    }
    let cloud = columns.finish();
    let images = reader.images().len();
    let notes = if images > 0 {
        vec![format!(
            "{images} embedded image(s) are not kept (albedo reads the points)"
        )]
    } else {
        Vec::new()
    };
    Ok((cloud, notes))
}

fn e57_err(e: e57::Error) -> io::Error {
    io::Error::other(e)
}

fn xml_name(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty()
        || s.to_ascii_lowercase().starts_with("xml")
        || s.starts_with(|c: char| c.is_ascii_digit())
    {
        s.insert_str(0, "f_");
    }
    s
}

fn record_type(data: &FieldData) -> RecordDataType {
    let ty = data.scalar_type();
    match ty {
        ScalarType::F32 => RecordDataType::Single {
            min: None,
            max: None,
        },
        ScalarType::F64 => RecordDataType::Double {
            min: None,
            max: None,
        },
        _ => {
            let (lo, hi) = (0..data.len())
                .map(|i| data.get_f64(i) as i64)
                .fold((0i64, 0i64), |(a, b), v| (a.min(v), b.max(v)));
            // Keep the type's range so the file re-reads into the same type.
            let (tlo, thi): (i64, i64) = match ty {
                ScalarType::U8 => (0, u8::MAX as i64),
                ScalarType::I8 => (i8::MIN as i64, i8::MAX as i64),
                ScalarType::U16 => (0, u16::MAX as i64),
                ScalarType::I16 => (i16::MIN as i64, i16::MAX as i64),
                ScalarType::U32 => (0, u32::MAX as i64),
                ScalarType::I32 => (i32::MIN as i64, i32::MAX as i64),
                _ => (lo, hi),
            };
            RecordDataType::Integer {
                min: tlo.min(lo),
                max: thi.max(hi),
            }
        }
    }
}

fn value(data: &FieldData, i: usize) -> RecordValue {
    match data {
        FieldData::F32(v) => RecordValue::Single(v[i]),
        FieldData::F64(v) => RecordValue::Double(v[i]),
        other => RecordValue::Integer(other.get_f64(i) as i64),
    }
}

/// Points start..end of one scan, and its origin.
type Run = (usize, usize, Option<[f64; 3]>);

/// The scans to write, in file order: contiguous runs of one scan index
/// (so the point order is kept), each with its origin; and what is lost.
fn scan_runs(cloud: &PointCloud) -> (Vec<Run>, Vec<String>) {
    let n = cloud.len();
    let mut lost = Vec::new();
    let mut runs: Vec<Run> = Vec::new();
    match &cloud.origin {
        SensorOrigin::PerScan { origins, scan } => {
            let mut start = 0;
            for i in 1..=n {
                if i == n || scan.get(i) != scan.get(start) {
                    let o = scan.get(start).and_then(|&s| origins.get(s as usize));
                    runs.push((start, i, o.copied()));
                    start = i;
                }
            }
        }
        SensorOrigin::Single(o) => runs.push((0, n, Some(*o))),
        SensorOrigin::Unknown => {
            runs.push((0, n, None));
            lost.push("unknown origin: the scan is written without a pose".into());
        }
    }
    (runs, lost)
}

fn double(name: RecordName) -> e57::Record {
    e57::Record {
        name,
        data_type: RecordDataType::Double {
            min: None,
            max: None,
        },
    }
}

/// The colour's full scale, when the cloud has colour.
fn colour_max(cloud: &PointCloud) -> Option<i64> {
    cloud
        .rgb
        .as_ref()
        .map(|c| if c.bits > 8 { 65535 } else { 255 })
}

/// The prototype of every scan: x y z, intensity, colour, grid, invalid
/// state, then the fields in albedo's namespace.
fn prototype(cloud: &PointCloud, fields: &[(String, &FieldData)]) -> Vec<e57::Record> {
    let mut proto = vec![
        double(RecordName::CartesianX),
        double(RecordName::CartesianY),
        double(RecordName::CartesianZ),
    ];
    if cloud.intensity.is_some() {
        proto.push(double(RecordName::Intensity));
    }
    if let Some(max) = colour_max(cloud) {
        for name in [
            RecordName::ColorRed,
            RecordName::ColorGreen,
            RecordName::ColorBlue,
        ] {
            proto.push(e57::Record {
                name,
                data_type: RecordDataType::Integer { min: 0, max },
            });
        }
    }
    if let Some(g) = &cloud.grid {
        for (name, count) in [
            (RecordName::RowIndex, g.rows),
            (RecordName::ColumnIndex, g.cols),
        ] {
            proto.push(e57::Record {
                name,
                data_type: RecordDataType::Integer {
                    min: 0,
                    max: count.max(1) as i64 - 1,
                },
            });
        }
    }
    proto.push(e57::Record {
        name: RecordName::CartesianInvalidState,
        data_type: RecordDataType::Integer { min: 0, max: 2 },
    });
    for (name, data) in fields {
        if name == "cartesian_invalid_state" {
            continue;
        }
        proto.push(e57::Record {
            name: RecordName::Unknown {
                namespace: NAMESPACE.into(),
                name: name.clone(),
            },
            data_type: record_type(data),
        });
    }
    proto
}

/// A scan's pose (its origin; none and a description saying so when the
/// origin is unknown), intensity limits and colour limits.
fn describe_scan<W: io::Read + io::Write + io::Seek>(
    pc: &mut e57::PointCloudWriter<W>,
    cloud: &PointCloud,
    origin: Option<[f64; 3]>,
) {
    match origin {
        None => pc.set_description(Some(UNKNOWN_ORIGIN.into())),
        Some(o) => pc.set_transform(Some(e57::Transform {
            rotation: e57::Quaternion::default(),
            translation: e57::Translation {
                x: o[0],
                y: o[1],
                z: o[2],
            },
        })),
    }
    if let Some(c) = &cloud.intensity {
        pc.set_intensity_limits(Some(e57::IntensityLimits {
            intensity_min: Some(RecordValue::Double(c.offset)),
            intensity_max: Some(RecordValue::Double(c.offset + c.full_scale)),
        }));
    }
    if let Some(max) = colour_max(cloud) {
        let v = |x: i64| Some(RecordValue::Integer(x));
        pc.set_color_limits(Some(e57::ColorLimits {
            red_min: v(0),
            red_max: v(max),
            green_min: v(0),
            green_max: v(max),
            blue_min: v(0),
            blue_max: v(max),
        }));
    }
}

/// Point i's values in the prototype's order, relative to the scan's origin t.
fn point_values(
    cloud: &PointCloud,
    i: usize,
    t: [f64; 3],
    fields: &[(String, &FieldData)],
    invalid_field: Option<&FieldData>,
) -> Vec<RecordValue> {
    let valid = cloud.is_finite(i);
    let coord = |v: f64, t: f64| RecordValue::Double(if valid { v - t } else { 0.0 });
    let mut vals = vec![
        coord(cloud.x[i], t[0]),
        coord(cloud.y[i], t[1]),
        coord(cloud.z[i], t[2]),
    ];
    if let Some(c) = &cloud.intensity {
        vals.push(RecordValue::Double(c.raw(i)));
    }
    if let Some(c) = &cloud.rgb {
        vals.push(RecordValue::Integer(c.r[i] as i64));
        vals.push(RecordValue::Integer(c.g[i] as i64));
        vals.push(RecordValue::Integer(c.b[i] as i64));
    }
    if let Some(g) = &cloud.grid {
        vals.push(RecordValue::Integer(g.row[i] as i64));
        vals.push(RecordValue::Integer(g.col[i] as i64));
    }
    let state = invalid_field.map_or(0, |f| f.get_f64(i) as i64);
    vals.push(RecordValue::Integer(if valid { state } else { 2 }));
    for (name, data) in fields {
        if name != "cartesian_invalid_state" {
            vals.push(value(data, i));
        }
    }
    vals
}

/// Writes one scan per sensor origin (points in each scan's local frame, the
/// origin as its pose), or one scan when the origin is single or unknown.
pub fn write(cloud: &PointCloud, file: std::fs::File) -> io::Result<Vec<String>> {
    let mut writer = e57::E57Writer::new(file, "albedo-file").map_err(e57_err)?;
    writer
        .register_extension(e57::Extension::new(NAMESPACE, NAMESPACE_URL))
        .map_err(e57_err)?;
    let (runs, mut lost) = scan_runs(cloud);
    let mut fields: Vec<(String, &FieldData)> = cloud
        .fields
        .iter()
        .map(|f| (xml_name(&f.name), &f.data))
        .collect();
    let scan_index = match &cloud.origin {
        SensorOrigin::PerScan { scan, .. }
            if cloud.field(crate::cloud::names::SCAN_INDEX).is_none() =>
        {
            Some(FieldData::U32(scan.clone()))
        }
        _ => None,
    };
    if let Some(s) = &scan_index {
        fields.push((crate::cloud::names::SCAN_INDEX.into(), s));
    }
    let invalid_field = cloud.field("cartesian_invalid_state").map(|f| &f.data);
    for (k, (start, end, origin)) in runs.iter().enumerate() {
        let proto = prototype(cloud, &fields);
        let guid = format!("albedo-scan-{k}");
        let mut pc = writer.add_pointcloud(&guid, proto).map_err(e57_err)?;
        describe_scan(&mut pc, cloud, *origin);
        let t = origin.unwrap_or([0.0; 3]);
        for i in *start..*end {
            pc.add_point(point_values(cloud, i, t, &fields, invalid_field))
                .map_err(e57_err)?;
        }
        pc.finalize().map_err(e57_err)?;
    }
    writer.finalize().map_err(e57_err)?;
    if cloud
        .intensity
        .as_ref()
        .is_some_and(|c| c.values.iter().any(|v| v.is_nan()))
    {
        lost.push("NaN intensities are written as NaN without an invalid flag".into());
    }
    Ok(lost)
}
