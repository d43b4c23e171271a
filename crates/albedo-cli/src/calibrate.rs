//! `albedo calibrate`: Z_att from scans of one target at several distances.

use crate::cli::CalibrateArgs;
use crate::output::{print_json, with_terminal};
use albedo::pipeline::calibrate::{self, CalibrateJob};

pub fn run(args: CalibrateArgs) -> anyhow::Result<()> {
    let job = CalibrateJob {
        files: args.files.clone(),
        read: args.input.read_options(),
        reflectance: args.reflectance,
        output: args.output.clone(),
        model: args.model.clone(),
        k: args.k,
    };
    let r = with_terminal(|log| calibrate::run(&job, log))?;
    eprintln!("plot: {}", r.plot.display());
    if args.json {
        return print_json(&r);
    }
    eprintln!(
        "Z_att: {} (RMSE {:.4}, R² {:.4}) -> {}",
        r.model, r.rmse, r.r2, r.output
    );
    for c in &r.candidates {
        eprintln!("  {:<15} AIC {:>12.1}  RMSE {:.4}", c.model, c.aic, c.rmse);
    }
    Ok(())
}
