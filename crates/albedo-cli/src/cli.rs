//! Command-line flags, one definition per flag.

use albedo::io::{Encoding, Format, ReadOptions};
use clap::{Args, Parser, Subcommand};

mod report;
mod values;
pub use report::*;
pub use values::*;

#[derive(Parser)]
#[command(
    name = "albedo",
    version,
    about = "Turn a LiDAR scan into a map of what its surfaces are made of",
    long_about = "albedo removes the range and incidence-angle effects from LiDAR intensity to recover \
each surface's diffuse reflectance k_d, and segments scans by it.\n\n\
Formats: LAS/LAZ, E57, PLY, PCD, KITTI .bin, nuScenes .pcd.bin (read), CSV/XYZ.",
    after_help = "Examples:\n  albedo demo                                            the whole job on an example; open albedo-demo/index.html\n  \
albedo info scan.e57                                   what a file holds\n  \
albedo reflectance frame.bin kd.ply --self-calibrate   k_d without calibration targets\n  \
albedo view kd.ply kd.html                             look at it in 3D, in a browser\n  \
albedo render kd.ply kd.png --field kd                 a picture of it\n  \
albedo segment kd.ply seg.ply --method region          segments by k_d\n\n\
Every command has its own --help with examples (albedo reflectance --help)."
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
Examples:\n  albedo normals scan.e57 scan_normals.ply\n  albedo normals frame.bin frame.ply --k 30\n  albedo normals room.ply n.ply --fast-adaptive   the largest size from cells where surfaces are clean\n  \
albedo normals edges.las out.las --method robust --origin 10,20,1.5\n  albedo normals pump.e57 out.pcd --neighbours grid --json\n  \
albedo normals survey.laz n.laz --write-trajectory track.csv   airborne: the flight lines' reconstructed track\n  \
albedo normals survey.laz n.laz --trajectory sbet.csv          airborne: a trajectory you have (time,x,y,z[,line])\n  \
albedo normals big.laz n.laz --max-memory 1GiB                 out of core: tiles with halos, same normals"
    )]
    Normals(NormalsArgs),
    /// Simulate a LiDAR scan of a scene with known materials: a cloud plus its ground truth.
    #[command(
        after_help = "Writes x y z intensity plus the truth fields label material kd_true ks_true \
nx_true ny_true nz_true incidence_true_deg range_true, and NAME.materials.json (material ids to names) \
beside the output, with the truth in albedo's own formats: NAME.true_calibration.toml (the receiver's Z_att) \
and NAME.true_materials.toml (every material, exact) for `reflectance --calibration ... --materials ...` \
(in a preset's folder: true_calibration.toml, true_materials.toml). The same --seed gives the same file, \
byte for byte.\n\n\
Examples:\n  albedo simulate scene.toml scan.ply --seed 7\n  albedo simulate --preset sculpture sculpture.ply\n  \
albedo simulate --preset two-positions tp/ && albedo reflectance tp/station1.ply kd1.ply \\\n      \
--calibration tp/true_calibration.toml --materials tp/true_materials.toml   (the true calibration)\n  \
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
    /// The k_d map: per-point diffuse reflectance (and k_s where the angles allow), eq. 1 inverted.
    #[command(
        after_help = "Runs the geometry stage when the input has no range/incidence_deg, then adds kd kd_stderr ks \
(and the geometry fields) to every input field. k_d is fitted by weighted least squares over each point's \
neighbours, weighted by distance and intensity similarity; k_s only where the neighbours span enough incidence \
angles (NaN elsewhere). Points above --grazing-limit enter no fit: each takes the fit of the mapped points close around it (a curved object's limb, a floor's edge), and gets NaN where none lie close (deeper into a grazing floor). With --materials, each point is inverted under the \
material whose curve fits it best.\n\n\
Several inputs (--out-dir): with --self-calibrate one Z(r) and one g(θ) are fitted to all of them, with a gain \
per input; patches of different inputs on the same surface (within three times the point spacing, normals \
within 10°) share one reflectance, which is what tells range from angle (one scan alone sees a plane with \
cos θ = d/r). The inputs must share a frame. Inputs that share no surface are calibrated one by one, with a \
warning. Unless --model is given they are mapped with --model auto: the two stations see each surface at \
other angles, and a glossy or very rough one agrees between them only under its own curve.\n\nLAS/LAZ tiles of one survey (x/y bounds that meet without overlapping) are read as one cloud: each \
point's neighbours are sought across the tiles' edges (halos from the neighbouring files), so no seam shows; \
each file is written whole, in its order (--no-halos maps each alone).\n\nExamples:\n  albedo reflectance scan.e57 scan_kd.ply\n  \
albedo reflectance scan.ply kd.ply --calibration calibration.toml --model blinn-phong --shape 20\n  \
albedo reflectance scan.ply kd.ply --calibration calibration.toml --materials materials.toml --json\n  \
albedo reflectance station1.ply station2.ply --self-calibrate --out-dir kd/   two positions, one calibration (--model auto)\n  \
albedo reflectance station1.ply station2.ply --self-calibrate --out-dir kd/ --model blinn-phong   one model everywhere\n  \
albedo reflectance strip_*.laz --self-calibrate --out-dir kd/ --origins \"0,0,1.6;4,-4,1.6\"\n  \
albedo reflectance survey.las kd.las --self-calibrate --by point_source_id   flight lines, a gain each\n  \
albedo reflectance big.laz kd.laz --calibration cal.toml --max-memory 1GiB   out of core, same k_d\n  \
albedo reflectance tiles/*.laz --out-dir kd/ --calibration cal.toml   tiles of one survey, no seams\n  \
albedo reflectance frame.bin kd.ply --jet --self-calibrate     the jet normals also on a spinning frame (off there by default)\n  \
albedo reflectance frame.pcd kd.ply --self-calibrate --range-smoothness 1e-4   where one frame cannot choose Z's shape"
    )]
    Reflectance(ReflectanceArgs),
    /// Segment by k_d: an interval, region growing over the neighbour graph, or material labels.
    #[command(
        after_help = "threshold: segment = 1 where lo <= kd <= hi (or the interval trained on a labelled file).\n\
region: neighbours join when their kd differs by less than a tolerance (default: 4x the scan's own kd noise); \
segment = region id (largest first, -1 none); then touching regions merge while one fitted reflectance model \
(k_d, k_s, lobe) explains their union as well as each part (where the input has incidence_deg; --no-merge: \
the grown regions).\nmaterials: labels each segment (grown first if the input has none) \
with the nearest material of a materials.toml by its whole intensity-angle curve, or unknown (-1) beyond \
--max-distance: fields material, material_distance and, with --match NAME, match_NAME (how much better NAME fits than the next best material, -1..1).\n\n\
Examples:\n  albedo segment kd.ply seg.ply --method region --segments segments.csv\n  \
albedo segment scan_kd.e57 seg.ply --method region --neighbours grid   (an organized scan)\n  \
albedo segment kd.ply seg.ply --method threshold --lo 0.35 --hi 0.45\n  \
albedo segment big_kd.laz seg.laz --method region --max-memory 1GiB   (out of core, same segments)\n  \
albedo segment kd.ply seg.ply --method threshold --train labelled.ply --truth label --positive 3\n  \
albedo segment seg.ply mat.ply --method materials --materials materials.toml --calibration calibration.toml --match bronze\n  \
albedo segment kd.ply seg.ply --method region --segments models.json --truth label --positive 3\n  \
albedo segment kd.ply seg.ply --method region --no-merge   (the grown regions only)"
    )]
    Segment(SegmentArgs),
    /// ROC curve, AUC and TP/FP/TN/FN of a score field against a truth field.
    #[command(
        after_help = "Reports accuracy, sensitivity, specificity, precision, F1 and IoU at the best threshold by \
Youden's J and at the paper's rule (the mean score of the positive set). Without --negative every labelled point \
that is not positive is negative. JSON keys: auc threshold accuracy sensitivity specificity precision f1 iou tp fp \
tn fn positives negatives, and paper_rule with the same keys.\n\nExamples:\n  \
albedo roc seg.ply --score kd --truth label --positive 3 --plot roc.png\n  \
albedo roc frame.ply --score kd --truth label --positive 48 --negative 40 --json\n  \
albedo roc kd.ply --score kd --truth label --positive 60 --negative 40 --control smooth:20"
    )]
    Roc(RocArgs),
    /// Do scans of the same surfaces agree? k_d (or any field) against raw intensity, matched point to point.
    #[command(
        after_help = "Matches each point of the first cloud to the nearest point of the second within --radius \
(default: three times the second's median point spacing) whose normal is within 10° (when both have normals), \
and reports the median and 90th percentile of |ln v_A − ln v_B| for the field and for raw intensity, per pair \
of inputs (or of --by groups inside each input), and per label or segment of the first. If k_d is a property \
of the surface, it agrees between scans where raw intensity does not. The clouds must share a frame.\n\n\
JSON keys: field, control, pairs[] with a, b, matched, radius, normals_checked, field, intensity, control, \
group_field, groups[] (group, field, intensity); each agreement has pairs, median_abs_log_diff, \
p90_abs_log_diff, median_log_diff, iqr_log, median_over_iqr.\n\n\
Examples:\n  albedo compare scan1_kd.ply scan2_kd.ply\n  \
albedo compare strips_kd.laz --by point_source_id --json\n  \
albedo compare a.ply b.ply --field kd --radius 0.05 --control smooth:20 --plot agreement.png"
    )]
    Compare(CompareArgs),
    /// Draw the cloud coloured by any field, with a colour bar and a title (PNG).
    #[command(
        after_help = "Views: panorama (the scan's azimuth and elevation, or its grid), top, front, perspective. \
jet maps the low end (kd = 0 with --range 0,1) to blue and the high end to red, as the paper's maps.\n\n\
Examples:\n  albedo render kd.ply kd.png --field kd --range 0,1\n  \
albedo render frame.ply top.png --field intensity --view top --colormap viridis"
    )]
    Render(RenderArgs),
    /// An interactive 3D view in the browser: one self-contained HTML page (WebGL, three.js).
    #[command(
        after_help = "Writes one HTML file that needs nothing from the network: open it in any browser. \
Orbit with the left button, pan with the right (or shift), zoom with the wheel; choose the colouring field \
among all the cloud's fields (values on the turbo map over their 2nd–98th percentiles with a colour bar; \
ids such as segment, material, label in distinct colours with a legend; grey: no value); click a point to \
see all its fields. Clouds larger than --max-points are thinned by a spatial subsample (one point per \
cell of the coarsest grid that fits). The page embeds three.js (MIT licence, shown in the page).\n\n\
Examples:\n  albedo view kd.ply kd.html\n  albedo view seg.ply seg.html --field segment\n  \
albedo view survey.laz survey.html --field intensity --max-points 500000"
    )]
    View(ViewArgs),
    /// The whole job on an embedded example: simulate, calibrate, characterize, k_d map, segment, ROC, report.
    #[command(
        after_help = "Writes DIR/index.html with the figures (the paper's Fig. 4-12), metrics.json and the clouds. \
When ../shared/data is present (or --real names a scan) it also maps k_d on a real scan.\n\n\
Examples:\n  albedo demo\n  albedo demo --out report --real scan.e57"
    )]
    Demo(DemoArgs),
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
    /// Refuse malformed files that can still be read (for example a LAS header that counts
    /// more points than the file holds) instead of reading what is there with a note.
    #[arg(long)]
    pub strict: bool,
    /// The sensor's trajectory as CSV with a header: time,x,y,z and optionally line (matched
    /// against point_source_id), in the cloud's frame and gps_time base (a converted SBET, or
    /// what --write-trajectory wrote). Each point's ray starts at the position at its
    /// gps_time, interpolated linearly.
    #[arg(long, value_name = "FILE.csv", conflicts_with = "origin")]
    pub trajectory: Option<std::path::PathBuf>,
}

