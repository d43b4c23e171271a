//! Command-line flags, one definition per flag.

use albedo::io::{Encoding, Format, ReadOptions};
use clap::{Args, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "albedo",
    version,
    about = "Turn a LiDAR scan into a map of what its surfaces are made of",
    long_about = "albedo removes the range and incidence-angle effects from LiDAR intensity to recover \
each surface's diffuse reflectance k_d, and segments scans by it.\n\n\
Formats: LAS/LAZ, E57, PLY, PCD, KITTI .bin, nuScenes .pcd.bin (read), CSV/XYZ."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Describe a point cloud: format, counts, fields, bounds, origin, grid.
    #[command(
        after_help = "Examples:\n  albedo info scan.e57\n  albedo info frame.pcd --json | jq .points"
    )]
    Info(InfoArgs),
    /// Convert between formats, keeping every point and every field the target can hold.
    #[command(
        after_help = "Examples:\n  albedo convert scan.e57 scan.laz\n  albedo convert 000000.bin frame.ply --encoding ascii\n  albedo convert points.xyz points.las --origin 0,0,1.7"
    )]
    Convert(ConvertArgs),
    /// Surface normals, curvature, range and incidence angle for every point.
    #[command(
        after_help = "Adds the fields nx ny nz curvature planarity range incidence_deg to every input field.\n\n\
Examples:\n  albedo normals scan.e57 scan_normals.ply\n  albedo normals frame.bin frame.ply --k 30\n  \
albedo normals edges.las out.las --method robust --origin 10,20,1.5\n  albedo normals pump.e57 out.pcd --neighbours grid --json"
    )]
    Normals(NormalsArgs),
    /// Simulate a LiDAR scan of a scene with known materials: a cloud plus its ground truth.
    #[command(
        after_help = "Writes x y z intensity plus the truth fields label material kd_true ks_true \
nx_true ny_true nz_true incidence_true_deg range_true, and NAME.materials.json (material ids to names) \
beside the output. The same --seed gives the same file, byte for byte.\n\n\
Examples:\n  albedo simulate scene.toml scan.ply --seed 7\n  albedo simulate --preset sculpture sculpture.ply\n  \
albedo simulate --preset setup1 setup1/   (a folder: one file per material and distance)\n  \
albedo simulate --preset setup2 setup2/ --to csv\n  albedo simulate --preset sculpture --write-scene sculpture.toml sculpture.ply"
    )]
    Simulate(SimulateArgs),
    /// Fit the range attenuation Z_att from scans of one target of known reflectance at several distances.
    #[command(
        after_help = "Each file is a scan of the same target (known diffuse reflectance K) at one distance \
(the paper's setup I). Every model (table, power, polynomial, inverse-square) is fitted; the best by AIC is \
written unless --model names one.\n\nExamples:\n  albedo calibrate grey_*.ply --reflectance 0.25 -o calibration.toml\n  \
albedo simulate --preset setup1 setup1/ && albedo calibrate setup1/grey_foam_*.ply --reflectance 0.25 -o cal.toml --model table"
    )]
    Calibrate(CalibrateArgs),
    /// Fit every reflectance model to scans of a material at several angles.
    #[command(
        after_help = "The files are scans of one material at several view angles (the paper's setup II). \
Every model (lambertian, blinn-phong, gaussian, beckmann, oren-nayar) is fitted to all their points together; \
without --name each file is its own material, named after its stem.\n\nExamples:\n  \
albedo characterize alu_*.ply --name aluminium --calibration calibration.toml -o aluminium.toml\n  \
albedo characterize --merge aluminium.toml foam.toml -o materials.toml"
    )]
    Characterize(CharacterizeArgs),
}

/// Flags shared by every command that reads a cloud.
#[derive(Args, Clone, Debug)]
pub struct InputArgs {
    /// Input format, overriding the file extension (las, laz, e57, ply, pcd, kitti, nuscenes, csv).
    #[arg(long, value_parser = parse_format)]
    pub format: Option<Format>,
    /// The channel to use as intensity (default: intensity, signal, remission or reflectance).
    #[arg(long, value_name = "NAME")]
    pub intensity_field: Option<String>,
    /// Sensor origin x,y,z in the cloud's frame, overriding what the file says.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_origin, allow_hyphen_values = true)]
    pub origin: Option<[f64; 3]>,
}

impl InputArgs {
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            format: self.format,
            intensity_field: self.intensity_field.clone(),
            origin: self.origin,
        }
    }
}

#[derive(Args)]
pub struct InfoArgs {
    /// The point cloud to describe.
    pub file: std::path::PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub input: InputArgs,
}

