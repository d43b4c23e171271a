//! Reflectance: models of LiDAR return intensity (Tatoglu & Pochiraju,
//! eq. 1–5) and, later, attenuation and fitting.
//!
//! Eq. 1: `R = Z_att(r) · [k_d cos θ + k_s]`, θ the incidence angle between
//! the laser ray and the surface normal. For a LiDAR the light and view
//! directions coincide, so the Blinn–Phong half-way angle α and the
//! micro-facet angle β both equal θ (eq. 3). A model here evaluates the
//! bracket, `R / Z_att`, as a function of θ; attenuation is separate.

pub mod angle_table;
pub mod attenuation;
pub mod calibrate;
pub mod fit;
pub mod kd_map;
pub mod materials;
pub mod model;
pub mod models;
pub mod selfcal;

pub use attenuation::Attenuation;
pub use fit::{fit_model, FitError, FitOptions, ModelFit};
pub use kd_map::{
    in_noise_sample, kd_map, noise_of, noise_spreads, noise_stride, returns, Basis, KdMap,
    KdOptions, Signature,
};
pub use model::{model_by_name, ReflectanceModel, MODELS};
