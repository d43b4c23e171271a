//! `albedo convert`: any readable format to any writable one.

use crate::cli::ConvertArgs;
use crate::output::{print_json, with_terminal};
use albedo::pipeline::convert::{self, ConvertJob};

pub fn run(args: ConvertArgs) -> anyhow::Result<()> {
    let job = ConvertJob {
        input: args.input_file.clone(),
        output: args.output_file.clone(),
        read: args.input.read_options(),
        write: args.output.write_options(),
    };
    let r = with_terminal(|log| convert::run(&job, log))?;
    if args.json {
        return print_json(&r);
    }
    eprintln!(
        "wrote {} points ({} fields) to {}",
        r.points,
        r.fields.len(),
        r.output
    );
    Ok(())
}
