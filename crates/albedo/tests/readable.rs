//! Issue 19: files that mature readers decode, made here as tiny fixtures
//! (not copies of other projects' corpora): albedo reads them too, with a
//! note where the file is malformed but readable, and `strict` refuses those.

use albedo::io::{read, ReadOptions};
use std::path::Path;

fn lenient() -> ReadOptions {
    ReadOptions::default()
}

fn strict() -> ReadOptions {
    ReadOptions {
        strict: true,
        ..Default::default()
    }
}

/// A LAS file of `n` points in point format `format`, by the las crate.
fn las_file(path: &Path, format: u8, n: usize, nir: impl Fn(usize) -> u16) {
    let mut builder = las::Builder::from((1, 4));
    builder.point_format = las::point::Format::new(format).unwrap();
    let header = builder.into_header().unwrap();
    let mut w = las::Writer::from_path(path, header).unwrap();
    for i in 0..n {
        let mut p = las::Point {
            x: i as f64,
            y: 2.0 * i as f64,
            z: 0.5,
            intensity: 100 * i as u16,
            gps_time: Some(i as f64),
            ..Default::default()
        };
        if format == 8 || format == 10 {
            p.color = Some(las::Color::new(1, 2, 3));
            p.nir = Some(nir(i));
        }
        if format == 10 {
            p.waveform = Some(las::raw::point::Waveform::default());
        }
        w.write_point(p).unwrap();
    }
    w.close().unwrap();
}

#[test]
fn las_with_a_zero_nir_reads_every_point() {
    let d = tempfile::tempdir().unwrap();
    for format in [8u8, 10] {
        let path = d.path().join(format!("nir{format}.las"));
        las_file(
            &path,
            format,
            5,
            |i| if i == 2 { 0 } else { 1000 + i as u16 },
        );
        let c = read(&path, &lenient()).unwrap().cloud;
        assert_eq!(c.len(), 5, "format {format}");
        let nir = c.field("nir").unwrap().data.to_f64_vec();
        assert_eq!(
            nir,
            vec![1000.0, 1001.0, 0.0, 1003.0, 1004.0],
            "format {format}"
        );
    }
}

#[test]
fn las_whose_header_counts_more_points_than_it_holds() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("short.las");
    las_file(&path, 1, 10, |_| 0);
    let bytes = std::fs::read(&path).unwrap();
    let record = u16::from_le_bytes([bytes[105], bytes[106]]) as usize;
    std::fs::write(&path, &bytes[..bytes.len() - 3 * record]).unwrap();
    let r = read(&path, &lenient()).unwrap();
    assert_eq!(r.cloud.len(), 7);
    assert_eq!(r.cloud.x, (0..7).map(|i| i as f64).collect::<Vec<_>>());
    assert!(
        r.notes.iter().any(|n| n.contains("10") && n.contains('7')),
        "{:?}",
        r.notes
    );
    let e = read(&path, &strict()).unwrap_err().to_string();
    assert!(
        e.contains("short.las") && e.contains("header says 10 points, data holds 7"),
        "{e}"
    );
}

#[test]
fn pcd_with_upper_case_fields_as_pdal_writes_them() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("pdal.pcd");
    std::fs::write(
        &path,
        "VERSION .7\nFIELDS X Y Z Intensity\nSIZE 4 4 4 2\nTYPE F F F U\nCOUNT 1 1 1 1\n\
WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 2 3 100\n4 5 6 200\n",
    )
    .unwrap();
    let c = read(&path, &lenient()).unwrap().cloud;
    assert_eq!((c.x.clone(), c.z.clone()), (vec![1.0, 4.0], vec![3.0, 6.0]));
    let i = c
        .intensity
        .as_ref()
        .expect("Intensity is the intensity channel");
    assert_eq!(i.source_name, "Intensity");
}

#[test]
fn ply_variants_other_readers_accept() {
    let d = tempfile::tempdir().unwrap();
    let cases: [(&str, &str, usize); 3] = [
        (
            "trailing_space.ply",
            "ply \nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n",
            2,
        ),
        (
            "bool.ply",
            "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty bool ground\nend_header\n0 0 0 1\n1 1 1 0\n",
            2,
        ),
        ("empty.ply", "ply\nformat ascii 1.0\nend_header\n", 0),
    ];
    for (name, text, n) in cases {
        let path = d.path().join(name);
        std::fs::write(&path, text).unwrap();
        let c = read(&path, &lenient())
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .cloud;
        assert_eq!(c.len(), n, "{name}");
    }
    let path = d.path().join("bool.ply");
    let c = read(&path, &lenient()).unwrap().cloud;
    assert_eq!(c.field("ground").unwrap().data.to_f64_vec(), vec![1.0, 0.0]);
}

#[test]
fn e57_without_scans_holds_zero_points() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("images_only.e57");
    let mut w = e57::E57Writer::from_file(&path, "albedo-test").unwrap();
    w.finalize().unwrap();
    let r = read(&path, &lenient()).unwrap();
    assert_eq!(r.cloud.len(), 0);
    assert!(
        r.notes.iter().any(|n| n.contains("0 points")),
        "{:?}",
        r.notes
    );
}

/// Issue 14: Ouster's low-bandwidth frames keep reflectivity but no signal.
#[test]
fn reflectivity_is_the_intensity_when_there_is_no_signal() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("low_bandwidth.pcd");
    std::fs::write(
        &path,
        "VERSION .7\nFIELDS x y z reflectivity\nSIZE 4 4 4 2\nTYPE F F F U\nCOUNT 1 1 1 1\n\
WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3 100\n4 5 6 200\n",
    )
    .unwrap();
    let r = read(&path, &lenient()).unwrap();
    let i = r
        .cloud
        .intensity
        .as_ref()
        .expect("reflectivity as intensity");
    assert_eq!(i.source_name, "reflectivity");
    assert!(
        r.notes.iter().any(|n| n.contains("reflectivity")),
        "{:?}",
        r.notes
    );
}
