//! The roc job: how well a score field separates the classes of a truth
//! field (AUC, Youden's operating point and the paper's rule).

use super::inputs::{parse_ids, read_cloud, values_of};
use super::Log;
use crate::error::{Error, Result};
use crate::eval::{roc, Confusion, Roc};
use crate::io::ReadOptions;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
pub struct RocJob {
    pub input: PathBuf,
    pub read: ReadOptions,
    /// The field that scores each point (or `intensity`).
    pub score: String,
    /// The field holding the true class ids.
    pub truth: String,
    /// Positive ids, comma separated.
    pub positive: String,
    /// Negative ids (None: every labelled point that is not positive).
    pub negative: Option<String>,
    /// Draw the ROC curve to this PNG.
    pub plot: Option<PathBuf>,
    /// Also score raw intensity averaged over this many nearest neighbours
    /// (the k_d map's neighbourhood is 20): a control with no physics.
    pub control: Option<usize>,
}

/// The paper's rule with the curve's figures beside it.
#[derive(Debug, Serialize)]
pub struct PaperRule {
    #[serde(flatten)]
    pub point: Confusion,
    pub auc: f64,
    pub positives: usize,
    pub negatives: usize,
}

/// The contract's JSON: auc, the Youden operating point's keys, and
/// `paper_rule` holding the same keys.
#[derive(Debug, Serialize)]
pub struct RocReport {
    /// The operating point of Youden's J (the contract's keys).
    #[serde(flatten)]
    pub youden: Confusion,
    pub auc: f64,
    pub positives: usize,
    pub negatives: usize,
    pub unscored: usize,
    pub direction: crate::eval::Direction,
    pub paper_rule: PaperRule,
    /// The same evaluation of the control, when one was asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control: Option<Box<ControlReport>>,
}

/// A control's ROC: its name (`smooth:20`) and the same keys.
#[derive(Debug, Serialize)]
pub struct ControlReport {
    pub name: String,
    #[serde(flatten)]
    pub roc: RocReport,
}

impl From<&Roc> for RocReport {
    fn from(r: &Roc) -> Self {
        RocReport {
            youden: r.youden,
            auc: r.auc,
            positives: r.positives,
            negatives: r.negatives,
            unscored: r.unscored,
            direction: r.direction,
            paper_rule: PaperRule {
                point: r.paper_rule,
                auc: r.auc,
                positives: r.positives,
                negatives: r.negatives,
            },
            control: None,
        }
    }
}

/// Classes from a truth field: positive ids, negative ids (default: every
/// other labelled point; a point whose truth is NaN is not labelled).
pub fn classes(truth: &[f64], positive: &[i64], negative: Option<&[i64]>) -> Vec<Option<bool>> {
    truth
        .iter()
        .map(|&t| {
            if !t.is_finite() {
                return None;
            }
            let id = t as i64;
            if positive.contains(&id) {
                Some(true)
            } else {
                match negative {
                    Some(neg) if !neg.contains(&id) => None,
                    _ => Some(false),
                }
            }
        })
        .collect()
}

/// The ROC plot: the curve, the chance line and both operating points.
pub fn plot(path: &Path, r: &Roc, title: &str) -> Result<()> {
    let point = |name: &str, c: &Confusion| {
        (
            format!("{name} (threshold {:.4})", c.threshold),
            1.0 - c.specificity,
            c.sensitivity,
        )
    };
    crate::render::plots::roc_curve(
        path,
        &format!("{title} (AUC {:.3})", r.auc),
        &r.curve,
        &[
            point("Youden's J", &r.youden),
            point("paper rule", &r.paper_rule),
        ],
    )
    .map_err(|e| Error::Usage(format!("{}: {e}", path.display())))
}

/// The curve itself and the report.
pub fn run(job: &RocJob, log: &mut Log) -> Result<(Roc, RocReport)> {
    if let Some(p) = &job.plot {
        super::check_output(p)?;
    }
    let cloud = read_cloud(&job.input, &job.read, log)?.cloud;
    let score = values_of(&cloud, &job.input, &job.score)?;
    let truth = values_of(&cloud, &job.input, &job.truth)?;
    let positive = parse_ids(&job.positive)?;
    let negative = match &job.negative {
        Some(s) => Some(parse_ids(s)?),
        None => None,
    };
    let class = classes(&truth, &positive, negative.as_deref());
    let Some(r) = roc(&score, &class) else {
        return Err(Error::bad_input(
            &job.input,
            format!(
                "needs both positive ({}) and negative points in '{}'",
                job.positive, job.truth
            ),
        ));
    };
    if let Some(p) = &job.plot {
        plot(p, &r, &format!("{} against {}", job.score, job.truth))?;
    }
    let mut report = RocReport::from(&r);
    if let Some(k) = job.control {
        let smooth = crate::eval::smoothed_intensity(&cloud, k);
        if let Some(c) = roc(&smooth, &class) {
            report.control = Some(Box::new(ControlReport {
                name: format!("smooth:{k}"),
                roc: RocReport::from(&c),
            }));
        }
    }
    Ok((r, report))
}
