//! KITTI Velodyne `.bin`: little-endian f32 records (x, y, z, intensity), no
//! header, in the sensor frame. The SemanticKITTI `.label` sidecar (one u32
//! per point: `label & 0xFFFF` the class, `>> 16` the instance) is found as
//! NAME.label next to the `.bin` or as ../labels/NAME.label.

use crate::bail_format;
use crate::cloud::{names, FieldData, Intensity, PointCloud, SensorOrigin};
use crate::error::{Error, FormatError, Result};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

const RECORD: usize = 16;

pub fn parse(bytes: &[u8]) -> Result<PointCloud, FormatError> {
    if !bytes.len().is_multiple_of(RECORD) {
        bail_format!(
            "file size {} is not a multiple of 16 bytes (KITTI records are x, y, z, intensity as f32)",
            bytes.len()
        );
    }
    let n = bytes.len() / RECORD;
    let f = |i: usize, k: usize| {
        let at = i * RECORD + k * 4;
        f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
    };
    let intensity: Vec<f32> = (0..n).map(|i| f(i, 3)).collect();
    Ok(PointCloud {
        x: (0..n).map(|i| f(i, 0) as f64).collect(),
        y: (0..n).map(|i| f(i, 1) as f64).collect(),
        z: (0..n).map(|i| f(i, 2) as f64).collect(),
        intensity: Some(Intensity::from_raw(
            names::INTENSITY,
            &FieldData::F32(intensity),
        )),
        origin: SensorOrigin::Single([0.0; 3]),
        ..Default::default()
    })
}

/// Where a SemanticKITTI label file for `bin` would be.
pub fn label_candidates(bin: &Path) -> Vec<PathBuf> {
    let mut out = vec![bin.with_extension("label")];
    if let (Some(dir), Some(stem)) = (bin.parent(), bin.file_stem()) {
        let mut p = dir.join("..").join("labels").join(stem);
        p.set_extension("label");
        out.push(p);
    }
    out
}

/// Adds `label` and `instance` from a sidecar, if there is one.
pub fn attach_labels(bin: &Path, cloud: &mut PointCloud) -> Result<Option<String>> {
    let Some(path) = label_candidates(bin).into_iter().find(|p| p.is_file()) else {
        return Ok(None);
    };
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    if bytes.len() != cloud.len() * 4 {
        return Err(Error::bad_input(
            &path,
            format!(
                "label file holds {} values (of 4 bytes), {} holds {} points",
                bytes.len() as f64 / 4.0,
                bin.display(),
                cloud.len()
            ),
        ));
    }
    let raw = bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]));
    let (label, instance): (Vec<u16>, Vec<u16>) =
        raw.map(|v| ((v & 0xFFFF) as u16, (v >> 16) as u16)).unzip();
    cloud.set_field(names::LABEL, FieldData::U16(label));
    cloud.set_field(names::INSTANCE, FieldData::U16(instance));
    Ok(Some(format!("labels from {}", path.display())))
}

/// Writes x, y, z and intensity (normalised, as KITTI's remission) as f32.
pub fn write<W: Write>(cloud: &PointCloud, w: &mut W) -> io::Result<Vec<String>> {
    let mut buf = Vec::with_capacity(1 << 16);
    for i in 0..cloud.len() {
        let intensity = cloud.intensity.as_ref().map_or(0.0, |c| c.values[i]);
        for v in [
            cloud.x[i] as f32,
            cloud.y[i] as f32,
            cloud.z[i] as f32,
            intensity,
        ] {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        if buf.len() >= 1 << 16 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)?;
    let mut lost: Vec<String> = Vec::new();
    if cloud.intensity.is_none() {
        lost.push("no intensity: written as 0".into());
    }
    if cloud.rgb.is_some() {
        lost.push("red, green, blue".into());
    }
    if cloud.grid.is_some() {
        lost.push("the scan grid (row, column)".into());
    }
    for f in &cloud.fields {
        if f.name != names::LABEL && f.name != names::INSTANCE {
            lost.push(f.name.clone());
        }
    }
    if !matches!(cloud.origin, SensorOrigin::Single(o) if o == [0.0; 3]) {
        lost.push("the sensor origin (KITTI implies (0, 0, 0))".into());
    }
    Ok(lost)
}

/// Writes the `label`/`instance` fields, if any, as NAME.label beside `bin`.
pub fn write_labels(bin: &Path, cloud: &PointCloud) -> Result<()> {
    let label = cloud.field(names::LABEL);
    let instance = cloud.field(names::INSTANCE);
    if label.is_none() && instance.is_none() {
        return Ok(());
    }
    let path = bin.with_extension("label");
    super::atomic_write(&path, |w| {
        for i in 0..cloud.len() {
            let l = label.map_or(0, |f| f.data.get_f64(i) as u32 & 0xFFFF);
            let inst = instance.map_or(0, |f| f.data.get_f64(i) as u32 & 0xFFFF);
            w.write_all(&(l | (inst << 16)).to_le_bytes())?;
        }
        Ok(())
    })
}
