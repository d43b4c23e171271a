//! Labelling segments against known material signatures: each segment's
//! returns `(θ, I / Z_att)` are compared with every material's whole curve,
//! so a shiny material is recognised by its specular lobe across angles and
//! a rough one by its brightness at grazing incidence, not by k_d alone.

use crate::reflectance::Signature;

/// The material of each segment.
#[derive(Clone, Debug, Default)]
pub struct MaterialLabels {
    /// Per segment: index into the signatures, or None for `unknown`.
    pub material: Vec<Option<usize>>,
    /// Per segment: the relative RMS misfit to the chosen (or nearest) signature.
    pub distance: Vec<f64>,
    /// Per segment and signature: the relative RMS misfit.
    pub distances: Vec<Vec<f64>>,
}

/// Labels segments `0..count`. `y` is `I / Z_att` and `theta` the incidence
/// (radians) per point, NaN where unknown; a segment whose nearest signature
/// misfits by more than `max_distance` (relative RMS) is unknown.
pub fn label_segments(
    segment: &[i32],
    y: &[f64],
    theta: &[f64],
    count: usize,
    signatures: &[Signature],
    max_distance: f64,
) -> MaterialLabels {
    let s = signatures.len();
    // Sum of squared relative residuals and counts, per segment × signature.
    let mut sum = vec![0.0f64; count * s];
    let mut num = vec![0usize; count];
    for i in 0..segment.len() {
        let Ok(seg) = usize::try_from(segment[i]) else {
            continue;
        };
        if seg >= count || !y[i].is_finite() || !theta[i].is_finite() {
            continue;
        }
        num[seg] += 1;
        for (c, sig) in signatures.iter().enumerate() {
            let p = sig.predict(theta[i]).max(1e-6);
            // Capped so that a few outliers cannot decide a large segment.
            sum[seg * s + c] += ((y[i] - p) / p).powi(2).min(1.0);
        }
    }
    let mut out = MaterialLabels::default();
    for seg in 0..count {
        let d: Vec<f64> = (0..s)
            .map(|c| {
                if num[seg] > 0 {
                    (sum[seg * s + c] / num[seg] as f64).sqrt()
                } else {
                    f64::NAN
                }
            })
            .collect();
        let best = d
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .min_by(|a, b| a.1.total_cmp(b.1));
        let (material, distance) = match best {
            Some((c, &v)) if v <= max_distance => (Some(c), v),
            Some((_, &v)) => (None, v),
            None => (None, f64::NAN),
        };
        out.material.push(material);
        out.distance.push(distance);
        out.distances.push(d);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reflectance::{Basis, ReflectanceModel};

    #[test]
    fn a_shiny_segment_is_told_from_a_matte_one_of_similar_kd() {
        let bp: &'static dyn ReflectanceModel = &crate::reflectance::models::BlinnPhong;
        let lam: &'static dyn ReflectanceModel = &crate::reflectance::models::Lambertian;
        let shiny = Signature {
            name: "bronze".into(),
            basis: Basis::new(bp, &[20.0]),
            kd: 0.40,
            ks: 0.25,
        };
        let matte = Signature {
            name: "stone".into(),
            basis: Basis::new(lam, &[]),
            kd: 0.42,
            ks: 0.0,
        };
        let (mut seg, mut y, mut theta) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..200 {
            let t = (k as f64 * 0.4).to_radians();
            seg.extend([0, 1, -1]);
            theta.extend([t, t, t]);
            y.extend([shiny.predict(t), matte.predict(t), 0.1]);
        }
        let sigs = [matte.clone(), shiny.clone()];
        let l = label_segments(&seg, &y, &theta, 2, &sigs, 0.2);
        assert_eq!(l.material, vec![Some(1), Some(0)]);
        assert!(l.distance[0] < 1e-9 && l.distances[0][0] > 0.1, "{l:?}");
        // Beyond the distance: unknown.
        let l = label_segments(&seg, &y, &theta, 2, &sigs[..1], 0.05);
        assert_eq!(l.material, vec![None, Some(0)]);
    }
}
