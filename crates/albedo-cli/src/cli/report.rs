//! Flags of the commands that score, compare and draw: roc, compare, render, view, demo.

use super::{parse_range, InputArgs};
use clap::Args;

#[derive(Args)]
pub struct RocArgs {
    /// A cloud with the score and truth fields.
    pub input_file: std::path::PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// The field that scores each point (higher or lower for positives: the direction is found).
    #[arg(long)]
    pub score: String,
    /// The field holding the true class ids.
    #[arg(long)]
    pub truth: String,
    /// Positive ids, comma separated.
    #[arg(long, value_name = "IDS")]
    pub positive: String,
    /// Negative ids (default: every labelled point that is not positive).
    #[arg(long, value_name = "IDS")]
    pub negative: Option<String>,
    /// Draw the ROC curve to this PNG.
    #[arg(long, value_name = "roc.png")]
    pub plot: Option<std::path::PathBuf>,
    /// Score a control beside it: `smooth` (raw intensity averaged over each point's 20
    /// nearest neighbours, the k_d map's neighbourhood) or `smooth:K` (K neighbours). Its
    /// figures print beside the score's (JSON: `control`).
    #[arg(long, value_name = "smooth[:K]", value_parser = albedo::eval::controls::parse_control)]
    pub control: Option<usize>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct CompareArgs {
    /// Clouds of the same scene in one frame (one is enough with --by).
    #[arg(required = true)]
    pub inputs: Vec<std::path::PathBuf>,
    #[command(flatten)]
    pub input: InputArgs,
    /// The field compared.
    #[arg(long, default_value = "kd")]
    pub field: String,
    /// Compare the groups of this field inside each input (flight lines: point_source_id).
    #[arg(long, value_name = "FIELD")]
    pub by: Option<String>,
    /// Break each pair down by this field of the first cloud (default: label, else segment).
    #[arg(long, value_name = "FIELD")]
    pub group: Option<String>,
    /// Largest distance between matched points (default: 3 × the median point spacing).
    #[arg(long)]
    pub radius: Option<f64>,
    /// Largest angle between matched points' normals, in degrees.
    #[arg(long, default_value_t = 10.0)]
    pub normal_angle: f64,
    /// Also compare raw intensity averaged over K neighbours (`smooth` = 20): a control with no physics.
    #[arg(long, value_name = "smooth[:K]", value_parser = albedo::eval::controls::parse_control)]
    pub control: Option<usize>,
    /// A Bland–Altman plot of the matches (difference against mean of ln field).
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<std::path::PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct RenderArgs {
    /// The cloud to draw.
    pub input_file: std::path::PathBuf,
    /// The PNG to write.
    pub output_file: std::path::PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// The field that colours the points (any field, or intensity).
    #[arg(long)]
    pub field: String,
    /// panorama, top, front or perspective.
    #[arg(long, default_value = "panorama")]
    pub view: String,
    /// jet, turbo, viridis or gray.
    #[arg(long, default_value = "jet")]
    pub colormap: String,
    /// Values at the ends of the colour bar (default: the 1st and 99th percentiles).
    #[arg(long, value_name = "LO,HI", value_parser = parse_range, allow_hyphen_values = true)]
    pub range: Option<(f64, f64)>,
    /// Width of the picture in pixels.
    #[arg(long, default_value_t = 1400)]
    pub width: u32,
    /// Title (default: file and field).
    #[arg(long)]
    pub title: Option<String>,
    /// Colour each id of the field apart, with a legend of the ids (automatic for segment,
    /// material, label, instance and classification).
    #[arg(long)]
    pub categorical: bool,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct ViewArgs {
    /// The cloud to show.
    pub input_file: std::path::PathBuf,
    /// The HTML page to write.
    pub output_file: std::path::PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// The field coloured when the page opens (any other can be chosen in it); default: kd
    /// where the cloud has it, else intensity.
    #[arg(long)]
    pub field: Option<String>,
    /// At most this many points in the page (a spatial subsample beyond).
    #[arg(long, default_value_t = 2_000_000)]
    pub max_points: usize,
    /// Title (default: file and field).
    #[arg(long)]
    pub title: Option<String>,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct DemoArgs {
    /// The report folder.
    #[arg(long, default_value = "albedo-demo")]
    pub out: std::path::PathBuf,
    /// A real scan to map (default: the E57 pump room in ../shared/data, when present).
    #[arg(long, value_name = "FILE")]
    pub real: Option<std::path::PathBuf>,
    /// Print metrics.json on stdout as well.
    #[arg(long)]
    pub json: bool,
}
