//! A steeper lobe where the default one leaves a highlight unfitted.
//!
//! The bilateral weights keep a fit on one material by weighting each
//! neighbour by how close its single-return k_d (y / f_d) lies to the
//! neighbourhood's median. Under the default lobe (Blinn–Phong n = 20) a
//! surface whose highlight is steeper (a polished bronze, a Beckmann or
//! Gaussian lobe) has y / f_d climbing across a few centimetres faster
//! than the noise scale: every neighbour reads another value, no
//! neighbour lies near the median, and the fit is left with fewer than
//! 1.5 effective neighbours: NaN, a hole at the brightest spot of the
//! object. There the neighbours are fitted once more without the
//! intensity weights, under eq. 2 with a lobe whose exponent is chosen
//! from [`LOBE_EXPONENTS`] (the one that follows them best), in relative
//! terms. The fit is kept only where it follows the neighbourhood within
//! [`LOBE_FOLLOWS`] times the scan's single-return noise: one surface seen
//! over several angles is followed; an edge between two materials (two
//! levels at one angle) or a mixed return is not, and stays NaN.

use super::{dist, Fitted, Pass, Sums};

/// Blinn–Phong exponents tried (eq. 2, α = θ): from a broad sheen to a
/// polished metal's lobe, about 1.6× apart.
const LOBE_EXPONENTS: [f64; 12] = [
    2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 30.0, 50.0, 80.0, 120.0, 200.0, 300.0,
];

/// A fit is kept where the distance-weighted RMS of its relative misfit is
/// at most this many times the scan's single-return relative noise. On
/// the simulated Beckmann bronze of `examples/scenes/fountain.toml` the
/// best exponent follows the unfitted highlight's neighbourhoods within
/// 3–9 noise widths (median 4.4); at edges between two surfaces the best
/// misfit is 14 or more.
const LOBE_FOLLOWS: f64 = 5.0;

/// A neighbour's relative weight takes its y no smaller than this share
/// of the neighbourhood's median, so that a return near zero (a normal
/// wrong at an edge) does not outweigh the rest.
const Y_FLOOR: f64 = 0.5;

impl Pass<'_> {
    /// k_d under the steeper lobe that follows the j-th point's
    /// neighbourhood, where one does; `reach` is the neighbourhood's.
    pub(super) fn under_steeper_lobe(&self, j: usize, ids: &[u32], reach: f32) -> Option<Fitted> {
        let (samples, index) = (self.samples, self.index);
        let p = *index.local.get(j)?;
        let sig = self.choice(j);
        let h = (reach as f64 / 2.0).max(1e-6);
        // (distance weight, y, f_d, cos θ, θ) per neighbour.
        let near: Vec<[f64; 5]> = ids
            .iter()
            .map(|&q| q as usize)
            .filter(|&q| self.choice(q) == sig)
            .filter_map(|q| {
                let d = dist(index.local.get(q)?, &p) / h;
                let theta = *samples.theta.get(q)? as f64;
                let (fd, _) = self.default_table.terms(theta);
                let y = *samples.y.get(q)? as f64;
                Some([(-0.5 * d * d).exp(), y, fd, theta.cos(), theta])
            })
            .collect();
        let mut ys: Vec<f64> = near.iter().map(|v| v[1]).collect();
        ys.sort_by(f64::total_cmp);
        let floor = Y_FLOOR * *ys.get(ys.len() / 2)?;
        if floor.is_nan() || floor <= 0.0 {
            return None;
        }
        let best = LOBE_EXPONENTS
            .iter()
            .filter_map(|&n| fit_lobe(&near, n, floor, self.options.min_ks_spread_deg))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        let ((kd, se), misfit) = best;
        (misfit <= LOBE_FOLLOWS * self.noise && kd > 0.0).then_some(Fitted {
            kd: kd as f32,
            se: se as f32,
            // Under an exponent of its own, not the map's: not comparable
            // with the other points' k_s.
            ks: f32::NAN,
            reach,
        })
    }
}

/// y = k_d f_d + k_s cosⁿ θ over `near`, weighted by distance and
/// relatively (1 / y², y floored): ((k_d, its standard error), the
/// distance-weighted RMS of the relative misfit). None where the fit
/// cannot tell the lobe (too few angles, the terms alike) or needs a
/// negative lobe.
fn fit_lobe(
    near: &[[f64; 5]],
    n: f64,
    floor: f64,
    min_spread_deg: f64,
) -> Option<((f64, f64), f64)> {
    let mut sums = Sums::new();
    for &[w, y, fd, c, theta] in near {
        let yy = y.max(floor);
        // Relative weights, scaled so that the neighbours at the floor keep
        // their distance weight (the fit's angle span counts weights > 0.1).
        let rel = floor / yy;
        sums.add(w * rel * rel, y, fd, c.max(0.0).powf(n), theta);
    }
    let (kd, se, ks) = sums.solve_both(min_spread_deg.to_radians())?;
    if ks.is_nan() || ks <= 0.0 {
        return None;
    }
    let (mut sq, mut wsum) = (0.0, 0.0);
    for &[w, y, fd, c, _] in near {
        let miss = (y - kd * fd - ks * c.max(0.0).powf(n)) / y.max(floor);
        sq += w * miss * miss;
        wsum += w;
    }
    (wsum > 0.0).then(|| ((kd, se), (sq / wsum).sqrt()))
}
