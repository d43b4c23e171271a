//! Running moments of a neighbourhood, their eigenvalues and the plane
//! fitted to them.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Result of one plane fit.
#[derive(Clone, Copy, Debug)]
pub(super) struct Plane {
    pub(super) normal: Vector3<f64>,
    /// λ0 ≤ λ1 ≤ λ2.
    pub(super) eigenvalues: [f64; 3],
    pub(super) k: usize,
}

/// Running sums for a covariance.
#[derive(Clone, Copy, Default)]
pub(super) struct Moments {
    pub(super) n: f64,
    pub(super) s: [f64; 3],
    pub(super) ss: [f64; 6],
}

impl Moments {
    #[inline]
    pub(super) fn add(&mut self, p: [f64; 3], w: f64) {
        self.n += w;
        for (s, v) in self.s.iter_mut().zip(p) {
            *s += w * v;
        }
        self.ss[0] += w * p[0] * p[0];
        self.ss[1] += w * p[0] * p[1];
        self.ss[2] += w * p[0] * p[2];
        self.ss[3] += w * p[1] * p[1];
        self.ss[4] += w * p[1] * p[2];
        self.ss[5] += w * p[2] * p[2];
    }

    /// `add(p, 1)` without the multiplications by the weight.
    #[inline]
    pub(super) fn add_unit(&mut self, p: [f64; 3]) {
        self.n += 1.0;
        for (s, v) in self.s.iter_mut().zip(p) {
            *s += v;
        }
        self.ss[0] += p[0] * p[0];
        self.ss[1] += p[0] * p[1];
        self.ss[2] += p[0] * p[2];
        self.ss[3] += p[1] * p[1];
        self.ss[4] += p[1] * p[2];
        self.ss[5] += p[2] * p[2];
    }

    pub(super) fn centroid(&self) -> [f64; 3] {
        let inv = 1.0 / self.n;
        [self.s[0] * inv, self.s[1] * inv, self.s[2] * inv]
    }

    /// Covariance entries xx, xy, xz, yy, yz, zz (one division, not nine:
    /// this runs for every point).
    pub(super) fn covariance(&self) -> [f64; 6] {
        let inv = 1.0 / self.n;
        let m = self.centroid();
        [
            self.ss[0] * inv - m[0] * m[0],
            self.ss[1] * inv - m[0] * m[1],
            self.ss[2] * inv - m[0] * m[2],
            self.ss[3] * inv - m[1] * m[1],
            self.ss[4] * inv - m[1] * m[2],
            self.ss[5] * inv - m[2] * m[2],
        ]
    }

    /// λ0 and λ1 without trigonometry, for scoring candidate sizes (18
    /// per point): λ0 by Newton's method on the characteristic polynomial
    /// from 0 (the polynomial is concave and rising below λ0, so the steps
    /// approach it from below), then λ1 from the trace and the minors.
    pub(super) fn low_eigenvalues(&self) -> Option<[f64; 2]> {
        if self.n <= 0.0 {
            return None;
        }

        let [a00, a01, a02, a11, a12, a22] = self.covariance();
        let trace = a00 + a11 + a22;
        let minors = a00 * a11 - a01 * a01 + a00 * a22 - a02 * a02 + a11 * a22 - a12 * a12;
        let det = a00 * (a11 * a22 - a12 * a12) - a01 * (a01 * a22 - a12 * a02)
            + a02 * (a01 * a12 - a11 * a02);
        let mut l0: f64 = 0.0;
        if det > 0.0 && minors > 0.0 {
            for _ in 0..6 {
                let f = ((l0 - trace) * l0 + minors) * l0 - det;
                let slope = (3.0 * l0 - 2.0 * trace) * l0 + minors;
                if slope <= 0.0 {
                    break;
                }
                let step = f / slope;
                l0 -= step;
                if step.abs() <= 1e-9 * l0.abs() {
                    break;
                }
            }
        }
        let l0 = l0.max(0.0);
        // λ1 + λ2 = trace − λ0; λ1 λ2 = minors − λ0 (λ1 + λ2).
        let sum = (trace - l0).max(0.0);
        let product = (minors - l0 * sum).clamp(0.0, sum * sum / 4.0);
        let l1 = sum / 2.0 - (sum * sum / 4.0 - product).max(0.0).sqrt();
        Some([l0, l1.max(l0)])
    }

