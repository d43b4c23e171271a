//! `albedo characterize`: material parameters from scans at several angles.

use crate::cli::CharacterizeArgs;
use crate::output::{print_json, with_terminal};
use albedo::pipeline::characterize::{self, CharacterizeJob};

pub fn run(args: CharacterizeArgs) -> anyhow::Result<()> {
    let job = CharacterizeJob {
        files: args.files.clone(),
        name: args.name.clone(),
        calibration: args.calibration.clone(),
        merge: args.merge.clone(),
        output: args.output.clone(),
        huber: args.huber,
        k: args.k,
        read: args.input.read_options(),
    };
    let r = with_terminal(|log| characterize::run(&job, log))?;
    if r.merged {
        eprintln!(
            "merged {} entries into {}",
            r.entries.materials.len(),
            r.output
        );
        return Ok(());
    }
    if args.json {
        return print_json(&r);
    }
    for e in r.entries.materials.iter().filter(|e| e.best) {
        eprintln!(
            "{}: best {} (kd {:.4} ± {:.4}, RMSE {:.4})",
            e.name, e.model, e.kd, e.kd_stderr, e.rmse
        );
    }
    eprintln!(
        "wrote {} entries to {}",
        r.entries.materials.len(),
        r.output
    );
    Ok(())
}
