//! Every reader against the real scans in `../shared/data`, with the counts,
//! fields and ranges its README gives.

mod common;

use albedo::io::{read, Format, ReadOptions};
use albedo::{FieldData, PointCloud, SensorOrigin};
use common::*;
use std::collections::BTreeMap;

fn load(rel: &str) -> Option<(PointCloud, Format)> {
    let path = shared_file(rel)?;
    let r = read(&path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    Some((r.cloud, r.format))
}

fn field_range(c: &PointCloud, name: &str) -> (f64, f64) {
    let f = c
        .field(name)
        .unwrap_or_else(|| panic!("no field {name}: {:?}", c.field_names()));
    (0..f.data.len())
        .map(|i| f.data.get_f64(i))
        .filter(|v| !v.is_nan())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

fn raw_intensity_range(c: &PointCloud) -> (f64, f64) {
    let i = c.intensity.as_ref().expect("intensity");
    (0..c.len())
        .map(|k| i.raw(k))
        .filter(|v| !v.is_nan())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

fn counts(c: &PointCloud, name: &str) -> BTreeMap<u32, usize> {
    let f = &c.field(name).expect("field").data;
    let mut m = BTreeMap::new();
    for i in 0..f.len() {
        *m.entry(f.get_f64(i) as u32).or_insert(0) += 1;
    }
    m
}

/// Ranges from the sensor origin of the valid points.
fn range_bounds(c: &PointCloud) -> (f64, f64) {
    (0..c.len())
        .filter(|&i| c.is_valid(i))
        .map(|i| {
            let o = c.origin.of_point(i).expect("origin");
            ((c.x[i] - o[0]).powi(2) + (c.y[i] - o[1]).powi(2) + (c.z[i] - o[2]).powi(2)).sqrt()
        })
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

fn close(v: f64, want: f64, tol: f64) -> bool {
    (v - want).abs() <= tol
}

#[test]
fn e57_pump_room() {
    let Some((c, f)) = load(E57_PUMP) else { return };
    assert_eq!(f, Format::E57);
    assert_eq!(c.len(), 155_201);
    assert_eq!(c.invalid_count(), 0);
    let g = c.grid.as_ref().expect("structured scan keeps its grid");
    assert_eq!((g.rows, g.cols), (1074, 345));
    assert_eq!(c.origin, SensorOrigin::Single([0.0; 3]));
    let i = &c.intensity.as_ref().unwrap().values;
    let (lo, hi) = i
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(
        close(lo as f64, 0.384, 0.001) && close(hi as f64, 0.698, 0.001),
        "{lo} {hi}"
    );
    assert!(c.rgb.is_some());
    let (rmin, rmax) = range_bounds(&c);
    // sphericalBounds in the file: 1.983619–5.429336 m.
    assert!(
        close(rmin, 1.983619, 0.001) && close(rmax, 5.429336, 0.001),
        "{rmin} {rmax}"
    );
    assert_eq!(field_range(&c, "cartesian_invalid_state"), (0.0, 0.0));
}

#[test]
fn semantickitti_frames_with_labels() {
    let Some((c, f)) = load(KITTI_0) else { return };
    assert_eq!(f, Format::Kitti);
    assert_eq!(c.len(), 124_668);
    assert_eq!(c.origin, SensorOrigin::Single([0.0; 3]));
    let labels = counts(&c, "label");
    for (class, n) in [
        (40, 34_228),
        (70, 27_123),
        (48, 26_360),
        (50, 18_268),
        (10, 4_234),
        (44, 3_268),
        (72, 2_964),
        (0, 2_184),
        (255, 88),
    ] {
        assert_eq!(labels.get(&class), Some(&n), "class {class}");
    }
    assert!(c.field("instance").is_some());
    let (lo, hi) = raw_intensity_range(&c);
    assert!(lo >= 0.0 && close(hi, 0.99, 1e-6), "{lo} {hi}");
    let (rmin, rmax) = range_bounds(&c);
    assert!(
        close(rmin, 1.3, 0.1) && close(rmax, 79.8, 0.1),
        "{rmin} {rmax}"
    );
    let Some((c1, _)) = load(KITTI_1) else { return };
    assert_eq!(c1.len(), 124_605);
    assert_eq!(c1.field("label").unwrap().data.len(), 124_605);
}

#[test]
fn kitti_object_frame() {
    let Some((c, _)) = load(KITTI_OBJECT) else {
        return;
    };
    assert_eq!(c.len(), 17_238);
    assert!(c.x.iter().all(|&x| x > 2.8), "camera-frustum crop");
    assert!(c.field("label").is_none(), "no sidecar next to this frame");
}

#[test]
fn nuscenes_sweep() {
    let Some((c, f)) = load(NUSCENES) else { return };
    assert_eq!(f, Format::Nuscenes);
    assert_eq!(c.len(), 34_688);
    let (lo, hi) = raw_intensity_range(&c);
    assert!(lo >= 0.0 && hi <= 255.0 && hi > 200.0, "{lo} {hi}");
    assert_eq!(field_range(&c, "ring"), (0.0, 31.0));
    assert!(matches!(c.field("ring").unwrap().data, FieldData::U16(_)));
}

#[test]
fn ouster_frames() {
    for (rel, rows, valid, (rlo, rhi), (slo, shi)) in [
        (OUSTER_128, 128, 119_682, (3.1, 331.6), (3.0, 4605.0)),
        (OUSTER_32, 32, 27_310, (2.4, 204.3), (2.0, 6455.0)),
    ] {
        let Some((c, _)) = load(rel) else { return };
        assert_eq!(c.len(), rows * 1024, "{rel}");
        assert_eq!(c.len() - c.invalid_count(), valid, "{rel}");
        let g = c.grid.as_ref().unwrap();
        assert_eq!((g.rows as usize, g.cols), (rows, 1024));
        assert_eq!(c.intensity.as_ref().unwrap().source_name, "signal");
        // signal of the valid pixels
        let i = c.intensity.as_ref().unwrap();
        let (lo, hi) = (0..c.len())
            .filter(|&k| c.is_valid(k))
            .map(|k| i.raw(k))
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
        assert_eq!((lo, hi), (slo, shi), "{rel}");
        let (a, b) = range_bounds(&c);
        assert!(close(a, rlo, 0.06) && close(b, rhi, 0.06), "{rel}: {a} {b}");
        for name in ["range", "reflectivity", "near_ir", "ring", "column"] {
            assert!(c.field(name).is_some(), "{rel}: {name}");
        }
        assert_eq!(field_range(&c, "reflectivity").1, 255.0);
    }
}

#[test]
fn ouster_reflectivity_as_intensity() {
    let Some(path) = shared_file(OUSTER_32) else {
        return;
    };
    let opts = ReadOptions {
        intensity_field: Some("reflectivity".into()),
        ..Default::default()
    };
    let c = read(&path, &opts).unwrap().cloud;
    assert_eq!(c.intensity.as_ref().unwrap().source_name, "reflectivity");
    assert!(c.field("signal").is_some(), "signal stays as a field");
    let opts = ReadOptions {
        intensity_field: Some("nope".into()),
        ..Default::default()
    };
    let e = read(&path, &opts).unwrap_err().to_string();
    assert!(e.contains("OS-1-32") && e.contains("nope"), "{e}");
}

#[test]
fn pcd_128_ring_compressed() {
    let Some((c, f)) = load(PCD_128) else { return };
    assert_eq!(f, Format::Pcd);
    assert_eq!(c.len(), 240_000);
    let g = c.grid.as_ref().unwrap();
    assert_eq!((g.rows, g.cols), (128, 1875));
    assert_eq!(c.origin, SensorOrigin::Single([0.0; 3]));
    assert_eq!(c.invalid_count(), 34_102, "no-return cells at (0,0,0)");
    assert_eq!(raw_intensity_range(&c), (0.0, 255.0));
    assert_eq!(field_range(&c, "ring"), (0.0, 127.0));
    let (_, az) = field_range(&c, "azimuth");
    assert!(close(az, 359.81, 0.01), "{az}");
    let (a, b) = range_bounds(&c);
    assert!(close(a, 1.13, 0.01) && close(b, 237.8, 0.1), "{a} {b}");
    assert!(c.field("timestamp").is_some());
}

#[test]
fn airborne_las_files() {
    type Case = (&'static str, usize, (f64, f64), &'static [(u32, usize)]);
    let cases: [Case; 4] = [
        (AUTZEN, 110_000, (0.0, 254.0), &[(1, 83_893), (2, 26_107)]),
        (
            SAMPLE_C,
            14_408,
            (103.0, 2687.0),
            &[
                (2, 1368),
                (3, 93),
                (4, 29),
                (5, 7),
                (6, 12_525),
                (11, 2),
                (14, 45),
                (31, 339),
            ],
        ),
        (
            WARSAW,
            3000,
            (67.0, 62657.0),
            &[(0, 433), (2, 1381), (3, 257), (4, 27), (5, 902)],
        ),
        (
            MVK,
            6280,
            (0.0, 255.0),
            &[(1, 129), (2, 1693), (4, 141), (5, 578), (9, 37), (12, 3702)],
        ),
    ];
    for (rel, n, irange, classes) in cases {
        let Some((c, _)) = load(rel) else { return };
        assert_eq!(c.len(), n, "{rel}");
        assert_eq!(raw_intensity_range(&c), irange, "{rel}");
        let got = counts(&c, "classification");
        let want: BTreeMap<u32, usize> = classes.iter().copied().collect();
        assert_eq!(got, want, "{rel}");
        assert_eq!(
            c.origin,
            SensorOrigin::Unknown,
            "{rel}: airborne files store no scanner position"
        );
        for name in [
            "return_number",
            "number_of_returns",
            "scan_angle",
            "gps_time",
        ] {
            assert!(c.field(name).is_some(), "{rel}: {name}");
        }
        assert_eq!(
            c.rgb.is_some(),
            rel != MVK,
            "{rel}: PF3 has RGB, PF1 has not"
        );
    }
}
