//! Round trips: each shared file, converted to each writable format and
//! read back, keeps its point count and order, coordinates (within the
//! format's scale), intensity, colour, grid, origin and extra fields.

mod common;

use albedo::io::{read, write, Encoding, Format, ReadOptions, WriteOptions};
use albedo::{PointCloud, SensorOrigin};
use common::*;

#[derive(Clone, Copy, Debug)]
struct Target {
    ext: &'static str,
    format: Format,
    encoding: Option<Encoding>,
}

const TARGETS: [Target; 11] = [
    Target {
        ext: "las",
        format: Format::Las,
        encoding: None,
    },
    Target {
        ext: "laz",
        format: Format::Laz,
        encoding: None,
    },
    Target {
        ext: "e57",
        format: Format::E57,
        encoding: None,
    },
    Target {
        ext: "ply",
        format: Format::Ply,
        encoding: Some(Encoding::Ascii),
    },
    Target {
        ext: "ply",
        format: Format::Ply,
        encoding: Some(Encoding::Binary),
    },
    Target {
        ext: "ply",
        format: Format::Ply,
        encoding: Some(Encoding::BinaryBigEndian),
    },
    Target {
        ext: "pcd",
        format: Format::Pcd,
        encoding: Some(Encoding::Ascii),
    },
    Target {
        ext: "pcd",
        format: Format::Pcd,
        encoding: Some(Encoding::Binary),
    },
    Target {
        ext: "pcd",
        format: Format::Pcd,
        encoding: Some(Encoding::Compressed),
    },
    Target {
        ext: "bin",
        format: Format::Kitti,
        encoding: None,
    },
    Target {
        ext: "csv",
        format: Format::Csv,
        encoding: None,
    },
];

fn coordinate_tolerance(target: Format, original: &PointCloud, v: f64) -> f64 {
    match target {
        Format::Las | Format::Laz => {
            let res = original
                .coordinate_resolution
                .map_or(1e-4, |r| r[0].max(r[1]).max(r[2]));
            res * 0.5 + 1e-9 * v.abs().max(1.0)
        }
        // f32 storage for sensor-frame clouds, f64 otherwise.
        _ => v.abs() * 1.2e-7 + 1e-12,
    }
}

fn check(rel: &str, original: &PointCloud, target: Target, back: &PointCloud) {
    let what = format!("{rel} -> {:?} {:?}", target.format, target.encoding);
    let las = matches!(target.format, Format::Las | Format::Laz);
    assert_eq!(back.len(), original.len(), "{what}: point count");
    for i in 0..original.len() {
        for (a, b) in [
            (original.x[i], back.x[i]),
            (original.y[i], back.y[i]),
            (original.z[i], back.z[i]),
        ] {
            if a.is_nan() {
                assert!(las || b.is_nan(), "{what}: point {i} NaN became {b}");
                continue;
            }
            let tol = coordinate_tolerance(target.format, original, a);
            assert!(
                (a - b).abs() <= tol,
                "{what}: point {i}: {a} vs {b} (tolerance {tol})"
            );
        }
    }
    if let Some(oi) = &original.intensity {
        let bi = back
            .intensity
            .as_ref()
            .unwrap_or_else(|| panic!("{what}: intensity lost"));
        let tol = if las { 1.0 / 65535.0 } else { 1e-6 };
        for i in 0..original.len() {
            let (a, b) = (oi.values[i], bi.values[i]);
            assert!(
                (a.is_nan() && b.is_nan()) || ((a - b).abs() as f64) <= tol,
                "{what}: intensity of point {i}: {a} vs {b}"
            );
        }
    }
    if target.format == Format::Kitti {
        // KITTI holds x, y, z, intensity and, in its sidecar, label/instance.
        for name in ["label", "instance"] {
            if let Some(f) = original.field(name) {
                assert_eq!(
                    back.field(name).map(|b| b.data.to_f64_vec()),
                    Some(f.data.to_f64_vec()),
                    "{what}: {name}"
                );
            }
        }
        return;
    }
    if let Some(c) = &original.rgb {
        let b = back
            .rgb
            .as_ref()
            .unwrap_or_else(|| panic!("{what}: colour lost"));
        for i in 0..original.len() {
            assert_eq!(c.rgb8(i), b.rgb8(i), "{what}: colour of point {i}");
        }
    }
    assert_eq!(back.grid, original.grid, "{what}: grid");
    if target.format != Format::Csv {
        let same = match (&original.origin, &back.origin) {
            (SensorOrigin::Unknown, SensorOrigin::Unknown) => true,
            (a, b) => (0..original.len()).all(|i| a.of_point(i) == b.of_point(i)),
        };
        assert!(
            same,
            "{what}: origin {:?} became {:?}",
            original.origin, back.origin
        );
    }
    for f in &original.fields {
        let b = back.field(&f.name).unwrap_or_else(|| {
            panic!(
                "{what}: field {} lost; have {:?}",
                f.name,
                back.field_names()
            )
        });
        for i in 0..original.len() {
            let (x, y) = (f.data.get_f64(i), b.data.get_f64(i));
            let tol = if f.data.scalar_type() == albedo::ScalarType::F32 {
                x.abs() * 1.2e-7
            } else {
                0.0
            };
            assert!(
                (x.is_nan() && y.is_nan()) || (x - y).abs() <= tol,
                "{what}: field {} of point {i}: {x} vs {y}",
                f.name
            );
        }
    }
}

