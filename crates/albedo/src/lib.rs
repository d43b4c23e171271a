//! albedo: the material reflectance of LiDAR surfaces.
//!
//! A LiDAR reports, for every point, how much of the laser came back. That
//! intensity depends on the range, the incidence angle and the surface; albedo
//! removes the first two to recover the surface's diffuse reflectance k_d
//! (Tatoglu & Pochiraju, eq. 1: `R = Z_att(r) [k_d cos θ + k_s]`).
//!
//! The crate is organised by the stages of the data's path:
//! - [`cloud`]: the in-memory struct-of-arrays point cloud;
//! - [`io`]: readers and writers for LAS/LAZ, E57, PLY, PCD, KITTI, nuScenes and CSV;
//! - [`geometry`]: neighbours, normals, range and incidence angle;
//! - [`reflectance`]: the reflectance models of eq. 1–5 and Oren–Nayar, behind one trait;
//! - [`segment`], [`eval`], [`render`], [`simulate`]: segments, ROC, pictures, scans with a known truth;
//! - [`pipeline`]: each command as a typed job with a report, for the CLI and Python.
//!
//! ```no_run
//! let read = albedo::io::read("scan.laz", &albedo::io::ReadOptions::default())?;
//! println!("{} points, origin {:?}", read.cloud.len(), read.cloud.origin);
//! # Ok::<(), albedo::Error>(())
//! ```
#![forbid(unsafe_code)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub mod cloud;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod io;
pub mod pipeline;
pub mod reflectance;
pub mod render;
pub mod segment;
pub mod simulate;
pub mod stats;
pub mod timing;

pub use cloud::{
    Field, FieldData, Intensity, IntensityKind, PointCloud, Rgb, ScalarType, SensorOrigin,
};
pub use error::{Error, FormatError, Result};
