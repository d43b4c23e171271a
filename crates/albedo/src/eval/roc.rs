//! ROC analysis of a per-point score against positive and negative sets.
//!
//! A point is predicted positive when its score is at or above the threshold
//! (at or below it when the positives score lower: [`Direction::Lower`]).
//! A labelled point without a finite score is predicted negative, so the
//! counts always cover every labelled point.

use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Positives have the higher scores.
    Higher,
    Lower,
}

/// Counts and rates at one threshold.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Confusion {
    pub threshold: f64,
    pub tp: usize,
    pub fp: usize,
    pub tn: usize,
    #[serde(rename = "fn")]
    pub fn_: usize,
    pub accuracy: f64,
    pub sensitivity: f64,
    pub specificity: f64,
    pub precision: f64,
    pub f1: f64,
    pub iou: f64,
}

impl Confusion {
    fn new(threshold: f64, tp: usize, fp: usize, tn: usize, fn_: usize) -> Confusion {
        let ratio = |a: usize, b: usize| if b > 0 { a as f64 / b as f64 } else { f64::NAN };
        let precision = ratio(tp, tp + fp);
        let sensitivity = ratio(tp, tp + fn_);
        Confusion {
            threshold,
            tp,
            fp,
            tn,
            fn_,
            accuracy: ratio(tp + tn, tp + fp + tn + fn_),
            sensitivity,
            specificity: ratio(tn, tn + fp),
            precision,
            f1: ratio(2 * tp, 2 * tp + fp + fn_),
            iou: ratio(tp, tp + fp + fn_),
        }
    }
}

/// The ROC curve and the two operating points.
#[derive(Clone, Debug, Serialize)]
pub struct Roc {
    pub auc: f64,
    pub direction: Direction,
    pub positives: usize,
    pub negatives: usize,
    /// Labelled points without a finite score (predicted negative).
    pub unscored: usize,
    /// The best threshold by Youden's J.
    pub youden: Confusion,
    /// The paper's rule: the mean score of the positive set.
    pub paper_rule: Confusion,
    /// (false-positive rate, true-positive rate), from (0, 0) to (1, 1).
    pub curve: Vec<(f64, f64)>,
}

/// ROC of `score` for points where `class` is Some(true) (positive) or
/// Some(false) (negative); None points are not evaluated. The direction is
/// chosen so that the AUC is at least 0.5. None without both classes.
pub fn roc(score: &[f64], class: &[Option<bool>]) -> Option<Roc> {
    let mut scored: Vec<(f64, bool)> = Vec::new();
    let (mut positives, mut negatives, mut unscored_pos, mut unscored_neg) = (0, 0, 0, 0);
    for (&s, &c) in score.iter().zip(class) {
        let Some(p) = c else { continue };
        if p {
            positives += 1;
        } else {
            negatives += 1;
        }
        if s.is_finite() {
            scored.push((s, p));
        } else if p {
            unscored_pos += 1;
        } else {
            unscored_neg += 1;
        }
    }
    if positives == 0 || negatives == 0 {
        return None;
    }
    let curve_of = |sign: f64, scored: &mut Vec<(f64, bool)>| {
        scored.sort_by(|a, b| (sign * b.0).total_cmp(&(sign * a.0)));
        // Thresholds at each distinct score, highest first.
        let mut pts = vec![(0.0, 0.0, f64::INFINITY * sign)];
        let (mut tp, mut fp) = (0usize, 0usize);
        let mut k = 0;
        while k < scored.len() {
            let t = scored[k].0;
            while k < scored.len() && scored[k].0 == t {
                if scored[k].1 {
                    tp += 1;
                } else {
                    fp += 1;
                }
                k += 1;
            }
            pts.push((
                fp as f64 / negatives as f64,
                tp as f64 / positives as f64,
                t,
            ));
        }
        // Unscored points are never predicted positive: the curve ends at (1, 1).
        pts.push((1.0, 1.0, f64::NEG_INFINITY * sign));
        let auc: f64 = pts
            .windows(2)
            .map(|w| (w[1].0 - w[0].0) * (w[1].1 + w[0].1) / 2.0)
            .sum();
        (auc, pts)
    };
    let (auc_hi, pts_hi) = curve_of(1.0, &mut scored);
    let (auc, pts, direction, sign) = if auc_hi >= 0.5 {
        (auc_hi, pts_hi, Direction::Higher, 1.0)
    } else {
        let (a, p) = curve_of(-1.0, &mut scored);
        (a, p, Direction::Lower, -1.0)
    };
    let at = |t: f64| {
        let (mut tp, mut fp) = (0, 0);
        for &(s, p) in &scored {
            if sign * s >= sign * t {
                if p {
                    tp += 1;
                } else {
                    fp += 1;
                }
            }
        }
        Confusion::new(t, tp, fp, negatives - fp, positives - tp)
    };
    let best = pts[1..pts.len() - 1]
        .iter()
        .max_by(|a, b| (a.1 - a.0).total_cmp(&(b.1 - b.0)))
        .map_or(f64::NAN, |p| p.2);
    let mean_pos = mean_of_positives(&scored);
    Some(Roc {
        auc,
        direction,
        positives,
        negatives,
        unscored: unscored_pos + unscored_neg,
        youden: at(best),
        paper_rule: at(mean_pos),
        curve: pts.iter().map(|p| (p.0, p.1)).collect(),
    })
}

