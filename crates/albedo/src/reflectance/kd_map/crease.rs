//! Creases: points whose neighbourhood is no plane, where two surfaces
//! meet. Their normals, fitted across both surfaces, are off by 10–50°, so
//! their own returns (and those of their neighbours at the crease) read a
//! k_d that is off by as much as the cosine of that error. A crease
//! point's bilateral centre is therefore taken over its neighbours on a
//! surface on which it lies; the fit's weights then favour the returns
//! that agree with that surface's k_d.

use super::{median, Pass, Scratch, BILATERAL_CENTRE};

/// The planarity ((λ1 − λ0) / λ2) under which a point's neighbourhood is a
/// crease rather than a surface: two surfaces meet there and the normal,
/// fitted across both, is off by 10–50°. The merge by model leaves such
/// points out of its fits (`pipeline::segment::merge`, the same value).
pub const CREASE_PLANARITY: f32 = 0.55;

/// A point's bilateral centre is taken over its neighbours on a surface
/// where it has at least this many of them.
const CENTRE_ON_SURFACE: usize = 3;

/// A crease point lies on a neighbour's surface where the direction to it
/// from the neighbour is within 15° of the neighbour's tangent plane (a
/// curved surface bends away by about d / 2R: 3° at 3 cm on a 0.3 m
/// sphere; range noise adds a few degrees at such distances), not at the
/// 45–90° of another surface meeting it.
const THROUGH_SINE: f64 = 0.26;

impl Pass<'_> {
    /// Bilateral centre: the median single-point k_d of the nearest
    /// neighbours that chose the same material. For a crease point
    /// (`on_surface`), those of them on a surface on which it lies, where
    /// there are [`CENTRE_ON_SURFACE`] of them: its neighbours at the
    /// crease read its own error, and of the surfaces that meet there it
    /// takes the one whose tangent planes pass through it (a floor's edge
    /// at a car's foot lies on the floor, not on the car's flank).
    pub(super) fn bilateral_centre(
        &self,
        s: &mut Scratch,
        (sig, p): (u16, [f32; 3]),
        ids: &[u32],
        on_surface: bool,
    ) -> f64 {
        let samples = self.samples;
        let same = |q: &&u32| self.choice(**q as usize) == sig;
        let surface = |q: &&u32| {
            let q = **q as usize;
            !on_surface || (!samples.crease[q] && self.through(q, p))
        };
        s.tmp.clear();
        s.tmp.extend(
            ids.iter()
                .filter(same)
                .filter(surface)
                .take(BILATERAL_CENTRE)
                .map(|&q| samples.q[q as usize]),
        );
        if s.tmp.len() < CENTRE_ON_SURFACE {
            s.tmp.clear();
            s.tmp.extend(
                ids.iter()
                    .filter(same)
                    .take(BILATERAL_CENTRE)
                    .map(|&q| samples.q[q as usize]),
            );
        }
        median(&mut s.tmp) as f64
    }

    /// Whether the tangent plane of the q-th point (its normal, where the
    /// cloud has normals) passes through `p`, within [`THROUGH_SINE`] of
    /// the direction between them.
    fn through(&self, q: usize, p: [f32; 3]) -> bool {
        let Some(normals) = &self.normals else {
            return true;
        };
        let (Some(&i), Some(at)) = (self.index.sorted.get(q), self.index.local.get(q)) else {
            return false;
        };
        let Some(n) = normals.at(i as usize) else {
            return false;
        };
        let d = [
            (p[0] - at[0]) as f64,
            (p[1] - at[1]) as f64,
            (p[2] - at[2]) as f64,
        ];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let off = (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).abs();
        len <= 0.0 || off <= THROUGH_SINE * len
    }
}
