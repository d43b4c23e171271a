//! `albedo segment`: threshold, region growing, material labelling.

use crate::cli::{SegmentArgs, SegmentMethodArg};
use crate::output::{print_json, with_terminal};
use albedo::pipeline::segment::{self, Interval, ModelMerging, SegmentJob, SegmentMethod};
use albedo::segment::RegionOptions;

fn interval_of(args: &SegmentArgs) -> anyhow::Result<Option<Interval>> {
    Ok(match (&args.train, args.lo, args.hi) {
        (Some(train), _, _) => {
            let (Some(truth), Some(positive)) = (&args.truth, &args.positive) else {
                anyhow::bail!("--train needs --truth FIELD and --positive IDS");
            };
            Some(Interval::Trained {
                train: train.clone(),
                truth: truth.clone(),
                positive: positive.clone(),
            })
        }
        (None, Some(lo), Some(hi)) => Some(Interval::Given { lo, hi }),
        _ => None,
    })
}

pub fn run(args: SegmentArgs) -> anyhow::Result<()> {
    let method = match args.method {
        SegmentMethodArg::Threshold => SegmentMethod::Threshold,
        SegmentMethodArg::Region => SegmentMethod::Region,
        SegmentMethodArg::Materials => SegmentMethod::Materials,
    };
    let interval = if method == SegmentMethod::Threshold {
        interval_of(&args)?
    } else {
        None
    };
    let job = SegmentJob {
        input: args.input_file.clone(),
        output: args.output_file.clone(),
        read: args.input.read_options(),
        write: args.output.write_options(),
        method,
        interval,
        region: RegionOptions {
            k: args.k,
            tolerance: args.tolerance,
            max_normal_angle_deg: args.normal_angle,
            min_size: args.min_size,
            grid: matches!(args.neighbours, crate::cli::NeighboursArg::Grid),
            ..Default::default()
        },
        segments: args.segments.clone(),
        materials: args.materials.clone(),
        calibration: args.calibration.clone(),
        max_distance: args.max_distance,
        merge: !args.no_merge,
        merge_by_model: if args.no_merge {
            ModelMerging::Off
        } else if args.merge_by_model {
            ModelMerging::Required
        } else {
            ModelMerging::WhereMapped
        },
        grazing_limit_deg: args.grazing_limit,
        matches: args.r#match.clone(),
        evaluate: match (method, &args.truth, &args.positive) {
            (SegmentMethod::Region | SegmentMethod::Materials, Some(t), Some(p)) => Some((
                t.clone(),
                albedo::pipeline::inputs::parse_ids(p).map_err(anyhow::Error::msg)?,
            )),
            _ => None,
        },
        max_memory: args.max_memory,
    };
    let r = with_terminal(|log| segment::run(&job, log))?;
    if args.json {
        print_json(&r)?;
    } else if let Some(b) = &r.best_segment {
        eprintln!(
            "{}: best single segment for {} = {}: segment {} with IoU {:.3} ({} true points, in {} segments)",
            r.input,
            args.truth.as_deref().unwrap_or(""),
            args.positive.as_deref().unwrap_or(""),
            b.segment,
            b.iou,
            b.positives,
            b.segments_touched
        );
    }
    Ok(())
}
