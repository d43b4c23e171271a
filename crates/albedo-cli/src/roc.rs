//! `albedo roc`: ROC curve, AUC and confusion counts of a score field.

use crate::cli::RocArgs;
use crate::output::{json_number, print_stdout, read_cloud};
use crate::stages::parse_ids;
use albedo::eval::{roc, Confusion, Roc};
use albedo::PointCloud;
use anyhow::bail;
use serde_json::{json, Value};
use std::path::Path;

/// The values of a field (or the intensity channel) as f64.
pub fn values_of(cloud: &PointCloud, path: &Path, name: &str) -> anyhow::Result<Vec<f64>> {
    if let Some(i) = cloud
        .intensity
        .as_ref()
        .filter(|i| i.source_name == name || name == "intensity")
    {
        return Ok(i.values.iter().map(|v| *v as f64).collect());
    }
    match cloud.field(name) {
        Some(f) => Ok(f.data.to_f64_vec()),
        None => bail!(
            "{}: no field '{name}' (fields: {})",
            path.display(),
            cloud.field_names().join(", ")
        ),
    }
}

pub fn confusion_json(c: &Confusion) -> Value {
    json!({
        "threshold": json_number(c.threshold),
        "accuracy": json_number(c.accuracy),
        "sensitivity": json_number(c.sensitivity),
        "specificity": json_number(c.specificity),
        "precision": json_number(c.precision),
        "f1": json_number(c.f1),
        "iou": json_number(c.iou),
        "tp": c.tp, "fp": c.fp, "tn": c.tn, "fn": c.fn_,
    })
}

/// The contract's JSON: auc, the Youden operating point's keys, and
/// `paper_rule` holding the same keys.
pub fn roc_json(r: &Roc) -> Value {
    let mut v = confusion_json(&r.youden);
    v["auc"] = json_number(r.auc);
    v["positives"] = json!(r.positives);
    v["negatives"] = json!(r.negatives);
    v["unscored"] = json!(r.unscored);
    v["direction"] = json!(r.direction);
    let mut p = confusion_json(&r.paper_rule);
    p["auc"] = json_number(r.auc);
    p["positives"] = json!(r.positives);
    p["negatives"] = json!(r.negatives);
    v["paper_rule"] = p;
    v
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
pub fn plot(path: &Path, r: &Roc, title: &str) -> anyhow::Result<()> {
    let point = |name: &str, c: &Confusion| {
        (
            format!("{name} (threshold {:.4})", c.threshold),
            1.0 - c.specificity,
            c.sensitivity,
        )
    };
    albedo::render::plots::roc_curve(
        path,
        &format!("{title} (AUC {:.3})", r.auc),
        &r.curve,
        &[
            point("Youden's J", &r.youden),
            point("paper rule", &r.paper_rule),
        ],
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

pub fn run(args: RocArgs) -> anyhow::Result<()> {
    let cloud = read_cloud(&args.input_file, &args.input)?.cloud;
    let score = values_of(&cloud, &args.input_file, &args.score)?;
    let truth = values_of(&cloud, &args.input_file, &args.truth)?;
    let positive = parse_ids(&args.positive).map_err(anyhow::Error::msg)?;
    let negative = match &args.negative {
        Some(s) => Some(parse_ids(s).map_err(anyhow::Error::msg)?),
        None => None,
    };
    let class = classes(&truth, &positive, negative.as_deref());
    let Some(r) = roc(&score, &class) else {
        bail!(
            "{}: needs both positive ({}) and negative points in '{}'",
            args.input_file.display(),
            args.positive,
            args.truth
        );
    };
    if let Some(p) = &args.plot {
        plot(p, &r, &format!("{} against {}", args.score, args.truth))?;
    }
    if args.json {
        print_stdout(&(serde_json::to_string_pretty(&roc_json(&r))? + "\n"))?;
    } else {
        let line = |name: &str, c: &Confusion| {
            format!(
                "{name:<12} threshold {:>9.4}  accuracy {:.3}  sensitivity {:.3}  specificity {:.3}  precision {:.3}  F1 {:.3}  IoU {:.3}  TP {} FP {} TN {} FN {}",
                c.threshold, c.accuracy, c.sensitivity, c.specificity, c.precision, c.f1, c.iou, c.tp, c.fp, c.tn, c.fn_
            )
        };
        print_stdout(&format!(
            "{}: {} against {} — {} positives, {} negatives, AUC {:.4} (positives score {}){}\n{}\n{}\n",
            args.input_file.display(),
            args.score,
            args.truth,
            r.positives,
            r.negatives,
            r.auc,
            if r.direction == albedo::eval::Direction::Higher { "higher" } else { "lower" },
            if r.unscored > 0 { format!(", {} without a score (predicted negative)", r.unscored) } else { String::new() },
            line("youden", &r.youden),
            line("paper rule", &r.paper_rule),
        ))?;
    }
    Ok(())
}
