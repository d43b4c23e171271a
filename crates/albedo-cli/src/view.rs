//! `albedo view`: an interactive 3D page of any cloud.

use crate::cli::ViewArgs;
use crate::output::{print_json, with_terminal};
use albedo::pipeline::view::{self, ViewJob};

pub fn run(args: ViewArgs) -> anyhow::Result<()> {
    let job = ViewJob {
        input: args.input_file.clone(),
        output: args.output_file.clone(),
        read: args.input.read_options(),
        field: args.field.clone(),
        max_points: args.max_points,
        title: args.title.clone(),
    };
    let r = with_terminal(|log| view::run(&job, log))?;
    if args.json {
        return print_json(&r);
    }
    eprintln!(
        "{}: {} of {} points, {} fields (coloured by {} first); wrote {} ({:.1} MB): open it in a browser",
        r.input,
        r.shown,
        r.points,
        r.fields.len(),
        r.field,
        r.output,
        r.bytes as f64 / 1e6
    );
    Ok(())
}
