//! Shared test helpers: the real scans in `../shared/data`.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared data folder, or None (with a loud message) when it is absent.
/// `ALBEDO_SHARED_DATA` overrides the default `<repo>/../shared/data`.
pub fn shared_data() -> Option<PathBuf> {
    let dir = std::env::var_os("ALBEDO_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    if dir.join("README.md").is_file() {
        Some(dir)
    } else {
        eprintln!(
            "\n!!!!!!!!!! SKIPPED: shared LiDAR data not found at {} (set ALBEDO_SHARED_DATA) !!!!!!!!!!\n",
            dir.display()
        );
        None
    }
}

/// A file in the shared data folder, or None when the folder is absent.
pub fn shared_file(rel: &str) -> Option<PathBuf> {
    let p = shared_data()?.join(rel);
    assert!(
        p.is_file(),
        "shared data folder exists but {} is missing",
        p.display()
    );
    Some(p)
}

pub const E57_PUMP: &str = "e57_pumpA/pumpAVisualReferenceImage.e57";
pub const KITTI_0: &str = "semantickitti_seq00/velodyne/000000.bin";
pub const KITTI_1: &str = "semantickitti_seq00/velodyne/000001.bin";
pub const KITTI_OBJECT: &str = "kitti_object_reduced/000008.bin";
pub const NUSCENES: &str =
    "nuscenes_lidar_top/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin";
pub const OUSTER_128: &str = "ouster/OS-2-128-U1_v2.3.0_1024x10_frame0.pcd";
pub const OUSTER_32: &str = "ouster/OS-1-32-G_v2.1.1_1024x10_frame0.pcd";
pub const PCD_128: &str = "pcd_128ring/000000.pcd";
pub const AUTZEN: &str = "las_als/autzen_trim.laz";
pub const SAMPLE_C: &str = "las_als/sample_c.las";
pub const WARSAW: &str = "las_als/warsaw_small.las";
pub const MVK: &str = "las_als/mvk-thin.las";

pub const ALL: [&str; 12] = [
    E57_PUMP,
    KITTI_0,
    KITTI_1,
    KITTI_OBJECT,
    NUSCENES,
    OUSTER_128,
    OUSTER_32,
    PCD_128,
    AUTZEN,
    SAMPLE_C,
    WARSAW,
    MVK,
];