    pub(super) fn plane(&self, k: usize) -> Option<Plane> {
        if self.n <= 0.0 {
            return None;
        }
        let cov = self.covariance();
        let ev = eigenvalues_of(&cov);
        // Collinear or a single point: no plane.
        if ev[2] <= 0.0 || ev[1] <= 1e-9 * ev[2] {
            return None;
        }
        let [c00, c01, c02, c11, c12, c22] = cov;
        // The λ0 eigenvector is orthogonal to the rows of (C − λ0 I): take the
        // largest cross product of two rows (exact for a rank-2 matrix).
        let rows = [
            Vector3::new(c00 - ev[0], c01, c02),
            Vector3::new(c01, c11 - ev[0], c12),
            Vector3::new(c02, c12, c22 - ev[0]),
        ];
        let crosses = [
            rows[0].cross(&rows[1]),
            rows[0].cross(&rows[2]),
            rows[1].cross(&rows[2]),
        ];
        let best = crosses
            .iter()
            .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
            .copied()
            .unwrap_or_else(Vector3::zeros);
        let scale = ev[2] * ev[2];
        let normal = if best.norm_squared() > 1e-20 * scale * scale {
            best.normalize()
        } else {
            // Nearly repeated λ0 and λ1: let the iterative solver decide.
            let cov = Matrix3::new(c00, c01, c02, c01, c11, c12, c02, c12, c22);
            let eig = SymmetricEigen::new(cov);
            let i = (0..3)
                .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
                .unwrap_or(0);
            eig.eigenvectors.column(i).into_owned()
        };
        Some(Plane {
            normal,
            eigenvalues: ev,
            k,
        })
    }
}

/// Eigenvalues λ0 ≤ λ1 ≤ λ2 of a covariance (xx, xy, xz, yy, yz, zz) in
/// closed form (the trigonometric solution for symmetric 3×3 matrices).
fn eigenvalues_of(cov: &[f64; 6]) -> [f64; 3] {
    let [a00, a01, a02, a11, a12, a22] = *cov;
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let p2 = (a00 - q).powi(2) + (a11 - q).powi(2) + (a22 - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p <= 0.0 {
        return [q.max(0.0); 3];
    }
    let inv_p = 1.0 / p;
    let b = |x: f64, diag: bool| if diag { (x - q) * inv_p } else { x * inv_p };
    let (b00, b01, b02, b11, b12, b22) = (
        b(a00, true),
        b(a01, false),
        b(a02, false),
        b(a11, true),
        b(a12, false),
        b(a22, true),
    );
    let det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02);
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    // λ2 from the trigonometric form is accurate; λ0 and λ1 from it are
    // not when they nearly coincide (acos near 1), so take them from the
    // trace and the principal minors instead: their sum and product.
    let l2 = q + 2.0 * p * phi.cos();
    let sum = (3.0 * q - l2).max(0.0);
    let minors = a00 * a11 - a01 * a01 + a00 * a22 - a02 * a02 + a11 * a22 - a12 * a12;
    let product = (minors - l2 * sum).clamp(0.0, sum * sum / 4.0);
    let l1 = sum / 2.0 + (sum * sum / 4.0 - product).max(0.0).sqrt();
    let l0 = if l1 > 0.0 { product / l1 } else { 0.0 };
    [l0.max(0.0), l1.max(0.0), l2.max(0.0)]
}

/// The adaptive rule's candidate sizes, ascending, and whether it weighs
/// a bent surface's bias beside the variance (`NormalOptions::bend`).
pub(super) struct Scales {
    pub(super) ks: Vec<usize>,
    pub(super) bend: bool,
}

impl Scales {
    pub(super) fn new(ks: Vec<usize>) -> Scales {
        Scales { ks, bend: false }
    }
}
