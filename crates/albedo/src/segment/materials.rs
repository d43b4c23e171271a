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

impl MaterialLabels {
    /// How much better signature `c` explains segment `seg` than the next
    /// best: (d_next − d_c) / (d_next + d_c) in [−1, 1], positive where `c`
    /// fits best. NaN for a segment without data.
    pub fn margin(&self, seg: usize, c: usize) -> f64 {
        let Some(d) = self.distances.get(seg) else {
            return f64::NAN;
        };
        let own = d.get(c).copied().unwrap_or(f64::NAN);
        let next = d
            .iter()
            .enumerate()
            .filter(|(k, v)| *k != c && v.is_finite())
            .map(|(_, v)| *v)
            .fold(f64::INFINITY, f64::min);
        if !own.is_finite() {
            f64::NAN
        } else if !next.is_finite() {
            1.0
        } else {
            (next - own) / (next + own).max(1e-12)
        }
    }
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
    let fit = Misfits::of(segment, y, theta, count, signatures);
    (0..count).map(|seg| fit.label(seg, max_distance)).collect()
}

/// Per segment and signature: the sum of squared relative residuals and
/// the number of points, which add up when segments merge.
struct Misfits {
    signatures: usize,
    sum: Vec<f64>,
    num: Vec<usize>,
}

impl Misfits {
    fn of(
        segment: &[i32],
        y: &[f64],
        theta: &[f64],
        count: usize,
        signatures: &[Signature],
    ) -> Misfits {
        let s = signatures.len();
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
        Misfits {
            signatures: s,
            sum,
            num,
        }
    }

    fn distances(&self, seg: usize) -> Vec<f64> {
        (0..self.signatures)
            .map(|c| {
                if self.num[seg] > 0 {
                    (self.sum[seg * self.signatures + c] / self.num[seg] as f64).sqrt()
                } else {
                    f64::NAN
                }
            })
            .collect()
    }

    /// The smallest distance of the union of segments a and b.
    fn union_best(&self, a: usize, b: usize) -> f64 {
        let n = (self.num[a] + self.num[b]) as f64;
        (0..self.signatures)
            .map(|c| {
                ((self.sum[a * self.signatures + c] + self.sum[b * self.signatures + c]) / n).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn best(&self, seg: usize) -> f64 {
        self.distances(seg)
            .into_iter()
            .filter(|v| v.is_finite())
            .fold(f64::INFINITY, f64::min)
    }

    fn absorb(&mut self, into: usize, from: usize) {
        let s = self.signatures;
        for c in 0..s {
            self.sum[into * s + c] += self.sum[from * s + c];
            self.sum[from * s + c] = 0.0;
        }
        self.num[into] += self.num[from];
        self.num[from] = 0;
    }

    fn label(&self, seg: usize, max_distance: f64) -> (Option<usize>, f64, Vec<f64>) {
        let d = self.distances(seg);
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
        (material, distance, d)
    }
}

impl FromIterator<(Option<usize>, f64, Vec<f64>)> for MaterialLabels {
    fn from_iter<T: IntoIterator<Item = (Option<usize>, f64, Vec<f64>)>>(iter: T) -> Self {
        let mut out = MaterialLabels::default();
        for (m, d, all) in iter {
            out.material.push(m);
            out.distance.push(d);
            out.distances.push(all);
        }
        out
    }
}

/// When two touching segments may merge.
#[derive(Clone, Copy, Debug)]
pub struct MergeLimits {
    /// The union must fit its best material within this relative RMS misfit.
    pub max_distance: f64,
    /// Segments must share at least this many graph edges.
    pub min_edges: u32,
}

/// Merges touching segments that one material explains as well as it
/// explains either alone (the union's best misfit is no worse than the worse
/// of the two, and within `max_distance`), then labels the result. A surface
/// that region growing split where its k_d wavered (a shiny object's sides,
/// seen at steep angles) becomes one segment again; two materials side by
/// side do not, because no single curve fits their union.
///
/// `adjacency` holds (a, b, edges) for touching segments; pairs with fewer
/// than `min_edges` edges are not merged. Returns the new segment id of each
/// old one (renumbered by size, largest first) and the labels of the new ones.
pub fn merge_and_label(
    segment: &[i32],
    y: &[f64],
    theta: &[f64],
    count: usize,
    adjacency: &[(i32, i32, u32)],
    signatures: &[Signature],
    limits: MergeLimits,
) -> (Vec<i32>, MaterialLabels) {
    let MergeLimits {
        max_distance,
        min_edges,
    } = limits;
    let mut fit = Misfits::of(segment, y, theta, count, signatures);
    let mut parent: Vec<usize> = (0..count).collect();
    loop {
        let pairs = super::touching_roots(adjacency, count, &mut parent);
        let mut pairs: Vec<((usize, usize), u32)> =
            pairs.into_iter().filter(|p| p.1 >= min_edges).collect();
        // The cheapest merges first: the least increase of the union's misfit.
        let cost =
            |fit: &Misfits, a: usize, b: usize| fit.union_best(a, b) - fit.best(a).max(fit.best(b));
        pairs.sort_by(|x, y| {
            cost(&fit, x.0 .0, x.0 .1)
                .total_cmp(&cost(&fit, y.0 .0, y.0 .1))
                .then(x.0.cmp(&y.0))
        });
        let mut merged = false;
        for ((a, b), _) in pairs {
            let (ra, rb) = (super::find(&mut parent, a), super::find(&mut parent, b));
            if ra == rb {
                continue;
            }
            let union = fit.union_best(ra, rb);
            if union <= fit.best(ra).max(fit.best(rb)) && union <= max_distance {
                let (big, small) = if fit.num[ra] >= fit.num[rb] {
                    (ra, rb)
                } else {
                    (rb, ra)
                };
                fit.absorb(big, small);
                parent[small] = big;
                merged = true;
            }
        }
        if !merged {
            break;
        }
    }
    // Renumber the surviving segments by size.
    let mut size = vec![0usize; count];
    for &s in segment {
        if let Ok(s) = usize::try_from(s) {
            if s < count {
                size[super::find(&mut parent, s)] += 1;
            }
        }
    }
    let mut roots: Vec<usize> = (0..count)
        .filter(|&r| super::find(&mut parent, r) == r && size[r] > 0)
        .collect();
    roots.sort_by_key(|&r| (std::cmp::Reverse(size[r]), r));
    let mut new_id = vec![super::NO_SEGMENT; count];
    for (id, &r) in roots.iter().enumerate() {
        new_id[r] = id as i32;
    }
    let remap: Vec<i32> = (0..count)
        .map(|s| new_id[super::find(&mut parent, s)])
        .collect();
    let labels = roots.iter().map(|&r| fit.label(r, max_distance)).collect();
    (remap, labels)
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
