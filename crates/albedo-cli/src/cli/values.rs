//! Parsers and value enums shared by the flags.

use albedo::geometry::JetMode;
use albedo::io::{Encoding, Format};

pub fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s.split(',').filter_map(|p| p.trim().parse().ok()).collect();
    match v.as_slice() {
        [a, b] if a.is_finite() && b.is_finite() && a < b => Ok((*a, *b)),
        _ => Err(format!("'{s}' is not lo,hi (two numbers, lo < hi)")),
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum MethodArg {
    Pca,
    Robust,
    Auto,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum NeighboursArg {
    Knn,
    Grid,
}

pub fn parse_format(s: &str) -> Result<Format, String> {
    Format::from_name(s).ok_or_else(|| {
        format!("unknown format '{s}' (las, laz, e57, ply, pcd, kitti, nuscenes, csv)")
    })
}

pub fn parse_encoding(s: &str) -> Result<Encoding, String> {
    Encoding::from_name(s).ok_or_else(|| {
        format!("unknown encoding '{s}' (ascii, binary, binary_big_endian, binary_compressed)")
    })
}

pub fn positive_f64(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a positive number")),
    }
}

pub fn parse_origin(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let values: Vec<f64> = parts.iter().filter_map(|p| p.parse::<f64>().ok()).collect();
    match values.as_slice() {
        [x, y, z] if values.iter().all(|v| v.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!(
            "'{s}' is not x,y,z (three finite numbers separated by commas)"
        )),
    }
}

/// `--jet` / `--no-jet` (clap refuses both): the normal at the point.
pub fn jet_mode(jet: bool, no_jet: bool) -> JetMode {
    match (jet, no_jet) {
        (true, _) => JetMode::Always,
        (false, true) => JetMode::Never,
        (false, false) => JetMode::Adaptive,
    }
}
