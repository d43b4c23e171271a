//! An input split by a field (`--by point_source_id`: the flight lines of
//! an airborne file): each group is calibrated as an input of its own,
//! with its own gain, and its k_d is mapped from its own points only, so
//! that two strips over one spot are two measurements of it. The results
//! go back into the input's point order.

use super::geometry::Geometry;
use super::reflectance::PreparedScan;
use crate::cloud::{filled, names, FieldData};
use crate::error::{Error, Result};
use std::collections::BTreeMap;

/// Where a group's points lie in its input: the input's index among the
/// scans and the points' indices in it.
pub struct Membership {
    pub scan: usize,
    pub idx: Vec<usize>,
}

/// The groups of every scan by `field`, as scans of their own (each
/// scan's groups in increasing order of the field's value), and where
/// their points lie.
pub fn split_by(
    scans: &[PreparedScan],
    field: &str,
) -> Result<(Vec<PreparedScan>, Vec<Membership>)> {
    let mut parts = Vec::new();
    let mut members = Vec::new();
    for (s, scan) in scans.iter().enumerate() {
        for (value, idx) in groups_of(scan, field)? {
            parts.push(part_of(scan, &idx, format!("{field}={value}")));
            members.push(Membership { scan: s, idx });
        }
    }
    Ok((parts, members))
}

/// The point indices of each value of `field` (which must hold integer
/// ids: a point with another value stops the job, naming it).
fn groups_of(scan: &PreparedScan, field: &str) -> Result<BTreeMap<i64, Vec<usize>>> {
    let Some(f) = scan.cloud.field(field) else {
        return Err(Error::bad_input(
            &scan.input,
            format!(
                "has no field {field} to split by (--by); its fields: {}",
                scan.cloud.field_names().join(" ")
            ),
        ));
    };
    let mut groups: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
    for i in 0..f.data.len() {
        let v = f.data.get_f64(i);
        if !v.is_finite() || v.fract() != 0.0 || v.abs() > 9.0e15 {
            return Err(Error::bad_input(
                &scan.input,
                format!(
                    "point {i} has {field} = {v}: --by needs integer ids (a flight line, a scan)"
                ),
            ));
        }
        groups.entry(v as i64).or_default().push(i);
    }
    Ok(groups)
}

fn gather<T: Copy>(v: &[T], idx: &[usize]) -> Vec<T> {
    idx.iter().filter_map(|&i| v.get(i).copied()).collect()
}

/// The points `idx` of `scan` as a scan of their own, named by `group`.
fn part_of(scan: &PreparedScan, idx: &[usize], group: String) -> PreparedScan {
    PreparedScan {
        input: scan.input.clone(),
        group: Some(group),
        cloud: scan.cloud.select(idx),
        geometry: Geometry {
            range: gather(&scan.geometry.range, idx),
            incidence_deg: gather(&scan.geometry.incidence_deg, idx),
            computed: scan.geometry.computed,
        },
        ring: scan.ring.as_ref().map(|r| gather(r, idx)),
        sensor_position: scan.sensor_position.clone(),
    }
}

/// The k_d map's fields of every group (`kd kd_stderr ks`, and
/// `kd_material`) put back into their inputs at their points' places.
pub fn scatter_kd_fields(
    parts: &[PreparedScan],
    members: &[Membership],
    scans: &mut [PreparedScan],
) {
    for (s, scan) in scans.iter_mut().enumerate() {
        let n = scan.cloud.len();
        let mine: Vec<(&PreparedScan, &Membership)> = parts
            .iter()
            .zip(members)
            .filter(|(_, m)| m.scan == s)
            .collect();
        for name in [names::KD, names::KD_STDERR, names::KS] {
            let mut values = filled(n, f32::NAN);
            for (part, m) in &mine {
                if let Some(FieldData::F32(v)) = part.cloud.field(name).map(|f| &f.data) {
                    put(&mut values, &m.idx, v);
                }
            }
            scan.cloud.set_field(name, FieldData::F32(values));
        }
        let with_materials = mine
            .iter()
            .any(|(p, _)| p.cloud.field("kd_material").is_some());
        if with_materials {
            let mut ids = filled(n, -1i32);
            for (part, m) in &mine {
                if let Some(FieldData::I32(v)) = part.cloud.field("kd_material").map(|f| &f.data) {
                    put(&mut ids, &m.idx, v);
                }
            }
            scan.cloud.set_field("kd_material", FieldData::I32(ids));
        }
    }
}

fn put<T: Copy>(into: &mut [T], idx: &[usize], values: &[T]) {
    for (&i, &v) in idx.iter().zip(values) {
        if let Some(slot) = into.get_mut(i) {
            *slot = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud;
    use std::path::PathBuf;

    /// Whether every point of `cloud` is in one of the groups.
    fn covers(members: &[Membership], cloud: &PointCloud) -> bool {
        let mut seen = vec![false; cloud.len()];
        for m in members {
            for &i in &m.idx {
                seen[i] = true;
            }
        }
        seen.iter().all(|&s| s)
    }

    fn scan(ids: Vec<u16>) -> PreparedScan {
        let n = ids.len();
        let mut cloud = PointCloud {
            x: (0..n).map(|i| i as f64).collect(),
            y: vec![0.0; n],
            z: vec![0.0; n],
            ..Default::default()
        };
        cloud.set_field("point_source_id", FieldData::U16(ids));
        PreparedScan {
            input: PathBuf::from("strips.las"),
            group: None,
            cloud,
            geometry: Geometry {
                range: (0..n).map(|i| i as f32 + 10.0).collect(),
                incidence_deg: vec![5.0; n],
                computed: true,
            },
            ring: None,
            sensor_position: "the file".into(),
        }
    }

    #[test]
    fn groups_keep_their_points_and_come_back_in_the_input_order() {
        let mut scans = vec![scan(vec![7, 3, 7, 3, 9])];
        let (mut parts, members) = split_by(&scans, "point_source_id").unwrap();
        assert_eq!(parts.len(), 3);
        assert_eq!(parts[0].name(), "strips:point_source_id=3");
        assert_eq!(parts[0].geometry.range, vec![11.0, 13.0]);
        assert!(covers(&members, &scans[0].cloud));
        for p in &mut parts {
            let kd: Vec<f32> = p.cloud.x.iter().map(|&x| x as f32 * 2.0).collect();
            p.cloud.set_field(names::KD, FieldData::F32(kd));
        }
        scatter_kd_fields(&parts, &members, &mut scans);
        let Some(FieldData::F32(kd)) = scans[0].cloud.field(names::KD).map(|f| &f.data) else {
            panic!("no kd");
        };
        assert_eq!(kd, &vec![0.0, 2.0, 4.0, 6.0, 8.0]);
        assert!(matches!(
            scans[0].cloud.field(names::KS).map(|f| &f.data),
            Some(FieldData::F32(v)) if v.iter().all(|x| x.is_nan())
        ));
    }

    #[test]
    fn a_missing_or_fractional_field_is_refused_with_its_name() {
        let scans = vec![scan(vec![1, 2])];
        let e = split_by(&scans, "flight_line").err().unwrap().to_string();
        assert!(
            e.contains("no field flight_line") && e.contains("point_source_id"),
            "{e}"
        );
        let mut s = scan(vec![1, 2]);
        s.cloud
            .set_field("gps_time", FieldData::F64(vec![1.5, 2.0]));
        let e = split_by(&[s], "gps_time").err().unwrap().to_string();
        assert!(e.contains("integer ids"), "{e}");
    }
}