#[test]
fn every_shared_file_through_every_writable_format() {
    let Some(_) = shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    for rel in ALL {
        let path = shared_file(rel).unwrap();
        let original = read(&path, &ReadOptions::default()).unwrap().cloud;
        for (k, target) in TARGETS.iter().enumerate() {
            let out = dir.path().join(format!("out{k}.{}", target.ext));
            let opts = WriteOptions {
                format: Some(target.format),
                encoding: target.encoding,
            };
            write(&out, &original, &opts).unwrap_or_else(|e| panic!("{rel} -> {target:?}: {e}"));
            let back = read(&out, &ReadOptions::default())
                .unwrap_or_else(|e| panic!("{rel} -> {target:?}: {e}"))
                .cloud;
            check(rel, &original, *target, &back);
            let _ = std::fs::remove_file(out.with_extension("label"));
        }
    }
}

/// Issue 19: the E57 and KITTI frames through each format and then CSV (a
/// text file a user opens) keep every point, x y z within 2 mm and
/// intensity in its source's units (E57 to LAZ to CSV once gave 0–65535).
#[test]
fn intensity_keeps_its_source_units_through_every_format_then_csv() {
    let Some(_) = shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    for rel in [
        "e57_pumpA/pumpAVisualReferenceImage.e57",
        "semantickitti_seq00/velodyne/000000.bin",
    ] {
        let original = read(shared_file(rel).unwrap(), &ReadOptions::default())
            .unwrap()
            .cloud;
        let oi = original.intensity.as_ref().unwrap();
        for (k, target) in TARGETS.iter().enumerate() {
            let hop = dir.path().join(format!("hop{k}.{}", target.ext));
            let opts = WriteOptions {
                format: Some(target.format),
                encoding: target.encoding,
            };
            write(&hop, &original, &opts).unwrap();
            let back = read(&hop, &ReadOptions::default()).unwrap().cloud;
            let csv = dir.path().join(format!("hop{k}.csv"));
            write(&csv, &back, &WriteOptions::default()).unwrap();
            let text = read(&csv, &ReadOptions::default()).unwrap().cloud;
            let what = format!("{rel} -> {} -> csv", target.ext);
            assert_eq!(text.len(), original.len(), "{what}");
            let ti = text.intensity.as_ref().unwrap();
            // LAS holds 16 bits of the normalised value.
            let las = matches!(target.format, Format::Las | Format::Laz);
            let tol = oi.full_scale * if las { 1.0 / 65535.0 } else { 1e-6 } + 1e-6;
            for i in 0..original.len() {
                let (a, b) = (oi.raw(i), ti.raw(i));
                assert!(
                    (a.is_nan() && b.is_nan()) || (a - b).abs() <= tol,
                    "{what}: intensity of point {i}: {a} vs {b}"
                );
                for (p, q) in [
                    (original.x[i], text.x[i]),
                    (original.y[i], text.y[i]),
                    (original.z[i], text.z[i]),
                ] {
                    assert!(
                        (p.is_nan() && (q.is_nan() || las)) || (p - q).abs() <= 0.002,
                        "{what}: point {i}: {p} vs {q}"
                    );
                }
            }
        }
    }
}
