//! `albedo roc`: ROC curve, AUC and confusion counts of a score field.

use crate::cli::RocArgs;
use crate::output::{print_json, print_stdout, with_terminal};
use albedo::eval::{Confusion, Direction};
use albedo::pipeline::roc::{self, RocJob};

pub fn run(args: RocArgs) -> anyhow::Result<()> {
    let job = RocJob {
        input: args.input_file.clone(),
        read: args.input.read_options(),
        score: args.score.clone(),
        truth: args.truth.clone(),
        positive: args.positive.clone(),
        negative: args.negative.clone(),
        plot: args.plot.clone(),
        control: args.control,
    };
    let (r, report) = with_terminal(|log| roc::run(&job, log))?;
    if args.json {
        return print_json(&report);
    }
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
        if r.direction == Direction::Higher { "higher" } else { "lower" },
        if r.unscored > 0 { format!(", {} without a score (predicted negative)", r.unscored) } else { String::new() },
        line("youden", &r.youden),
        line("paper rule", &r.paper_rule),
    ))?;
    if let Some(c) = &report.control {
        print_stdout(&format!(
            "control {}: raw intensity averaged over the same neighbourhood — AUC {:.4} (score {} {:+.4})\n{}\n",
            c.name,
            c.roc.auc,
            args.score,
            r.auc - c.roc.auc,
            line("youden", &c.roc.youden),
        ))?;
    }
    Ok(())
}