impl InputArgs {
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            format: self.format,
            intensity_field: self.intensity_field.clone(),
            origin: self.origin,
            strict: self.strict,
            trajectory: self.trajectory.clone(),
            write_trajectory: None,
        }
    }
}

/// Keeping what the geometry stage reconstructs.
#[derive(Args)]
pub struct TrajectoryOut {
    /// Where the file stores no sensor position (airborne LAS): write the flight lines'
    /// reconstructed trajectory as CSV (time,x,y,z,line; 0.02 s samples), for reuse with
    /// --trajectory or a look in any tool.
    #[arg(long, value_name = "FILE.csv")]
    pub write_trajectory: Option<std::path::PathBuf>,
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
    #[command(flatten)]
    pub trajectory: TrajectoryOut,
    /// Fixed neighbourhood size. Default: PCA picks k per point in 10…400 (least
    /// predicted normal error: variance, plus a bent surface's bias); robust 200.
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
    /// Adaptive PCA, with the largest size (400) taken from cells of points where the surface is clean, and the exact rule on exact neighbours elsewhere: 1.6× faster on a 1M-point room scan (less where edges and clutter abound), the accuracy of --no-jet (PCA plane normals; see the README)
    #[arg(long, conflicts_with_all = ["k", "method", "neighbours", "jet"])]
    pub fast_adaptive: bool,
    /// Take the normal at the point also with a fixed --k (tried at every point) and on a
    /// spinning scanner's frame. By default, with the adaptive size and not on spinning
    /// frames (a ring field, KITTI .bin), where the surface bends more than its noise the
    /// normal comes from a quadric fitted to the same neighbours at the point itself (a jet),
    /// not from the PCA plane through their mean, which near a curved surface's limb leans
    /// towards the scanner (a 0.6 m column at 60–70°: incidence 3–12° low). See the README.
    #[arg(long, conflicts_with = "no_jet")]
    pub jet: bool,
    /// The PCA plane's normal everywhere (no jet), as albedo's normals were before the jet became the default.
    #[arg(long)]
    pub no_jet: bool,
    /// Do not orient normals toward the sensor (allowed without a known origin).
    #[arg(long)]
    pub unoriented: bool,
    /// Work out of core within SIZE (1GiB, 512MiB, 4G): x/y tiles with halos, the
    /// input read chunk by chunk in each pass (LAS/LAZ), the output (LAS/LAZ) written
    /// chunk by chunk; the same normals as in memory. Default: in memory, unless a
    /// LAS/LAZ input would not fit in half the available memory.
    #[arg(long, value_name = "SIZE", value_parser = albedo::pipeline::tiles::parse_size)]
    pub max_memory: Option<u64>,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Print a JSON summary (counts and shares) on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct SimulateArgs {
    /// SCENE.toml OUT, or just OUT with --preset (a folder for setup1, setup2 and setup2-outdoor).
    #[arg(required = true, num_args = 1..=2, value_name = "SCENE.toml OUT")]
    pub paths: Vec<std::path::PathBuf>,
    /// A built-in scene: setup1, setup2, setup2-outdoor (vegetation, grass, bronze at six angles),
    /// sculpture, or two-positions (one street corner from two stations, for compare and the
    /// joint self-calibration).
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

#[derive(Args)]
pub struct ReflectanceArgs {
    /// IN OUT: the cloud to read and the file to write (every input field plus kd kd_stderr
    /// ks). With --out-dir: every path is an input.
    #[arg(required = true, num_args = 1.., value_name = "IN [IN...] OUT")]
    pub paths: Vec<std::path::PathBuf>,
    /// Several inputs of one survey (scans from several positions, strips, tiles): each is
    /// written to DIR/<input stem>.<ext> (the input's format unless --to); with
    /// --self-calibrate they are calibrated together into DIR/calibration.toml.
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<std::path::PathBuf>,
    /// With --out-dir, for LAS/LAZ tiles of one survey (x/y bounds that meet without
    /// overlapping): map each file alone. By default such tiles are read as one cloud, in
    /// spatial tiles whose halos reach into the neighbouring files, so that no seam shows at
    /// their edges.
    #[arg(long, requires = "out_dir")]
    pub no_halos: bool,
    /// With --out-dir: one sensor origin per input, in order, separated by ';'
    /// ("0,0,1.6;4,-4,1.6"), overriding what the files say.
    #[arg(long, value_name = "X,Y,Z;...", value_delimiter = ';', value_parser = parse_origin,
          allow_hyphen_values = true, requires = "out_dir")]
    pub origins: Vec<[f64; 3]>,
    /// Treat each value of this field as a scan of its own (`--by point_source_id`: the flight
    /// lines of an airborne file): with --self-calibrate each gets its own gain in one joint
    /// calibration ([scans] names it `<stem>:point_source_id=54`), and each group's k_d comes
    /// from its own points only. The output keeps every point, in order.
    #[arg(long, value_name = "FIELD")]
    pub by: Option<String>,
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub trajectory: TrajectoryOut,
    /// Z_att from `albedo calibrate` (without it Z_att = 1 and k_d is relative).
    #[arg(long, value_name = "calibration.toml")]
    pub calibration: Option<std::path::PathBuf>,
    /// Known materials from `albedo characterize`: each point is inverted under the best-matching one.
    #[arg(long, value_name = "materials.toml")]
    pub materials: Option<std::path::PathBuf>,
    /// With --materials: invert each point under the material this field names (ids in the
    /// order of the file's best entries, as `albedo segment --method materials` writes
    /// `material`; -1 or missing: chosen per point), fitting only neighbours of the same material.
    #[arg(long, value_name = "FIELD", requires = "materials")]
    pub material_field: Option<String>,
    /// Neighbours in each point's weighted fit.
    #[arg(long, default_value_t = 20)]
    pub k: usize,
    /// Fixed neighbourhood size for the normals, when they are computed. Default: adaptive
    /// (k in 10…400 per point; the accurate choice, about 160k points/s for the whole stage on
    /// 2 cores). `--k-normals 16`: about 600k points/s, normals noisier on smooth, far surfaces.
    #[arg(long, value_name = "K")]
    pub k_normals: Option<usize>,
    /// When the normals are computed: the normal at the point also with --k-normals and on
    /// spinning frames, as `albedo normals --jet` (by default: with the adaptive size, not on
    /// spinning frames; see there).
    #[arg(long, conflicts_with = "no_jet")]
    pub jet: bool,
    /// When the normals are computed: the PCA plane's normal everywhere (`albedo normals --no-jet`).
    #[arg(long)]
    pub no_jet: bool,
    /// The model fitted without --materials: lambertian, blinn-phong, gaussian, beckmann,
    /// oren-nayar, or auto: the scene's own curves, with no library (the default map grown into
    /// segments, each shiny or rough segment seen over 20° or more fitted with its own curve,
    /// then every point inverted under its segment's, the curves drawn in OUT_auto_curves.png or
    /// DIR/auto_curves.png; with --self-calibrate it replaces g(θ) where
    /// a surface falls unlike the scene; about twice the k_d stage's time; experimental).
    /// Default: blinn-phong; auto where several inputs are self-calibrated together
    /// (--out-dir, not --by): two stations see each surface at other angles, and a glossy or
    /// very rough surface agrees between them only under its own curve. Over several inputs the
    /// curves are found over all of them pooled (a surface two stations see is one segment; one
    /// that no single input sees over 20° gets its own curve only for a lobe of 0.3 k_d or more).
    #[arg(long, conflicts_with = "materials")]
    pub model: Option<String>,
    /// The model's shape parameter (n, m, B or sigma); default: from --materials, else n = 20, m = B = 0.2, sigma = 0.3.
    #[arg(long)]
    pub shape: Option<f64>,
    /// Points above this incidence angle (degrees) enter no fit; each takes the fit of the mapped points close around it, or NaN where none lie close.
    #[arg(long, default_value_t = 80.0)]
    pub grazing_limit: f64,
    /// Estimate Z_att(r) and g(θ) from the scan itself (no targets; experimental, see the
    /// README) and write them to --write-calibration for reuse with --calibration.
    #[arg(long, conflicts_with = "calibration")]
    pub self_calibrate: bool,
    /// With --self-calibrate: fit a gain per ring also where the rings were recovered from the
    /// point order (KITTI `.bin`); clouds with a `ring` field get ring gains by default.
    #[arg(long, requires = "self_calibrate")]
    pub per_ring: bool,
    /// With --self-calibrate: no ring gains, even where the cloud has a `ring` field.
    #[arg(long, requires = "self_calibrate", conflicts_with = "per_ring")]
    pub no_per_ring: bool,
    /// With --self-calibrate: where to write the fitted calibration (default:
    /// OUT_calibration.toml; with --out-dir, DIR/calibration.toml).
    #[arg(long, value_name = "FILE", requires = "self_calibrate")]
    pub write_calibration: Option<std::path::PathBuf>,
    /// With --self-calibrate: Z_att's roughness penalty (1e-7 rough … 1e-4 smooth) instead of
    /// the cross-validated choice. Where one frame cannot choose (a warning says so, and by how
    /// much the two ends differ), this is the choice a user makes.
    #[arg(long, value_name = "LAMBDA", requires = "self_calibrate", value_parser = positive_f64)]
    pub range_smoothness: Option<f64>,
    /// Weight neighbours by distance only.
    #[arg(long)]
    pub no_bilateral: bool,
    /// Work out of core within SIZE (1GiB, 512MiB, 4G): x/y tiles with halos, LAS/LAZ read
    /// and written chunk by chunk, the same k_d as in memory (the noise scale from every
    /// tile's sample). With --calibration, none, or --self-calibrate (one solve over every
    /// tile's surface patches: close to the in-memory response, not identical). Not --materials.
    /// Default: in memory, unless a LAS/LAZ input would not fit in half the available memory.
    #[arg(long, value_name = "SIZE", value_parser = albedo::pipeline::tiles::parse_size)]
    pub max_memory: Option<u64>,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SegmentMethodArg {
    Threshold,
    Region,
    Materials,
}

#[derive(Args)]
pub struct SegmentArgs {
    /// A cloud with kd (from `albedo reflectance`).
    pub input_file: std::path::PathBuf,
    /// The file to write (every input field plus segment, and material for --method materials).
    pub output_file: std::path::PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    #[arg(long, value_enum)]
    pub method: SegmentMethodArg,
    /// threshold: the interval's low end.
    #[arg(long, allow_hyphen_values = true)]
    pub lo: Option<f64>,
    /// threshold: the interval's high end.
    #[arg(long, allow_hyphen_values = true)]
    pub hi: Option<f64>,
    /// threshold: choose the interval on this labelled cloud (with kd) instead.
    #[arg(long, value_name = "FILE")]
    pub train: Option<std::path::PathBuf>,
    /// threshold --train: the truth field. region/materials: with --positive, report the best
    /// single segment's IoU with the points of those ids in this field.
    #[arg(long, value_name = "FIELD")]
    pub truth: Option<String>,
    /// threshold --train, and region/materials with --truth: the positive ids, comma separated.
    #[arg(long, value_name = "IDS")]
    pub positive: Option<String>,
    /// region: the largest relative kd difference across an edge (default: from the kd noise).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// region: neighbours must also have normals within this angle (degrees).
    #[arg(long, value_name = "DEG")]
    pub normal_angle: Option<f64>,
    /// region: smaller regions are dissolved into their neighbours.
    #[arg(long, default_value_t = 50)]
    pub min_size: usize,
    /// region: neighbours per point in the graph (at most 16).
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    /// region: the graph. knn: the k nearest (any cloud). grid: an organized scan's eight row ×
    /// column neighbours, cut where the gap exceeds 5 % of the range (E57/PTX/PCD grids, Ouster;
    /// no neighbour search: the graph costs one pass, ~15× less than the k nearest)
    #[arg(long, value_enum, default_value_t = NeighboursArg::Knn)]
    pub neighbours: NeighboursArg,
    /// region/materials: write the segment table here (.csv or .json).
    #[arg(long, value_name = "FILE")]
    pub segments: Option<std::path::PathBuf>,
    /// materials: the known materials.
    #[arg(long, value_name = "materials.toml")]
    pub materials: Option<std::path::PathBuf>,
    /// materials: Z_att (as for `albedo reflectance`).
    #[arg(long, value_name = "calibration.toml")]
    pub calibration: Option<std::path::PathBuf>,
    /// materials: a segment misfitting every material by more than this (relative RMS) is unknown.
    #[arg(long, default_value_t = 0.25)]
    pub max_distance: f64,
    /// Do not merge: materials: touching segments that one material explains as well;
    /// region: touching regions that one fitted reflectance model explains as well (the default
    /// where the input has incidence_deg).
    #[arg(long)]
    pub no_merge: bool,
    /// region: merge touching regions while one fitted reflectance model (k_d, k_s and the lobe's
    /// shape, Blinn-Phong, over the k_d map's I/Z and θ) explains their union as well as a model
    /// each (BIC) or misses neither part by more than 3 % beyond its own. The default where the
    /// input has incidence_deg (the k_d map's fields); this flag refuses an input without it.
    /// --segments then gives each segment's model and standard errors.
    #[arg(long, conflicts_with = "no_merge")]
    pub merge_by_model: bool,

    /// region, materials: points above this incidence (degrees), whose kd `albedo reflectance` took from their neighbours, grow no segment and join their neighbours' (within three graph hops); materials: nor are they compared. Give the limit the map was made with (a warning says when many points lie past it).
    #[arg(long, default_value_t = 80.0)]
    pub grazing_limit: f64,
    /// materials: add a field match_NAME = (d_next − d_NAME) / (d_next + d_NAME), the segment's margin
    /// for NAME over the next best material (positive where NAME fits best; a score for `albedo roc`).
    #[arg(long = "match", value_name = "NAME")]
    pub r#match: Vec<String>,
    /// Work out of core within this memory (e.g. 1GiB, 512MiB, 4G; LAS/LAZ out): region growing
    /// holds each point's neighbours and k_d (~68 bytes a point at k = 10) and finds the neighbours
    /// in tiles with halos: the same segments as in memory (--merge-by-model too). region and threshold only.
    /// Default: in memory, unless a LAS/LAZ input would not fit in half the available memory.
    #[arg(long, value_name = "SIZE", value_parser = albedo::pipeline::tiles::parse_size)]
    pub max_memory: Option<u64>,
    #[command(flatten)]
    pub output: OutputArgs,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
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
