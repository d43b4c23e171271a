//! The simplest classifier: k_d inside an interval [lo, hi].

/// A closed k_d interval and, when trained, how it did on its training set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
    /// Youden's J (sensitivity + specificity − 1) on the training points.
    pub youden_j: f64,
}

/// 1 where `lo ≤ value ≤ hi`, 0 elsewhere and where the value is NaN.
pub fn threshold(values: &[f32], lo: f64, hi: f64) -> Vec<i32> {
    values
        .iter()
        .map(|&v| i32::from((v as f64) >= lo && (v as f64) <= hi))
        .collect()
}

/// The interval that maximises Youden's J on a labelled set, searched over
/// the percentiles 0.5…99.5 of the positives' values. None without finite
/// positive and negative values.
pub fn train_interval(values: &[f32], positive: &[bool]) -> Option<Interval> {
    let mut pos: Vec<f64> = Vec::new();
    let mut neg: Vec<f64> = Vec::new();
    for (&v, &p) in values.iter().zip(positive) {
        if v.is_finite() {
            if p {
                pos.push(v as f64);
            } else {
                neg.push(v as f64);
            }
        }
    }
    if pos.is_empty() || neg.is_empty() {
        return None;
    }
    pos.sort_by(f64::total_cmp);
    neg.sort_by(f64::total_cmp);
    let quantile = |q: f64| pos[((pos.len() - 1) as f64 * q).round() as usize];
    let candidates: Vec<f64> = (0..=200)
        .map(|k| quantile(0.005 + 0.99 * k as f64 / 200.0))
        .collect();
    // Counts of values ≤ x (upper) and < x (lower) by binary search.
    let below = |v: &[f64], x: f64| v.partition_point(|&a| a < x);
    let upto = |v: &[f64], x: f64| v.partition_point(|&a| a <= x);
    let mut best: Option<Interval> = None;
    for (a, &lo) in candidates.iter().enumerate() {
        for &hi in &candidates[a..] {
            let tp = upto(&pos, hi) - below(&pos, lo);
            let fp = upto(&neg, hi) - below(&neg, lo);
            let j = tp as f64 / pos.len() as f64 - fp as f64 / neg.len() as f64;
            if best.is_none_or(|b| j > b.youden_j) {
                best = Some(Interval {
                    lo,
                    hi,
                    youden_j: j,
                });
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trained_interval_brackets_the_positive_band() {
        // Positives at 0.40 ± 0.01 between negatives at 0.30 and 0.50.
        let mut values = Vec::new();
        let mut positive = Vec::new();
        for k in 0..300 {
            let e = ((k * 37) % 101) as f32 / 100.0 - 0.5;
            values.extend([0.40 + 0.02 * e, 0.30 + 0.02 * e, 0.50 + 0.02 * e]);
            positive.extend([true, false, false]);
        }
        let t = train_interval(&values, &positive).unwrap();
        assert!(
            t.lo > 0.31 && t.lo <= 0.392 && t.hi >= 0.408 && t.hi < 0.49,
            "{t:?}"
        );
        assert!(t.youden_j > 0.97, "{t:?}");
        let inside = threshold(&values, t.lo, t.hi);
        assert_eq!(inside.iter().filter(|&&v| v == 1).count(), inside.len() / 3);
        assert_eq!(threshold(&[f32::NAN], 0.0, 1.0), vec![0]);
    }
}
