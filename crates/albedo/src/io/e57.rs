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
        return Err(Error::bad_input(path, "no data3D scans in the file"));
    }
    let total: u64 = scans.iter().map(|s| s.records).sum();
    let mut cloud = PointCloud {
        x: Vec::with_capacity(total as usize),
        y: Vec::with_capacity(total as usize),
        z: Vec::with_capacity(total as usize),
        ..Default::default()
    };
    let mut intensity: Vec<f32> = Vec::new();
    let mut intensity_scale: Option<(f64, f64)> = None;
    let (mut r, mut g, mut b) = (Vec::new(), Vec::new(), Vec::new());
    let mut colour_max = 0.0f64;
    let (mut row, mut col) = (Vec::new(), Vec::new());
    let mut fields: Vec<Field> = Vec::new();
    let mut field_index: HashMap<String, usize> = HashMap::new();
    let mut origins = Vec::new();
    let mut scan_of_point: Vec<u32> = Vec::with_capacity(total as usize);
    let mut grid_dims = (0u32, 0u32);
    let mut unknown_origin = false;
    for (scan_no, scan) in scans.iter().enumerate() {
        let proto = &scan.prototype;
        let find = |n: RecordName| proto.iter().position(|p| p.name == n);
        let (cx, cy, cz) = (
            find(RecordName::CartesianX),
            find(RecordName::CartesianY),
            find(RecordName::CartesianZ),
        );
        let (sr, sa, se) = (
            find(RecordName::SphericalRange),
            find(RecordName::SphericalAzimuth),
            find(RecordName::SphericalElevation),
        );
        let cartesian = cx.is_some() && cy.is_some() && cz.is_some();
        let spherical = sr.is_some() && sa.is_some() && se.is_some();
        if !cartesian && !spherical {
            return Err(Error::bad_input(
                path,
                format!("scan {scan_no} has neither Cartesian nor spherical coordinates"),
            ));
        }
        let cart_invalid = find(RecordName::CartesianInvalidState);
        let sph_invalid = find(RecordName::SphericalInvalidState);
        let inten = find(RecordName::Intensity);
        let inten_invalid = find(RecordName::IsIntensityInvalid);
        let colours = [
            find(RecordName::ColorRed),
            find(RecordName::ColorGreen),
            find(RecordName::ColorBlue),
        ];
        let (ri, ci) = (find(RecordName::RowIndex), find(RecordName::ColumnIndex));
        let transform = scan.transform.clone().unwrap_or_default();
        let rot = rotation(&transform.rotation);
        let t = [
            transform.translation.x,
            transform.translation.y,
            transform.translation.z,
        ];
        origins.push(t);
        unknown_origin |=
            scan.transform.is_none() && scan.description.as_deref() == Some(UNKNOWN_ORIGIN);
        // Intensity normalisation from the scan's limits, else its type's range.
        let inten_norm = inten.map(|i| {
            let dt = &proto[i].data_type;
            let lim = scan.intensity_limits.as_ref();
            let lo = lim.and_then(|l| limit(&l.intensity_min, dt));
            let hi = lim.and_then(|l| limit(&l.intensity_max, dt));
            let (tlo, thi) = type_range(dt).unwrap_or((0.0, 1.0));
            let (lo, hi) = (lo.unwrap_or(tlo), hi.unwrap_or(thi));
            (lo, if hi > lo { hi - lo } else { 1.0 })
        });
        if let Some(s) = inten_norm {
            intensity_scale.get_or_insert(s);
        }
        if let Some(i) = colours[0] {
            let dt = &proto[i].data_type;
            let hi = scan
                .color_limits
                .as_ref()
                .and_then(|l| limit(&l.red_max, dt))
                .or_else(|| type_range(dt).map(|r| r.1))
                .unwrap_or(255.0);
            colour_max = colour_max.max(hi);
        }
        if ri.is_some() && ci.is_some() && scans.len() == 1 {
            if let Some(ib) = &scan.index_bounds {
                grid_dims = (
                    ib.row_max.map_or(0, |m| (m + 1) as u32),
                    ib.column_max.map_or(0, |m| (m + 1) as u32),
                );
            }
        }
        let handled: Vec<usize> = [cx, cy, cz, inten, ri, ci]
            .into_iter()
            .chain(colours)
            .chain(if cartesian { [None; 3] } else { [sr, sa, se] })
            .flatten()
            .collect();
        let others: Vec<(usize, usize)> = proto
            .iter()
            .enumerate()
            .filter(|(k, _)| !handled.contains(k))
            .map(|(k, rec)| {
                let name = field_name(&rec.name);
                let slot = *field_index.entry(name.clone()).or_insert_with(|| {
                    fields.push(Field {
                        name,
                        data: FieldData::with_capacity(
                            storage_type(&rec.data_type),
                            total as usize,
                        ),
                    });
                    fields.len() - 1
                });
                (k, slot)
            })
            .collect();
        // Fields seen in an earlier scan but absent here get a neutral value.
        let start = cloud.x.len();
        let iter = reader.pointcloud_raw(scan).map_err(bad)?;
        for values in iter {
            let values = values.map_err(bad)?;
            let get = |k: Option<usize>| -> f64 {
                k.and_then(|k| {
                    values
                        .get(k)
                        .and_then(|v| v.to_f64(&proto[k].data_type).ok())
                })
                .unwrap_or(f64::NAN)
            };
            let (mut px, mut py, mut pz) = if cartesian {
                (get(cx), get(cy), get(cz))
            } else {
                let (range, az, el) = (get(sr), get(sa), get(se));
                (
                    range * el.cos() * az.cos(),
                    range * el.cos() * az.sin(),
                    range * el.sin(),
                )
            };
            let invalid_state = if cartesian {
                get(cart_invalid)
            } else {
                get(sph_invalid)
            };
            // 1 = direction only, 2 = invalid: there is no measured position.
            if invalid_state >= 1.0 {
                (px, py, pz) = (f64::NAN, f64::NAN, f64::NAN);
            }
            let world = [
                rot[0][0] * px + rot[0][1] * py + rot[0][2] * pz + t[0],
                rot[1][0] * px + rot[1][1] * py + rot[1][2] * pz + t[1],
                rot[2][0] * px + rot[2][1] * py + rot[2][2] * pz + t[2],
            ];
            cloud.x.push(world[0]);
            cloud.y.push(world[1]);
            cloud.z.push(world[2]);
            scan_of_point.push(scan_no as u32);
            if let Some((lo, span)) = inten_norm {
                let v = get(inten);
                let invalid = get(inten_invalid) >= 1.0;
                intensity.push(if invalid {
                    f32::NAN
                } else {
                    ((v - lo) / span) as f32
                });
            } else if intensity_scale.is_some() {
                intensity.push(f32::NAN);
            }
            if colours.iter().all(Option::is_some) {
                r.push(get(colours[0]).max(0.0) as u16);
                g.push(get(colours[1]).max(0.0) as u16);
                b.push(get(colours[2]).max(0.0) as u16);
            }
            if ri.is_some() && ci.is_some() {
                row.push(get(ri).max(0.0) as u32);
                col.push(get(ci).max(0.0) as u32);
            }
            for &(k, slot) in &others {
                fields[slot].data.push_f64(get(Some(k)));
            }
        }
        let added = cloud.x.len() - start;
        if added as u64 != scan.records {
            return Err(Error::bad_input(
                path,
                format!(
                    "scan {scan_no}: header says {} points, data holds {added}",
                    scan.records
                ),
            ));
        }
        for f in fields.iter_mut() {
            while f.data.len() < cloud.x.len() {
                f.data.push_f64(f64::NAN);
            }
        }
    }
    let n = cloud.x.len();
    if let Some((lo, span)) = intensity_scale {
        intensity.resize(n, f32::NAN);
        cloud.intensity = Some(Intensity {
            source_name: "intensity".into(),
            values: intensity,
            kind: IntensityKind::Float,
            source_type: ScalarType::F32,
            full_scale: span,
            offset: lo,
        });
    }
    if r.len() == n && n > 0 {
        cloud.rgb = Some(Rgb {
            r,
            g,
            b,
            bits: if colour_max > 255.0 { 16 } else { 8 },
        });
    }
    if row.len() == n && n > 0 {
        let rows = grid_dims.0.max(row.iter().max().map_or(0, |m| m + 1));
        let cols = grid_dims.1.max(col.iter().max().map_or(0, |m| m + 1));
        cloud.grid = Some(Grid {
            rows,
            cols,
            row,
            col,
        });
    } else if !row.is_empty() {
        // Some scans only: keep the indices as fields rather than a grid.
        cloud.fields.push(Field {
            name: "row".into(),
            data: FieldData::U32(row),
        });
    }
    cloud.fields.extend(fields);
    cloud.origin = if unknown_origin {
        SensorOrigin::Unknown
    } else if origins.len() == 1 {
        SensorOrigin::Single(origins[0])
    } else {
        SensorOrigin::PerScan {
            origins,
            scan: scan_of_point,
        }
    };
    cloud.coordinate_resolution = None;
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

