//! `albedo render`: a colour-mapped picture of any field.

use crate::cli::RenderArgs;
use crate::output::{print_stdout, with_terminal};
use albedo::pipeline::render::{self, RenderJob};

pub fn run(args: RenderArgs) -> anyhow::Result<()> {
    let job = RenderJob {
        input: args.input_file.clone(),
        output: args.output_file.clone(),
        read: args.input.read_options(),
        field: args.field.clone(),
        view: args.view.clone(),
        colormap: args.colormap.clone(),
        range: args.range,
        width: args.width,
        title: args.title.clone(),
        categorical: args.categorical,
    };
    let stats = with_terminal(|log| render::run(&job, log))?;
    if args.json {
        // In the order RenderStats declares its fields.
        return print_stdout(&(serde_json::to_string_pretty(&stats)? + "\n"));
    }
    eprintln!(
        "{}: {} points coloured by {} ({:.4}–{:.4}), {} without a value in grey; wrote {} ({}×{})",
        args.input_file.display(),
        stats.coloured,
        args.field,
        stats.range.0,
        stats.range.1,
        stats.grey,
        args.output_file.display(),
        stats.width,
        stats.height
    );
    Ok(())
}
