//! `albedo convert`: any readable format to any writable one.

use crate::cli::ConvertArgs;
use crate::output::{read_cloud, warn};
use serde_json::json;

pub fn run(args: ConvertArgs) -> anyhow::Result<()> {
    let read = read_cloud(&args.input_file, &args.input)?;
    let cloud = &read.cloud;
    let lost = albedo::io::write(&args.output_file, cloud, &args.output.write_options())?;
    for l in &lost {
        warn(&format!(
            "{}: the target cannot hold {l}",
            args.output_file.display()
        ));
    }
    if args.json {
        let value = json!({
            "input": args.input_file.display().to_string(),
            "output": args.output_file.display().to_string(),
            "input_format": read.format.name(),
            "points": cloud.len(),
            "fields": cloud.field_names(),
            "not_kept": lost,
        });
        crate::output::print_stdout(&(serde_json::to_string_pretty(&value)? + "\n"))?;
    } else {
        eprintln!(
            "wrote {} points ({} fields) to {}",
            cloud.len(),
            cloud.field_names().len(),
            args.output_file.display()
        );
    }
    Ok(())
}
