//! `albedo normals`: the geometry stage.

use crate::cli::{MethodArg, NeighboursArg, NormalsArgs};
use crate::output::{print_json, with_terminal};
use albedo::geometry::{NeighbourMode, NormalMethod, NormalOptions};
use albedo::io::ReadOptions;
use albedo::pipeline::normals::{self, NormalsJob};

pub fn run(args: NormalsArgs) -> anyhow::Result<()> {
    let job = NormalsJob {
        input: args.input_file.clone(),
        output: args.output_file.clone(),
        read: ReadOptions {
            write_trajectory: args.trajectory.write_trajectory.clone(),
            ..args.input.read_options()
        },
        write: args.output.write_options(),
        normals: NormalOptions {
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
            cells_for_large_sizes: args.fast_adaptive,
            jet: crate::cli::jet_mode(args.jet, args.no_jet),
            ..Default::default()
        },
        method_name: format!("{:?}", args.method).to_lowercase(),
        neighbours_name: format!("{:?}", args.neighbours).to_lowercase(),
        max_memory: args.max_memory,
    };
    let r = with_terminal(|log| normals::run(&job, log))?;
    if args.json {
        return print_json(&r);
    }
    eprintln!(
        "{}: {} of {} valid points have a normal ({:.2}%), {:.2}% of them face the sensor (positions: {}); wrote {}",
        r.input,
        r.with_normal,
        r.valid_points,
        100.0 * r.share_with_normal,
        100.0 * r.share_facing_sensor,
        r.sensor_position,
        r.output
    );
    if let (Some(tiles), Some(past)) = (r.tiles, r.points_past_halo) {
        eprintln!(
            "  out of core: {tiles} tiles, {past} points' neighbourhoods past their tile's halo"
        );
    }
    Ok(())
}
