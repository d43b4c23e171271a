//! The stages of the pipeline on small clouds made of arbitrary bytes —
//! NaN and infinite coordinates, duplicates, collinear points, zero
//! intensity, one point — must give results or errors, never panic:
//! normals (PCA, robust, grid), range and incidence, self-calibration, the
//! k_d map, region growing, ROC and a picture.
#![no_main]
use albedo::cloud::{Grid, SensorOrigin};
use albedo::geometry::{estimate_normals, range_and_incidence, NeighbourMode, NormalMethod, NormalOptions};
use albedo::reflectance::selfcal::{calibrate_scan, SelfCalOptions};
use albedo::reflectance::{kd_map, Attenuation, KdOptions};
use albedo::render::image::{render_rgb, RenderOptions, View};
use albedo::segment::{region_grow, RegionOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&control, body)) = data.split_first() else {
        return;
    };
    // Up to 64 points of (x, y, z, intensity) as f32, KITTI's layout.
    let body = &body[..body.len().min(64 * 16) / 16 * 16];
    let Ok(mut cloud) = albedo::io::kitti::parse(body) else {
        return;
    };
    let n = cloud.len();
    cloud.origin = SensorOrigin::Single([0.0, 0.0, 1.5]);
    if control & 1 == 1 {
        let cols = (n as u32).clamp(1, 8);
        cloud.grid = Some(Grid {
            rows: (n as u32).div_ceil(cols).max(1),
            cols,
            row: (0..n as u32).map(|i| i / cols).collect(),
            col: (0..n as u32).map(|i| i % cols).collect(),
        });
    }
    let options = NormalOptions {
        k: (control & 2 == 2).then_some(3 + (control as usize >> 4) % 8),
        method: match (control >> 2) & 3 {
            0 => NormalMethod::Pca,
            1 => NormalMethod::Robust,
            _ => NormalMethod::Auto,
        },
        neighbours: if control & 1 == 1 {
            NeighbourMode::Grid
        } else {
            NeighbourMode::Knn
        },
        ..Default::default()
    };
    let Ok(normals) = estimate_normals(&cloud, &options, &|_| {}) else {
        return;
    };
    let g = range_and_incidence(&cloud, &normals);
    let _ = calibrate_scan(&cloud, None, &SelfCalOptions::default());
    let unit = Attenuation::Polynomial {
        coefficients: vec![1.0],
    };
    let map = kd_map(&cloud, &g.range, &g.incidence_deg, &unit, &KdOptions::default(), &|_| {});
    let regions = region_grow(&cloud, &map.kd, Some(&map.kd_stderr), None, &RegionOptions::default());
    let score: Vec<f64> = map.kd.iter().map(|&v| v as f64).collect();
    let class: Vec<Option<bool>> = regions.segment.iter().map(|&s| Some(s == 0)).collect();
    let _ = albedo::eval::roc(&score, &class);
    let _ = render_rgb(
        &cloud,
        &score,
        &RenderOptions {
            view: if control & 0x80 == 0 { View::Panorama } else { View::Top },
            width: 64,
            ..Default::default()
        },
    );
});