/// The mean score of the positives, summed as offsets from the first so
/// that positives sharing one score (a per-segment score) get exactly that
/// score back: a plain sum of 3,851 copies of 0.0967989… divided by 3,851
/// lands 5e-15 above it, and the rule `score ≥ mean` then predicts none of
/// them positive.
fn mean_of_positives(scored: &[(f64, bool)]) -> f64 {
    let mut v = scored.iter().filter(|s| s.1).map(|s| s.0);
    let Some(first) = v.next() else {
        return f64::NAN;
    };
    let (sum, count) = v.fold((0.0, 1usize), |(s, c), x| (s + (x - first), c + 1));
    first + sum / count as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_rule_keeps_positives_that_share_one_score() {
        // The demo's sculpture: every bronze point has its segment's score.
        let (pos, neg) = (0.096_798_931_040_717_06, 0.05);
        let score: Vec<f64> = (0..4000)
            .map(|i| if i < 3851 { pos } else { neg })
            .collect();
        let class: Vec<Option<bool>> = (0..4000).map(|i| Some(i < 3851)).collect();
        let r = roc(&score, &class).unwrap();
        assert_eq!(r.paper_rule.tp, 3851);
        assert_eq!(r.paper_rule.threshold, pos);
    }

    #[test]
    fn perfect_and_random_scores() {
        let score = [0.9, 0.8, 0.7, 0.2, 0.1, f64::NAN];
        let class = [
            Some(true),
            Some(true),
            Some(false),
            Some(false),
            Some(false),
            None,
        ];
        let r = roc(&score, &class).unwrap();
        assert_eq!(r.auc, 1.0);
        assert_eq!((r.positives, r.negatives, r.unscored), (2, 3, 0));
        assert_eq!(
            (r.youden.tp, r.youden.fp, r.youden.tn, r.youden.fn_),
            (2, 0, 3, 0)
        );
        assert_eq!(r.youden.threshold, 0.8);
        // Paper rule: mean positive score 0.85 → one of two positives.
        assert_eq!(r.paper_rule.tp, 1);
        assert!((r.paper_rule.sensitivity - 0.5).abs() < 1e-12);
        assert!((r.paper_rule.accuracy - 0.8).abs() < 1e-12);
        // Reversed scores: the direction flips and the AUC stays 1.
        let neg: Vec<f64> = score.iter().map(|s| -s).collect();
        let r = roc(&neg, &class).unwrap();
        assert_eq!((r.auc, r.direction), (1.0, Direction::Lower));
        assert_eq!(r.youden.tp, 2);
        // Ties everywhere: AUC 0.5.
        let r = roc(&[1.0; 6], &class).unwrap();
        assert!((r.auc - 0.5).abs() < 1e-12);
    }

    #[test]
    fn an_unscored_positive_counts_as_a_false_negative() {
        let r = roc(
            &[0.9, f64::NAN, 0.1],
            &[Some(true), Some(true), Some(false)],
        )
        .unwrap();
        assert_eq!((r.youden.tp, r.youden.fn_, r.unscored), (1, 1, 1));
        // Ranked below every scored point, it counts as lost against the negative.
        assert!((r.auc - 0.5).abs() < 1e-12, "{}", r.auc);
    }
}
