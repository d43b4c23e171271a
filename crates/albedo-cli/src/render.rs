//! `albedo render`: a colour-mapped picture of any field.

use crate::cli::RenderArgs;
use crate::output::{print_stdout, read_cloud};
use crate::roc::values_of;
use albedo::cloud::names;
use albedo::render::image::{render_png, Colormap, RenderOptions, View};
use anyhow::bail;

pub fn run(args: RenderArgs) -> anyhow::Result<()> {
    let cloud = read_cloud(&args.input_file, &args.input)?.cloud;
    let values = values_of(&cloud, &args.input_file, &args.field)?;
    let Some(view) = View::from_name(&args.view) else {
        bail!(
            "--view {}: one of panorama, top, front, perspective",
            args.view
        );
    };
    let Some(colormap) = Colormap::from_name(&args.colormap) else {
        bail!(
            "--colormap {}: one of jet, turbo, viridis, gray",
            args.colormap
        );
    };
    if view == View::Panorama && !cloud.origin.is_known() && cloud.grid.is_none() {
        bail!(
            "{}: a panorama needs the sensor origin (--origin x,y,z) or a scan grid",
            args.input_file.display()
        );
    }
    let title = args.title.clone().unwrap_or_else(|| {
        format!(
            "{}: {}",
            args.input_file
                .file_name()
                .map_or("".into(), |s| s.to_string_lossy().into_owned()),
            args.field
        )
    });
    // Ids are categories, not quantities: one distinct colour each.
    let categorical = args.categorical
        || [
            names::SEGMENT,
            names::MATERIAL,
            names::LABEL,
            names::INSTANCE,
            "classification",
        ]
        .contains(&args.field.as_str());
    // A legend of the ids present, when they are few enough to list.
    let legend: Vec<(i64, String)> = if categorical {
        let mut ids: Vec<i64> = values
            .iter()
            .filter(|v| v.is_finite())
            .map(|&v| v as i64)
            .collect();
        ids.sort_unstable();
        ids.dedup();
        if ids.len() <= 30 {
            ids.into_iter().map(|id| (id, id.to_string())).collect()
        } else {
            Vec::new()
        }
    } else {
        Vec::new()
    };
    let stats = render_png(
        &args.output_file,
        &cloud,
        &values,
        &RenderOptions {
            view,
            colormap,
            range: args.range,
            width: args.width,
            title,
            label: args.field.clone(),
            categorical,
            legend,
        },
    )?;
    if args.json {
        print_stdout(&(serde_json::to_string_pretty(&stats)? + "\n"))?;
    } else {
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
    }
    Ok(())
}
