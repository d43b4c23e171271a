//! A function of the incidence angle tabulated over 0…90°, for the loops
//! that evaluate a curve for every sample (or every neighbour of every
//! point): a lookup and a linear interpolation cost far less than `powf`
//! and `exp`. 4096 steps of 0.022° keep the interpolation within 1e-5 of
//! cos⁴⁰ θ, and within 6e-6 of cos³⁰⁰ θ (h² n / 8).

use std::f64::consts::FRAC_PI_2;

const STEPS: usize = 4096;
const STEP: f64 = FRAC_PI_2 / STEPS as f64;
const PER_RADIAN: f64 = 1.0 / STEP;

/// The values at the steps 0, h, 2h, … up to 90° (and one beyond, so that
/// the last step interpolates).
#[derive(Clone, Debug)]
pub struct AngleTable(Vec<f64>);

/// An angle's place on every [`AngleTable`]: the step below it and how far
/// towards the next. Found once per sample where several tables are read.
#[derive(Clone, Copy, Debug)]
pub struct AngleStep {
    k: usize,
    t: f64,
}

impl AngleStep {
    /// θ in radians; below 0 reads as 0, beyond 90° as 90°.
    #[inline]
    pub fn at(theta: f64) -> AngleStep {
        let x = (theta.max(0.0) * PER_RADIAN).min(STEPS as f64);
        let k = x as usize;
        AngleStep { k, t: x - k as f64 }
    }
}

impl AngleTable {
    /// `f` at every step, the last ones just short of 90° (where a curve
    /// may divide by cos θ).
    pub fn from_fn(f: impl Fn(f64) -> f64) -> AngleTable {
        AngleTable(
            (0..=STEPS + 1)
                .map(|k| f((k as f64 * STEP).min(FRAC_PI_2 - 1e-9)))
                .collect(),
        )
    }

    #[inline]
    pub fn at(&self, s: AngleStep) -> f64 {
        match (self.0.get(s.k), self.0.get(s.k + 1)) {
            (Some(a), Some(b)) => a + s.t * (b - a),
            _ => f64::NAN,
        }
    }

    /// The value at θ (radians).
    #[inline]
    pub fn value(&self, theta: f64) -> f64 {
        self.at(AngleStep::at(theta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_a_steep_lobe_closely_and_holds_the_ends() {
        let t = AngleTable::from_fn(|a| a.cos().powf(300.0));
        for d in 0..=9000 {
            let a = (d as f64 / 100.0).to_radians();
            assert!((t.value(a) - a.cos().powf(300.0)).abs() <= 1e-5, "{d}");
        }
        assert_eq!(t.value(-1.0), 1.0);
        assert_eq!(t.value(2.0), t.value(FRAC_PI_2));
    }
}
