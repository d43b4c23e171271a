//! `albedo info`: what a file holds.

use crate::cli::InfoArgs;
use crate::output::{print_json, with_terminal};
use albedo::pipeline::info;

macro_rules! outln {
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($out, $($arg)*);
    }};
}

pub fn run(args: InfoArgs) -> anyhow::Result<()> {
    let r = with_terminal(|log| info::run(&args.file, &args.input.read_options(), log))?;
    if args.json {
        return print_json(&r);
    }
    let mut out = String::new();
    outln!(out, "file:    {}", r.file);
    outln!(out, "format:  {}", r.format);
    outln!(out, "points:  {} ({} invalid)", r.points, r.invalid);
    match (r.per_scan, r.origin) {
        (true, _) => {
            outln!(out, "origin:  {} scans", r.scan_origins.len());
            for (i, o) in r.scan_origins.iter().enumerate() {
                outln!(out, "  scan {i}: {}, {}, {}", o[0], o[1], o[2]);
            }
        }
        (false, Some(o)) => outln!(out, "origin:  {}, {}, {}", o[0], o[1], o[2]),
        (false, None) => outln!(out, "origin:  unknown (give --origin x,y,z)"),
    }
    match r.grid {
        Some([rows, cols]) => outln!(out, "grid:    {rows} rows × {cols} columns"),
        None => outln!(out, "grid:    none (unorganized)"),
    }
    if let Some(b) = &r.bounds {
        let (lo, hi) = (b.min, b.max);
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
    if let Some(c) = &r.intensity {
        outln!(
            out,
            "intensity: '{}' ({} × {} + {}), normalised to [0, 1]",
            c.field,
            c.source_type,
            c.full_scale,
            c.offset
        );
    }
    print_fields(&mut out, &r.fields);
    crate::output::print_stdout(&out)
}

fn print_fields(out: &mut String, fields: &[info::FieldInfo]) {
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
    for f in fields {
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
