//! `albedo demo`: the whole job on an embedded example (the pipeline's
//! demo), and a table of its measures against the paper's targets.

use crate::cli::DemoArgs;
use crate::output::{print_stdout, with_terminal};
use albedo::pipeline::demo::{self, DemoJob, DemoReport};
use serde_json::Value;

pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let job = DemoJob {
        out: args.out.clone(),
        real: args.real.clone(),
        // The usual places, and the one beside this source tree.
        shared_roots: demo::shared_roots()
            .into_iter()
            .chain([std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")])
            .collect(),
    };
    let report = with_terminal(|log| demo::run(&job, log))?;
    print_stdout(&table(&job, &report))?;
    if args.json {
        print_stdout(&(serde_json::to_string_pretty(&report.metrics)? + "\n"))?;
    }
    Ok(())
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The true k_d of the sculpture's material, from the materials table.
fn bronze_kd(metrics: &Value) -> f64 {
    metrics["materials"]
        .as_array()
        .and_then(|m| {
            m.iter()
                .find(|e| e["material"] == demo::SCULPTURE_MATERIAL)
                .map(|e| num(&e["kd"]))
        })
        .unwrap_or(f64::NAN)
}

/// The measures against the targets, as printed after the demo.
fn table(job: &DemoJob, report: &DemoReport) -> String {
    let m = &report.metrics;
    let s = &m["sculpture"];
    let mut t = format!(
        "albedo demo: {} figures, metrics.json and index.html in {} ({:.1} s)\n\n",
        report.figures.len(),
        job.out.display(),
        report.seconds
    );
    t += "  measure                                   value     target\n";
    t += &format!(
        "  sculpture accuracy (Youden)              {:>7.2} %   >= 95 %\n",
        100.0 * num(&s["accuracy"])
    );
    t += &format!(
        "  sculpture sensitivity (Youden)           {:>7.2} %   >= 95 %\n",
        100.0 * num(&s["sensitivity"])
    );
    t += &format!(
        "  sculpture specificity (Youden)           {:>7.2} %\n",
        100.0 * num(&s["specificity"])
    );
    t += &format!(
        "  sculpture AUC                            {:>9.4}\n",
        num(&s["auc"])
    );
    t += &format!(
        "  paper rule accuracy / sensitivity        {:>5.1} / {:.1} %   (paper: 69.8 / 94.6 %)\n",
        100.0 * num(&s["paper_rule"]["accuracy"]),
        100.0 * num(&s["paper_rule"]["sensitivity"])
    );
    t += &format!(
        "  best region IoU with the sculpture       {:>9.4}   >= 0.9\n",
        num(&s["region_iou"])
    );
    t += &format!(
        "  k_d alone: AUC                           {:>9.4}\n",
        num(&m["sculpture_kd_only"]["auc"])
    );
    let e = &m["diffuse_kd_error"];
    t += &format!(
        "  diffuse k_d error < 60°: median          {:>7.2} %   <= 2 %\n",
        100.0 * num(&e["median"])
    );
    t += &format!(
        "  diffuse k_d error < 60°: 90th pct        {:>7.2} %   <= 6 %\n",
        100.0 * num(&e["p90"])
    );
    let p = &m["second_position"];
    t += &format!(
        "  sculpture k_d, positions 1 / 2           {:.3} / {:.3}   (true {:.2})\n",
        num(&p["first_sculpture_kd_median"]),
        num(&p["sculpture_kd_median"]),
        bronze_kd(m)
    );
    if let Some(r) = m.get("real") {
        t += &format!(
            "  real scan: k_d for {} of {} points, {} segments\n",
            r["with_kd"], r["points"], r["segments"]
        );
    }
    t
}
