//! The info job: what a file holds, from its points.

use super::inputs::read_cloud;
use super::Log;
use crate::error::Result;
use crate::io::ReadOptions;
use crate::stats::summarise_fields;
use crate::SensorOrigin;
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Serialize)]
pub struct FieldInfo {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub min: f64,
    pub max: f64,
    pub nan: usize,
}

#[derive(Debug, Serialize)]
pub struct Bounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

#[derive(Debug, Serialize)]
pub struct IntensityInfo {
    /// The channel it came from.
    pub field: String,
    pub source_type: String,
    pub kind: String,
    pub full_scale: f64,
    pub offset: f64,
}

/// What `albedo info` reports (its `--json` keys).
#[derive(Debug, Serialize)]
pub struct InfoReport {
    pub file: String,
    pub format: String,
    /// Every record, invalid ones included.
    pub points: usize,
    pub invalid: usize,
    pub fields: Vec<FieldInfo>,
    pub bounds: Option<Bounds>,
    /// The one sensor origin, when all scans share it.
    pub origin: Option<[f64; 3]>,
    pub scan_origins: Vec<[f64; 3]>,
    pub grid: Option<[u32; 2]>,
    pub intensity: Option<IntensityInfo>,
    /// True when the file stores one origin per scan.
    #[serde(skip)]
    pub per_scan: bool,
}

pub fn run(path: &Path, read: &ReadOptions, log: &mut Log) -> Result<InfoReport> {
    let read = read_cloud(path, read, log)?;
    let cloud = &read.cloud;
    let (origin, scan_origins): (Option<[f64; 3]>, Vec<[f64; 3]>) = match &cloud.origin {
        SensorOrigin::Unknown => (None, vec![]),
        SensorOrigin::Single(o) => (Some(*o), vec![*o]),
        SensorOrigin::PerScan { origins, .. } => {
            let same = origins.windows(2).all(|w| w[0] == w[1]);
            (
                same.then(|| origins.first().copied()).flatten(),
                origins.clone(),
            )
        }
    };
    Ok(InfoReport {
        file: path.display().to_string(),
        format: read.format.name().to_string(),
        points: cloud.len(),
        invalid: cloud.invalid_count(),
        fields: summarise_fields(cloud)
            .into_iter()
            .map(|f| FieldInfo {
                name: f.name,
                type_name: f.type_name,
                min: f.min,
                max: f.max,
                nan: f.nan,
            })
            .collect(),
        bounds: cloud.bounds().map(|(min, max)| Bounds { min, max }),
        origin,
        scan_origins,
        grid: cloud.grid.as_ref().map(|g| [g.rows, g.cols]),
        intensity: cloud.intensity.as_ref().map(|c| IntensityInfo {
            field: c.source_name.clone(),
            source_type: c.source_type.name().to_string(),
            kind: format!("{:?}", c.kind).to_lowercase(),
            full_scale: c.full_scale,
            offset: c.offset,
        }),
        per_scan: matches!(cloud.origin, SensorOrigin::PerScan { .. }),
    })
}
