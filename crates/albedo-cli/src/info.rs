//! `albedo info`: what a file holds.

use crate::cli::InfoArgs;
use crate::output::{json_number, read_cloud};
use albedo::stats::summarise_fields;
use albedo::SensorOrigin;
use serde_json::json;

macro_rules! outln {
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($out, $($arg)*);
    }};
}

pub fn run(args: InfoArgs) -> anyhow::Result<()> {
    let read = read_cloud(&args.file, &args.input)?;
    let cloud = &read.cloud;
    let fields = summarise_fields(cloud);
    let invalid = cloud.invalid_count();
    let bounds = cloud.bounds();
    let (origin, scan_origins): (Option<[f64; 3]>, Vec<[f64; 3]>) = match &cloud.origin {
        SensorOrigin::Unknown => (None, vec![]),
        SensorOrigin::Single(o) => (Some(*o), vec![*o]),
        SensorOrigin::PerScan { origins, .. } => {
            let same = origins.windows(2).all(|w| w[0] == w[1]);
            (same.then(|| origins[0]), origins.clone())
        }
    };
    let grid = cloud.grid.as_ref().map(|g| [g.rows, g.cols]);
    if args.json {
        let value = json!({
            "file": args.file.display().to_string(),
            "format": read.format.name(),
            "points": cloud.len(),
            "invalid": invalid,
            "fields": fields.iter().map(|f| json!({
                "name": f.name,
                "type": f.type_name,
                "min": json_number(f.min),
                "max": json_number(f.max),
                "nan": f.nan,
            })).collect::<Vec<_>>(),
            "bounds": bounds.map(|(lo, hi)| json!({"min": lo, "max": hi})),
            "origin": origin,
            "scan_origins": scan_origins,
            "grid": grid,
            "intensity": cloud.intensity.as_ref().map(|c| json!({
                "field": c.source_name,
                "source_type": c.source_type.name(),
                "kind": format!("{:?}", c.kind).to_lowercase(),
                "full_scale": c.full_scale,
                "offset": c.offset,
            })),
        });
        return crate::output::print_stdout(&(serde_json::to_string_pretty(&value)? + "\n"));
    }
    let mut out = String::new();
    outln!(out, "file:    {}", args.file.display());
    outln!(out, "format:  {}", read.format);
    outln!(out, "points:  {} ({} invalid)", cloud.len(), invalid);
    match (&cloud.origin, origin) {
        (SensorOrigin::Unknown, _) => outln!(out, "origin:  unknown (give --origin x,y,z)"),
        (SensorOrigin::PerScan { origins, .. }, _) => {
            outln!(out, "origin:  {} scans", origins.len());
            for (i, o) in origins.iter().enumerate() {
                outln!(out, "  scan {i}: {}, {}, {}", o[0], o[1], o[2]);
            }
        }
        (_, Some(o)) => outln!(out, "origin:  {}, {}, {}", o[0], o[1], o[2]),
        _ => {}
    }
    match grid {
        Some([r, c]) => outln!(out, "grid:    {r} rows × {c} columns"),
        None => outln!(out, "grid:    none (unorganized)"),
    }
    if let Some((lo, hi)) = bounds {
        outln!(
            out,
            "bounds:  x {:.3} … {:.3}, y {:.3} … {:.3}, z {:.3} … {:.3}",
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2]
        );
    }
    if let Some(c) = &cloud.intensity {
        outln!(
            out,
            "intensity: '{}' ({} × {} + {}), normalised to [0, 1]",
            c.source_name,
            c.source_type,
            c.full_scale,
            c.offset
        );
    }
    let width = fields
        .iter()
        .map(|f| f.name.len())
        .max()
        .unwrap_or(4)
        .max(5);
    outln!(out, "fields:");
    outln!(
        out,
        "  {:width$}  {:5}  {:>16}  {:>16}  {:>8}",
        "name",
        "type",
        "min",
        "max",
        "nan"
    );
    for f in &fields {
        outln!(
            out,
            "  {:width$}  {:5}  {:>16}  {:>16}  {:>8}",
            f.name,
            f.type_name,
            fmt_num(f.min),
            fmt_num(f.max),
            f.nan
        );
    }
    crate::output::print_stdout(&out)
}

fn fmt_num(v: f64) -> String {
    if v.is_nan() {
        "-".into()
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v}")
    } else {
        format!("{v:.6}")
    }
}
