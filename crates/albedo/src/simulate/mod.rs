//! A ray-casting LiDAR simulator with materials: scans with a known truth.
//!
//! So far: plane, box, sphere and cylinder primitives with poses, named
//! materials with any reflectance model and micro-normal roughness, and a
//! terrestrial scanner with range/intensity noise, Z_att, quantisation,
//! maximum range and dropouts. Output is an ordinary cloud with the truth
//! fields `label material kd_true ks_true nx_true ny_true nz_true
//! incidence_true_deg range_true`, identical for the same seed.

pub mod mesh;
pub mod presets;
mod scan;
pub mod scanner;
pub mod scene_file;
pub mod shapes;

pub use mesh::TriMesh;
pub use scan::{scan, truth, Material, Object, Scene, Simulated};
pub use scanner::{LineScanner, Quantisation, Ray, Receiver, Scanner, Spinning, Terrestrial};
pub use scene_file::{LoadedScene, SceneError, SceneFile};
pub use shapes::{Hit, Shape};