/// Writes one scan per sensor origin (points in each scan's local frame, the
/// origin as its pose), or one scan when the origin is single or unknown.
pub fn write(cloud: &PointCloud, file: std::fs::File) -> io::Result<Vec<String>> {
    let mut lost = Vec::new();
    let n = cloud.len();
    let mut writer = e57::E57Writer::new(file, "albedo-file").map_err(e57_err)?;
    writer
        .register_extension(e57::Extension::new(NAMESPACE, NAMESPACE_URL))
        .map_err(e57_err)?;
    // Scans in file order: contiguous runs of one scan index keep point order.
    let mut runs: Vec<(usize, usize, Option<[f64; 3]>)> = Vec::new();
    match &cloud.origin {
        SensorOrigin::PerScan { origins, scan } => {
            let mut start = 0;
            for i in 1..=n {
                if i == n || scan[i] != scan[start] {
                    runs.push((start, i, origins.get(scan[start] as usize).copied()));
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
    for (k, (start, end, origin)) in runs.iter().enumerate() {
        let t = origin.unwrap_or([0.0; 3]);
        let mut proto = vec![
            e57::Record {
                name: RecordName::CartesianX,
                data_type: RecordDataType::Double {
                    min: None,
                    max: None,
                },
            },
            e57::Record {
                name: RecordName::CartesianY,
                data_type: RecordDataType::Double {
                    min: None,
                    max: None,
                },
            },
            e57::Record {
                name: RecordName::CartesianZ,
                data_type: RecordDataType::Double {
                    min: None,
                    max: None,
                },
            },
        ];
        if cloud.intensity.is_some() {
            proto.push(e57::Record {
                name: RecordName::Intensity,
                data_type: RecordDataType::Double {
                    min: None,
                    max: None,
                },
            });
        }
        let colour_max = cloud
            .rgb
            .as_ref()
            .map(|c| if c.bits > 8 { 65535 } else { 255 });
        if let Some(max) = colour_max {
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
            proto.push(e57::Record {
                name: RecordName::RowIndex,
                data_type: RecordDataType::Integer {
                    min: 0,
                    max: g.rows.max(1) as i64 - 1,
                },
            });
            proto.push(e57::Record {
                name: RecordName::ColumnIndex,
                data_type: RecordDataType::Integer {
                    min: 0,
                    max: g.cols.max(1) as i64 - 1,
                },
            });
        }
        let invalid_slot = proto.len();
        proto.push(e57::Record {
            name: RecordName::CartesianInvalidState,
            data_type: RecordDataType::Integer { min: 0, max: 2 },
        });
        let skip_invalid_field = cloud.field("cartesian_invalid_state").is_some();
        for (name, data) in &fields {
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
        let guid = format!("albedo-scan-{k}");
        let mut pc = writer.add_pointcloud(&guid, proto).map_err(e57_err)?;
        if origin.is_none() {
            pc.set_description(Some(UNKNOWN_ORIGIN.into()));
        }
        if let Some(o) = origin {
            pc.set_transform(Some(e57::Transform {
                rotation: e57::Quaternion::default(),
                translation: e57::Translation {
                    x: o[0],
                    y: o[1],
                    z: o[2],
                },
            }));
        }
        if let Some(c) = &cloud.intensity {
            pc.set_intensity_limits(Some(e57::IntensityLimits {
                intensity_min: Some(RecordValue::Double(c.offset)),
                intensity_max: Some(RecordValue::Double(c.offset + c.full_scale)),
            }));
        }
        if let Some(max) = colour_max {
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
        for i in *start..*end {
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
            debug_assert_eq!(vals.len(), invalid_slot);
            let state = if skip_invalid_field {
                cloud
                    .field("cartesian_invalid_state")
                    .map_or(0, |f| f.data.get_f64(i) as i64)
            } else {
                0
            };
            vals.push(RecordValue::Integer(if valid { state } else { 2 }));
            for (name, data) in &fields {
                if name != "cartesian_invalid_state" {
                    vals.push(value(data, i));
                }
            }
            pc.add_point(vals).map_err(e57_err)?;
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
