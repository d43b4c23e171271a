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
    /// Full beam divergence (mrad): above 0 the footprint is sampled by a
    /// centre ray and six rays on a ring at half the divergence, and the
    /// return is their mean (a footprint half on an object returns half).
    pub beam_divergence_mrad: f64,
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
            beam_divergence_mrad: 0.0,
        }
    }
}

/// Where a scanner's rays go: one ray per index, in the order the sensor
/// would record them, each with its grid cell and (for multi-beam sensors)
/// its ring.
#[derive(Clone, Debug, PartialEq)]
pub enum Scanner {
    Terrestrial(Terrestrial),
    Line(LineScanner),
    Spinning(Spinning),
}

/// One ray of a scan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub row: u32,
    pub col: u32,
    pub ring: Option<u16>,
    pub direction: Vector3<f64>,
}

impl Scanner {
    pub fn pose(&self) -> &Isometry3<f64> {
        match self {
            Scanner::Terrestrial(s) => &s.pose,
            Scanner::Line(s) => &s.pose,
            Scanner::Spinning(s) => &s.pose,
        }
    }

    /// (rows, cols) of the scan grid.
    pub fn grid(&self) -> (usize, usize) {
        match self {
            Scanner::Terrestrial(s) => (s.rows(), s.cols()),
            Scanner::Line(s) => (steps(s.fan_deg), steps(s.pan_deg)),
            Scanner::Spinning(s) => (
                s.beams_deg.len(),
                steps((0.0, 360.0 - s.azimuth_step_deg, s.azimuth_step_deg)),
            ),
        }
    }

    pub fn ray_count(&self) -> usize {
        let (r, c) = self.grid();
        r * c
    }

    /// The i-th ray in recording order.
    pub fn ray(&self, i: usize) -> Ray {
        let (rows, cols) = self.grid();
        match self {
            // Row by row (elevation), as a panorama.
            Scanner::Terrestrial(s) => {
                let (row, col) = (i / cols.max(1), i % cols.max(1));
                Ray {
                    row: row as u32,
                    col: col as u32,
                    ring: None,
                    direction: s.direction(row, col),
                }
            }
            // Profile by profile: the fan is recorded at each pan position.
            Scanner::Line(s) => {
                let (col, row) = (i / rows.max(1), i % rows.max(1));
                let fan = (s.fan_deg.0 + (rows - 1 - row) as f64 * s.fan_deg.2).to_radians();
                let pan = (s.pan_deg.0 + col as f64 * s.pan_deg.2).to_radians();
                let local = Vector3::new(fan.cos() * pan.cos(), fan.cos() * pan.sin(), fan.sin());
                Ray {
                    row: row as u32,
                    col: col as u32,
                    ring: None,
                    direction: s.pose.transform_vector(&local),
                }
            }
            // Firing by firing: every beam at one azimuth, then the next.
            Scanner::Spinning(s) => {
                let (col, row) = (i / rows.max(1), i % rows.max(1));
                let el = s.beams_deg[row].to_radians();
                let az = (col as f64 * s.azimuth_step_deg).to_radians();
                let local = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                Ray {
                    row: row as u32,
                    col: col as u32,
                    ring: Some(row as u16),
                    direction: s.pose.transform_vector(&local),
                }
            }
        }
    }
}

/// Number of angles in (first, last, step), ends included.
fn steps((first, last, step): (f64, f64, f64)) -> usize {
    if step <= 0.0 || last < first {
        return 0;
    }
    ((last - first) / step + 1e-9).floor() as usize + 1
}

/// A 2D line scanner (like the paper's SICK LMS-200) on a panning frame:
/// a fan of `fan_deg` angles in the vertical plane, recorded at each pan
/// angle of `pan_deg`.
#[derive(Clone, Debug, PartialEq)]
pub struct LineScanner {
    pub pose: Isometry3<f64>,
    pub fan_deg: (f64, f64, f64),
    pub pan_deg: (f64, f64, f64),
}

/// A spinning multi-beam scanner: one elevation per beam (ring = its index,
/// 0 first), a full turn at `azimuth_step_deg`.
#[derive(Clone, Debug, PartialEq)]
pub struct Spinning {
    pub pose: Isometry3<f64>,
    pub beams_deg: Vec<f64>,
    pub azimuth_step_deg: f64,
}

impl Spinning {
    /// `beams` elevations evenly from `top` to `bottom` degrees (e.g. 64
    /// beams from +2° to −24.8°, like an HDL-64E).
    pub fn even(
        pose: Isometry3<f64>,
        beams: usize,
        top_deg: f64,
        bottom_deg: f64,
        azimuth_step_deg: f64,
    ) -> Spinning {
        let span = if beams > 1 {
            (bottom_deg - top_deg) / (beams - 1) as f64
        } else {
            0.0
        };
        Spinning {
            pose,
            beams_deg: (0..beams).map(|b| top_deg + b as f64 * span).collect(),
            azimuth_step_deg,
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
    pub fn rows(&self) -> usize {
        steps(self.elevation_deg)
    }

    pub fn cols(&self) -> usize {
        steps(self.azimuth_deg)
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
