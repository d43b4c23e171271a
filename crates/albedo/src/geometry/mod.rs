//! Geometry: neighbours, surface normals, range and incidence angle.
//!
//! The incidence angle θ between the laser ray and the surface normal is the
//! heart of the reflectance model (eq. 1 of Tatoglu & Pochiraju); the paper's
//! conclusion names robust normals as what would cut the scatter of its fits.

pub mod given_trajectory;
pub mod incidence;
pub mod neighbours;
pub mod normals;
pub mod rings;
mod scan_angle_track;
pub mod trajectory;

pub use incidence::{range_and_incidence, RangeIncidence};
pub use normals::{estimate_normals, JetMode, NeighbourMode, NormalMethod, NormalOptions, Normals};

/// Two unit vectors that, with the unit vector `n`, make a right-handed
/// orthonormal basis (u, v, n).
pub fn tangent_basis(
    n: &nalgebra::Vector3<f64>,
) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    // Cross with the axis least aligned with n, so the result never vanishes.
    let axis = if n.x.abs() < 0.9 {
        nalgebra::Vector3::x()
    } else {
        nalgebra::Vector3::y()
    };
    let u = n.cross(&axis).normalize();
    (u, n.cross(&u))
}

/// Why the geometry stage cannot run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    #[error("the sensor origin is unknown: give --origin x,y,z, or for airborne data --trajectory FILE.csv (or ask for unoriented normals)")]
    UnknownOrigin,
    #[error("grid neighbours need an organized scan (an E57 with row/column indices or an organized PCD)")]
    NoGrid,
    #[error("the grid is {0} × {1} cells for {2} points: too sparse for grid neighbours (use the k nearest)")]
    SparseGrid(u32, u32, usize),
    #[error("k must be at least 3, got {0}")]
    BadK(usize),
}