#[derive(Args)]
pub struct ConvertArgs {
    /// The cloud to read.
    pub input_file: std::path::PathBuf,
    /// The file to write; its extension picks the format unless --to is given.
    pub output_file: std::path::PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Print a JSON summary of what was written.
    #[arg(long)]
    pub json: bool,
}

/// Flags shared by every command that writes a cloud.
#[derive(Args, Clone, Debug)]
pub struct OutputArgs {
    /// Output format, overriding the output extension.
    #[arg(long, value_parser = parse_format)]
    pub to: Option<Format>,
    /// PLY: ascii, binary or binary_big_endian. PCD: ascii, binary or binary_compressed.
    #[arg(long, value_parser = parse_encoding)]
    pub encoding: Option<Encoding>,
}

impl OutputArgs {
    pub fn write_options(&self) -> albedo::io::WriteOptions {
        albedo::io::WriteOptions {
            format: self.to,
            encoding: self.encoding,
        }
    }
}

#[derive(Args)]
pub struct NormalsArgs {
    /// The cloud to read.
    pub input_file: std::path::PathBuf,
    /// The file to write (every input field plus the geometry fields).
    pub output_file: std::path::PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// Fixed neighbourhood size. Default: PCA picks k per point in 10…400
    /// (least predicted normal variance); robust uses 200.
    #[arg(long)]
    pub k: Option<usize>,
    /// pca: PCA (adaptive k unless --k). robust: best half-neighbourhood plane refined by
    /// reweighted PCA (holds at edges and outliers). auto: pca, and robust where a
    /// neighbourhood spans an edge (slower on cluttered scans).
    #[arg(long, value_enum, default_value_t = MethodArg::Pca)]
    pub method: MethodArg,
    /// knn: nearest neighbours in space. grid: a row/column window of an organized scan, cut at depth jumps.
    #[arg(long, value_enum, default_value_t = NeighboursArg::Knn)]
    pub neighbours: NeighboursArg,
    /// Do not orient normals toward the sensor (allowed without a known origin).
    #[arg(long)]
    pub unoriented: bool,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Print a JSON summary (counts and shares) on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct SimulateArgs {
    /// SCENE.toml OUT, or just OUT with --preset (a folder for setup1 and setup2).
    #[arg(required = true, num_args = 1..=2, value_name = "SCENE.toml OUT")]
    pub paths: Vec<std::path::PathBuf>,
    /// A built-in scene: setup1, setup2 or sculpture.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,
    /// Random seed (default: the scene file's `seed`, else 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Also write the scene (for a preset, its TOML) to this file.
    #[arg(long, value_name = "PATH")]
    pub write_scene: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Print a JSON summary (points, rays, rays per second, files).
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct CalibrateArgs {
    /// Scans of the target, one per distance.
    #[arg(required = true)]
    pub files: Vec<std::path::PathBuf>,
    /// The target's diffuse reflectance K.
    #[arg(long)]
    pub reflectance: f64,
    /// Where to write calibration.toml.
    #[arg(short = 'o', long = "output", value_name = "calibration.toml")]
    pub output: std::path::PathBuf,
    /// Keep this model instead of the best by AIC: table, power, polynomial or inverse-square.
    #[arg(long)]
    pub model: Option<String>,
    /// Fixed neighbourhood size for the normals (default: adaptive).
    #[arg(long)]
    pub k: Option<usize>,
    #[command(flatten)]
    pub input: InputArgs,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct CharacterizeArgs {
    /// Scans of the material at several angles.
    pub files: Vec<std::path::PathBuf>,
    /// The material's name (all files are one material); default: one per file.
    #[arg(long)]
    pub name: Option<String>,
    /// Z_att from `albedo calibrate`.
    #[arg(long, value_name = "calibration.toml")]
    pub calibration: Option<std::path::PathBuf>,
    /// Merge these materials.toml files instead of fitting.
    #[arg(long, num_args = 1.., value_name = "FILE")]
    pub merge: Vec<std::path::PathBuf>,
    /// Where to write materials.toml.
    #[arg(short = 'o', long = "output", value_name = "materials.toml")]
    pub output: std::path::PathBuf,
    /// Huber loss with this threshold in robust σ (1.345 is usual).
    #[arg(long)]
    pub huber: Option<f64>,
    /// Fixed neighbourhood size for the normals (default: adaptive).
    #[arg(long)]
    pub k: Option<usize>,
    #[command(flatten)]
    pub input: InputArgs,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn flags_are_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn origin_parses_three_numbers_only() {
        assert_eq!(parse_origin("1,-2.5, 3").unwrap(), [1.0, -2.5, 3.0]);
        assert!(parse_origin("1,2").is_err());
        assert!(parse_origin("1,2,nan").is_err());
    }
}
