//! nuScenes LIDAR_TOP `.pcd.bin`: little-endian f32 records (x, y, z,
//! intensity 0..255, ring), no header, in the sensor frame.

use crate::bail_format;
use crate::cloud::{names, FieldData, Intensity, PointCloud, SensorOrigin};
use crate::error::FormatError;

const RECORD: usize = 20;

pub fn parse(bytes: &[u8]) -> Result<PointCloud, FormatError> {
    if !bytes.len().is_multiple_of(RECORD) {
        bail_format!(
            "file size {} is not a multiple of 20 bytes (nuScenes records are x, y, z, intensity, ring as f32)",
            bytes.len()
        );
    }
    let n = bytes.len() / RECORD;
    let f = |i: usize, k: usize| {
        let at = i * RECORD + k * 4;
        f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
    };
    let intensity: Vec<f32> = (0..n).map(|i| f(i, 3)).collect();
    let ring: Vec<f32> = (0..n).map(|i| f(i, 4)).collect();
    // The ring is a beam index stored as a float: keep it as an integer when it is one.
    let ring = if ring
        .iter()
        .all(|r| r.fract() == 0.0 && (0.0..=65535.0).contains(r))
    {
        FieldData::U16(ring.iter().map(|&r| r as u16).collect())
    } else {
        FieldData::F32(ring)
    };
    let mut cloud = PointCloud {
        x: (0..n).map(|i| f(i, 0) as f64).collect(),
        y: (0..n).map(|i| f(i, 1) as f64).collect(),
        z: (0..n).map(|i| f(i, 2) as f64).collect(),
        intensity: Some(Intensity::from_raw(
            names::INTENSITY,
            &FieldData::F32(intensity),
        )),
        origin: SensorOrigin::Single([0.0; 3]),
        ..Default::default()
    };
    cloud.set_field(names::RING, ring);
    Ok(cloud)
}
