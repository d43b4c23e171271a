//! `albedo compare`: do scans of the same surfaces agree?

use crate::cli::CompareArgs;
use crate::output::{print_json, print_stdout, with_terminal};
use albedo::eval::compare::{Agreement, MatchOptions};
use albedo::pipeline::compare::{self, CompareJob};

pub fn run(args: CompareArgs) -> anyhow::Result<()> {
    let job = CompareJob {
        inputs: args.inputs.clone(),
        read: args.input.read_options(),
        field: args.field.clone(),
        by: args.by.clone(),
        group: args.group.clone(),
        matching: MatchOptions {
            radius: args.radius,
            max_normal_deg: args.normal_angle,
        },
        control: args.control,
        plot: args.plot.clone(),
    };
    let r = with_terminal(|log| compare::run(&job, log))?;
    if args.json {
        return print_json(&r);
    }
    let line = |what: &str, g: &Agreement| {
        if g.pairs == 0 {
            return format!("  {what:<22} no matched pair has a finite, positive value in both\n");
        }
        format!(
            "  {what:<22} median |Δ ln| {:.3}  p90 {:.3}  (median Δ ln {:+.3}; scene IQR of ln {:.3}: ratio {:.2})\n",
            g.median_abs_log_diff, g.p90_abs_log_diff, g.median_log_diff, g.iqr_log, g.median_over_iqr
        )
    };
    let mut out = String::new();
    for p in &r.pairs {
        let within = if !p.radius.is_nan() {
            format!("within {:.3}", p.radius)
        } else {
            "no radius: too few points to measure the spacing".to_string()
        };
        out += &format!(
            "{} vs {}: {} points matched ({within}{})\n",
            p.a,
            p.b,
            p.matched,
            if p.normals_checked {
                ", normals within the angle"
            } else {
                ", no normals compared"
            }
        );
        out += &line(&r.field, &p.field);
        out += &line("raw intensity", &p.intensity);
        if let (Some(c), Some(name)) = (&p.control, &r.control) {
            out += &line(&format!("control {name}"), c);
        }
        if let Some(g) = &p.group_field {
            for ga in &p.groups {
                out += &format!(
                    "    {g} {:>5}: {:>7} pairs, median |Δ ln| {} {:.3}, raw {:.3}\n",
                    ga.group,
                    ga.field.pairs,
                    r.field,
                    ga.field.median_abs_log_diff,
                    ga.intensity.median_abs_log_diff
                );
            }
        }
    }
    print_stdout(&out)
}
