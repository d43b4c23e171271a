//! A subset of a cloud's points, every channel kept: for splitting a file
//! by a field (flight lines, scans) and for tiles.

use super::{Field, FieldData, Grid, Intensity, PointCloud, Rgb, SensorOrigin};

fn gather<T: Copy>(v: &[T], idx: &[usize]) -> Vec<T> {
    idx.iter().filter_map(|&i| v.get(i).copied()).collect()
}

impl FieldData {
    /// The values at `idx`, in that order (indices out of range are skipped).
    pub fn gather(&self, idx: &[usize]) -> FieldData {
        match self {
            FieldData::U8(v) => FieldData::U8(gather(v, idx)),
            FieldData::I8(v) => FieldData::I8(gather(v, idx)),
            FieldData::U16(v) => FieldData::U16(gather(v, idx)),
            FieldData::I16(v) => FieldData::I16(gather(v, idx)),
            FieldData::U32(v) => FieldData::U32(gather(v, idx)),
            FieldData::I32(v) => FieldData::I32(gather(v, idx)),
            FieldData::U64(v) => FieldData::U64(gather(v, idx)),
            FieldData::I64(v) => FieldData::I64(gather(v, idx)),
            FieldData::F32(v) => FieldData::F32(gather(v, idx)),
            FieldData::F64(v) => FieldData::F64(gather(v, idx)),
        }
    }
}

impl PointCloud {
    /// The points at `idx` (in that order; indices out of range are
    /// skipped) with every channel: intensity with its source's scale,
    /// colour, grid cells, each point's sensor origin and every field.
    pub fn select(&self, idx: &[usize]) -> PointCloud {
        let idx: Vec<usize> = idx.iter().copied().filter(|&i| i < self.len()).collect();
        PointCloud {
            x: gather(&self.x, &idx),
            y: gather(&self.y, &idx),
            z: gather(&self.z, &idx),
            intensity: self.intensity.as_ref().map(|c| Intensity {
                values: gather(&c.values, &idx),
                ..c.clone_without_values()
            }),
            rgb: self.rgb.as_ref().map(|c| Rgb {
                r: gather(&c.r, &idx),
                g: gather(&c.g, &idx),
                b: gather(&c.b, &idx),
                bits: c.bits,
            }),
            fields: self
                .fields
                .iter()
                .map(|f| Field {
                    name: f.name.clone(),
                    data: f.data.gather(&idx),
                })
                .collect(),
            origin: match &self.origin {
                SensorOrigin::PerScan { origins, scan } => SensorOrigin::PerScan {
                    origins: origins.clone(),
                    scan: gather(scan, &idx),
                },
                other => other.clone(),
            },
            grid: self.grid.as_ref().map(|g| Grid {
                rows: g.rows,
                cols: g.cols,
                row: gather(&g.row, &idx),
                col: gather(&g.col, &idx),
            }),
            coordinate_resolution: self.coordinate_resolution,
            coordinate_offset: self.coordinate_offset,
        }
    }
}

impl Intensity {
    pub(crate) fn clone_without_values(&self) -> Intensity {
        Intensity {
            source_name: self.source_name.clone(),
            values: Vec::new(),
            kind: self.kind,
            source_type: self.source_type,
            full_scale: self.full_scale,
            offset: self.offset,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_subset_keeps_every_channel_in_the_order_asked() {
        let mut c = PointCloud {
            x: vec![0.0, 1.0, 2.0],
            y: vec![0.0; 3],
            z: vec![0.0; 3],
            origin: SensorOrigin::PerScan {
                origins: vec![[0.0; 3], [9.0; 3]],
                scan: vec![0, 1, 1],
            },
            ..Default::default()
        };
        c.set_field("label", FieldData::U16(vec![5, 6, 7]));
        let s = c.select(&[2, 0, 7]);
        assert_eq!(s.x, vec![2.0, 0.0]);
        assert_eq!(s.field("label").unwrap().data, FieldData::U16(vec![7, 5]));
        assert_eq!(s.origin.of_point(0), Some([9.0; 3]));
        assert!(s.check_lengths().is_ok());
    }
}
