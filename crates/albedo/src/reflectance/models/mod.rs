//! One file per reflectance model.

mod beckmann;
mod blinn_phong;
mod gaussian;
mod lambertian;
mod oren_nayar;

pub use beckmann::Beckmann;
pub use blinn_phong::BlinnPhong;
pub use gaussian::Gaussian;
pub use lambertian::Lambertian;
pub use oren_nayar::OrenNayar;
