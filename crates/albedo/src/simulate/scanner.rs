//! Scanners: where the rays go, and what the receiver does to a return
//! (range and intensity noise, Z_att, quantisation, maximum range, dropouts).

use crate::reflectance::Attenuation;
use nalgebra::{Isometry3, Vector3};

/// How the receiver reports intensity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Quantisation {
    Bits8,
    Bits16,
    #[default]
    Float,
}

/// What every scanner shares.
#[derive(Clone, Debug, PartialEq)]
pub struct Receiver {
    /// σ of the range noise along the ray (m).
    pub range_noise_m: f64,
    /// σ of the multiplicative intensity noise (0.02 = 2 %).
    pub intensity_noise: f64,
    pub attenuation: Attenuation,
    pub quantisation: Quantisation,
    pub max_range_m: f64,
    /// Probability that a return is lost.
    pub dropout: f64,
}

impl Default for Receiver {
    fn default() -> Self {
        Receiver {
            range_noise_m: 0.0,
            intensity_noise: 0.0,
            attenuation: Attenuation::Polynomial {
                coefficients: vec![1.0],
            },
            quantisation: Quantisation::Float,
            max_range_m: 200.0,
            dropout: 0.0,
        }
    }
}

/// A terrestrial scanner: an azimuth × elevation grid from a pose. Azimuth
/// turns about the pose's z axis from its x axis; elevation is above the
/// xy plane. Rows are elevations (top first), columns azimuths.
#[derive(Clone, Debug, PartialEq)]
pub struct Terrestrial {
    pub pose: Isometry3<f64>,
    /// (first, last, step) in degrees.
    pub azimuth_deg: (f64, f64, f64),
    pub elevation_deg: (f64, f64, f64),
}

impl Terrestrial {
    fn steps((first, last, step): (f64, f64, f64)) -> usize {
        if step <= 0.0 || last < first {
            return 0;
        }
        ((last - first) / step + 1e-9).floor() as usize + 1
    }

    pub fn rows(&self) -> usize {
        Self::steps(self.elevation_deg)
    }

    pub fn cols(&self) -> usize {
        Self::steps(self.azimuth_deg)
    }

    /// The world-frame unit direction of the ray at (row, col).
    pub fn direction(&self, row: usize, col: usize) -> Vector3<f64> {
        let (e0, _, es) = self.elevation_deg;
        let (a0, _, a_s) = self.azimuth_deg;
        // Top row first, like a panorama.
        let el = (e0 + (self.rows() - 1 - row) as f64 * es).to_radians();
        let az = (a0 + col as f64 * a_s).to_radians();
        let local = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        self.pose.transform_vector(&local)
    }
}
