//! The weighted least squares of one neighbourhood's fit of eq. 1,
//! `y = k_d f_d(θ) + k_s f_s(θ)`, from running sums.

/// Weighted sums of one linear fit `y = a f_d + b f_s`.
#[derive(Default)]
pub(super) struct Sums {
    w: f64,
    w2: f64,
    dd: f64,
    ds: f64,
    ss: f64,
    yd: f64,
    ys: f64,
    yy: f64,
    // For the sandwich covariance (weights are reliabilities, not 1/σ²).
    dd2: f64,
    ds2: f64,
    ss2: f64,
    tmin: f64,
    tmax: f64,
}

impl Sums {
    pub(super) fn new() -> Sums {
        Sums {
            tmin: f64::INFINITY,
            tmax: f64::NEG_INFINITY,
            ..Default::default()
        }
    }

    pub(super) fn add(&mut self, w: f64, y: f64, fd: f64, fs: f64, theta: f64) {
        self.w += w;
        self.w2 += w * w;
        self.dd += w * fd * fd;
        self.ds += w * fd * fs;
        self.ss += w * fs * fs;
        self.yd += w * y * fd;
        self.ys += w * y * fs;
        self.yy += w * y * y;
        self.dd2 += w * w * fd * fd;
        self.ds2 += w * w * fd * fs;
        self.ss2 += w * w * fs * fs;
        if w > 0.1 {
            self.tmin = self.tmin.min(theta);
            self.tmax = self.tmax.max(theta);
        }
    }

    /// Effective number of samples (Kish).
    pub(super) fn n_eff(&self) -> f64 {
        if self.w2 > 0.0 {
            self.w * self.w / self.w2
        } else {
            0.0
        }
    }

    /// k_d alone: (k_d, stderr).
    pub(super) fn solve_kd(&self) -> Option<(f64, f64)> {
        if self.dd <= 0.0 || self.n_eff() < 1.5 {
            return None;
        }
        let kd = self.yd / self.dd;
        let rss = (self.yy - 2.0 * kd * self.yd + kd * kd * self.dd).max(0.0);
        let sigma2 = rss / self.w * self.n_eff() / (self.n_eff() - 1.0).max(0.5);
        let var = sigma2 * self.dd2 / (self.dd * self.dd);
        Some((kd, var.sqrt()))
    }

    /// k_d and k_s: (k_d, stderr, k_s), or None when f_d and f_s are too alike.
    pub(super) fn solve_both(&self, min_spread: f64) -> Option<(f64, f64, f64)> {
        let det = self.dd * self.ss - self.ds * self.ds;
        // 1 − ρ² of the two terms over the neighbourhood.
        let decorrelation = det / (self.dd * self.ss).max(1e-300);
        // The lobe must also be visible: an RMS specular term of at least
        // 0.03 of a unit k_s (cos^20 θ falls below that past ~45°).
        let visible = self.ss >= 1e-3 * self.w;
        if self.tmax - self.tmin < min_spread
            || decorrelation < 0.05
            || !visible
            || self.n_eff() < 4.0
        {
            return None;
        }
        let kd = (self.ss * self.yd - self.ds * self.ys) / det;
        let ks = (self.dd * self.ys - self.ds * self.yd) / det;
        if ks < 0.0 {
            // The non-negative solution: the lobe is absent, k_s = 0.
            let (kd, se) = self.solve_kd()?;
            return Some((kd, se, 0.0));
        }
        let rss = (self.yy - 2.0 * (kd * self.yd + ks * self.ys)
            + kd * kd * self.dd
            + 2.0 * kd * ks * self.ds
            + ks * ks * self.ss)
            .max(0.0);
        let n = self.n_eff();
        let sigma2 = rss / self.w * n / (n - 2.0).max(0.5);
        // Var = σ² (FᵀWF)⁻¹ FᵀW²F (FᵀWF)⁻¹, first diagonal element.
        let inv = [self.ss / det, -self.ds / det];
        let var = sigma2
            * (inv[0] * inv[0] * self.dd2
                + 2.0 * inv[0] * inv[1] * self.ds2
                + inv[1] * inv[1] * self.ss2);
        Some((kd, var.max(0.0).sqrt(), ks))
    }
}
