//! `albedo normals`: the geometry stage.

use crate::cli::{MethodArg, NeighboursArg, NormalsArgs};
use crate::output::{print_stdout, read_cloud, warn};
use albedo::geometry::{
    estimate_normals, range_and_incidence, NeighbourMode, NormalMethod, NormalOptions,
};
use anyhow::Context;
use serde_json::json;

/// Clouds above this size get a progress bar.
const PROGRESS_POINTS: usize = 1_000_000;

pub fn run(args: NormalsArgs) -> anyhow::Result<()> {
    albedo::timing::mark("start");
    let read = read_cloud(&args.input_file, &args.input)?;
    albedo::timing::mark("read");
    let mut cloud = read.cloud;
    let options = NormalOptions {
        k: args.k,
        method: match args.method {
            MethodArg::Auto => NormalMethod::Auto,
            MethodArg::Pca => NormalMethod::Pca,
            MethodArg::Robust => NormalMethod::Robust,
        },
        neighbours: match args.neighbours {
            NeighboursArg::Knn => NeighbourMode::Knn,
            NeighboursArg::Grid => NeighbourMode::Grid,
        },
        orient: !args.unoriented,
        ..Default::default()
    };
    let n = cloud.len();
    let bar = (n > PROGRESS_POINTS).then(|| {
        let bar = indicatif::ProgressBar::new(n as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "normals {bar:40} {pos}/{len} points ({per_sec}, {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let progress = |done: usize| {
        if let Some(b) = &bar {
            b.inc(done as u64);
        }
    };
    let normals = estimate_normals(&cloud, &options, &progress)
        .with_context(|| format!("{}", args.input_file.display()))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    albedo::timing::mark("normals");
    let geometry = range_and_incidence(&cloud, &normals);
    albedo::timing::mark("range");
    let valid_points = n - normals.invalid;
    let with_normal = normals.nx.iter().filter(|v| !v.is_nan()).count();
    let facing = with_normal - geometry.facing_away;
    if normals.degenerate > 0 {
        warn(&format!(
            "{}: {} points have a degenerate neighbourhood (fewer than 3 distinct points, or collinear): their normals are NaN",
            args.input_file.display(),
            normals.degenerate
        ));
    }
    if normals.invalid > 0 {
        warn(&format!(
            "{}: {} points are not measurements (NaN coordinates or at the sensor origin): their geometry fields are NaN",
            args.input_file.display(),
            normals.invalid
        ));
    }
    if !cloud.origin.is_known() {
        warn("the sensor origin is unknown: range and incidence_deg are NaN (give --origin x,y,z)");
    }
    let summary = json!({
        "input": args.input_file.display().to_string(),
        "output": args.output_file.display().to_string(),
        "points": n,
        "valid_points": valid_points,
        "with_normal": with_normal,
        "degenerate": normals.degenerate,
        "facing_sensor": facing,
        "share_with_normal": with_normal as f64 / valid_points.max(1) as f64,
        "share_facing_sensor": facing as f64 / with_normal.max(1) as f64,
        "method": format!("{:?}", args.method).to_lowercase(),
        "neighbours": format!("{:?}", args.neighbours).to_lowercase(),
        "k": args.k,
    });
    crate::stages::set_geometry_fields(&mut cloud, normals, geometry.range, geometry.incidence_deg);
    crate::output::write_cloud(&args.output_file, &cloud, &args.output)?;
    albedo::timing::mark("write");
    if args.json {
        print_stdout(&(serde_json::to_string_pretty(&summary)? + "\n"))?;
    } else {
        eprintln!(
            "{}: {with_normal} of {valid_points} valid points have a normal ({:.2}%), {:.2}% of them face the sensor; wrote {}",
            args.input_file.display(),
            100.0 * with_normal as f64 / valid_points.max(1) as f64,
            100.0 * facing as f64 / with_normal.max(1) as f64,
            args.output_file.display()
        );
    }
    Ok(())
}
