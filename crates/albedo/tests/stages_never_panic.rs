//! Issue 19: the stages on small random clouds — a few points, NaN and
//! infinite coordinates, duplicates, lines, zero or missing intensity —
//! return results or errors and never panic (the `pipeline` fuzz target
//! does the same from raw bytes).

use albedo::cloud::{Grid, Intensity, SensorOrigin};
use albedo::geometry::{
    estimate_normals, range_and_incidence, NeighbourMode, NormalMethod, NormalOptions,
};
use albedo::reflectance::selfcal::{calibrate_scan, SelfCalOptions};
use albedo::reflectance::{kd_map, Attenuation, KdOptions};
use albedo::render::image::{render_rgb, RenderOptions, View};
use albedo::segment::{region_grow, RegionOptions};
use albedo::{FieldData, PointCloud};
use proptest::prelude::*;

/// A coordinate: mostly small numbers on a few values (duplicates and
/// lines), sometimes NaN or infinite.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => (-3i32..3).prop_map(|v| v as f64 * 0.5),
        8 => -5.0f64..5.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
    ]
}

fn cloud() -> impl Strategy<Value = (PointCloud, u8)> {
    (
        prop::collection::vec(
            (coordinate(), coordinate(), coordinate(), 0.0f32..1.0),
            0..40,
        ),
        any::<u8>(),
    )
        .prop_map(|(pts, control)| {
            let mut c = PointCloud {
                x: pts.iter().map(|p| p.0).collect(),
                y: pts.iter().map(|p| p.1).collect(),
                z: pts.iter().map(|p| p.2).collect(),
                origin: SensorOrigin::Single([0.0, 0.0, 1.5]),
                ..Default::default()
            };
            if control & 0x40 == 0 {
                let raw: Vec<f32> = pts
                    .iter()
                    .map(|p| if control & 0x20 == 0 { p.3 } else { 0.0 })
                    .collect();
                c.intensity = Some(Intensity::from_raw("intensity", &FieldData::F32(raw)));
            }
            if control & 1 == 1 {
                let n = c.len() as u32;
                let cols = n.clamp(1, 8);
                c.grid = Some(Grid {
                    rows: n.div_ceil(cols).max(1),
                    cols,
                    row: (0..n).map(|i| i / cols).collect(),
                    col: (0..n).map(|i| i % cols).collect(),
                });
            }
            (c, control)
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]
    #[test]
    fn stages_return_or_refuse_but_never_panic((cloud, control) in cloud()) {
        let options = NormalOptions {
            k: (control & 2 == 2).then_some(3 + (control as usize >> 4) % 8),
            method: match (control >> 2) & 3 {
                0 => NormalMethod::Pca,
                1 => NormalMethod::Robust,
                _ => NormalMethod::Auto,
            },
            neighbours: if control & 1 == 1 { NeighbourMode::Grid } else { NeighbourMode::Knn },
            ..Default::default()
        };
        let Ok(normals) = estimate_normals(&cloud, &options, &|_| {}) else {
            return Ok(());
        };
        let g = range_and_incidence(&cloud, &normals);
        prop_assert_eq!(g.range.len(), cloud.len());
        let _ = calibrate_scan(&cloud, None, &SelfCalOptions::default());
        let unit = Attenuation::Polynomial { coefficients: vec![1.0] };
        let map = kd_map(&cloud, &g.range, &g.incidence_deg, &unit, &KdOptions::default(), &|_| {});
        prop_assert_eq!(map.kd.len(), cloud.len());
        let regions = region_grow(&cloud, &map.kd, Some(&map.kd_stderr), None, &RegionOptions::default());
        prop_assert_eq!(regions.segment.len(), cloud.len());
        let score: Vec<f64> = map.kd.iter().map(|&v| v as f64).collect();
        let class: Vec<Option<bool>> = regions.segment.iter().map(|&s| Some(s == 0)).collect();
        let _ = albedo::eval::roc(&score, &class);
        let view = if control & 0x80 == 0 { View::Panorama } else { View::Top };
        let _ = render_rgb(&cloud, &score, &RenderOptions { view, width: 64, ..Default::default() });
    }
}
