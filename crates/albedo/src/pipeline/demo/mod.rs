//! The demo: the whole job on an embedded example, as the paper runs it:
//! calibrate Z_att on targets at several distances (setup I, Fig. 4),
//! characterize every material at several angles (setup II, Fig. 5–9), map
//! k_d over an outdoor sculpture scene (Fig. 10–12), segment it, label the
//! segments against the material signatures and evaluate with ROC. Then the
//! same k_d map for a real scan, and self-calibrated spinning frames, when
//! they are at hand.

mod scans;
mod sculpture;
mod setup;

pub use setup::SCULPTURE_MATERIAL;

use super::{write_text, Log};
use crate::error::{Error, Result};
use crate::io::WriteOptions;
use crate::render::image::{render_png, RenderOptions};
use crate::render::report::{index_html, Figure};
use crate::simulate::presets::{preset, PresetScan};
use crate::simulate::scene_file::ScannerSpec;
use crate::PointCloud;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The incidence limit of the k_d maps.
const GRAZING_DEG: f64 = 80.0;

#[derive(Clone, Debug)]
pub struct DemoJob {
    /// The report folder.
    pub out: PathBuf,
    /// A real scan to map (None: the E57 pump room of the shared data, when present).
    pub real: Option<PathBuf>,
    /// Folders to look for the shared scans in, in order (see [`shared_roots`]).
    pub shared_roots: Vec<PathBuf>,
}

pub struct DemoReport {
    /// metrics.json's content.
    pub metrics: Value,
    pub figures: Vec<Figure>,
    pub seconds: f64,
}

/// What the steps add to: the report folder, its figures and metrics.
struct Report<'a> {
    dir: &'a Path,
    shared_roots: &'a [PathBuf],
    figures: Vec<Figure>,
    metrics: serde_json::Map<String, Value>,
    /// Interactive pages (file, caption) embedded in the report.
    views: Vec<Figure>,
}

impl Report<'_> {
    fn figure(&mut self, file: &str, caption: &str) {
        self.figures.push(Figure {
            file: file.into(),
            caption: caption.into(),
        });
    }

    /// Renders a picture into the report folder and adds it as a figure.
    fn picture(
        &mut self,
        (file, caption): (&str, &str),
        cloud: &PointCloud,
        values: &[f64],
        options: RenderOptions,
    ) -> Result<()> {
        render_png(&self.dir.join(file), cloud, values, &options)?;
        self.figure(file, caption);
        Ok(())
    }

    fn metric(&mut self, key: &str, value: Value) {
        self.metrics.insert(key.into(), value);
    }
}

pub fn run(job: &DemoJob, log: &mut Log) -> Result<DemoReport> {
    let start = Instant::now();
    let dir = job.out.as_path();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut report = Report {
        dir,
        shared_roots: &job.shared_roots,
        figures: Vec::new(),
        metrics: serde_json::Map::new(),
        views: Vec::new(),
    };
    let Some(sculpture) = preset("sculpture").and_then(|mut v| v.pop()) else {
        return Err(Error::Usage("the sculpture preset is missing".into()));
    };
    let sensor = sculpture.scene.scanner.clone();
    let calibration = setup::calibrate_attenuation(&mut report, &sensor, log)?;
    let materials = setup::characterize_materials(&mut report, &sensor, log)?;
    sculpture::map_and_evaluate(&mut report, &sculpture, &calibration, &materials, log)?;
    let real = job
        .real
        .clone()
        .or_else(|| shared_file(&job.shared_roots, REAL_SCAN));
    match real {
        Some(path) => scans::kd_of_real_scan(&mut report, &path, log)?,
        None => log.info("no real scan at hand (../shared/data not found, no --real): the real-scan part is skipped"),
    }
    scans::self_calibrated_frames(&mut report, log)?;
    log.step("report");
    let seconds = start.elapsed().as_secs_f64();
    report.metric("seconds", super::json_number(seconds));
    let metrics = Value::Object(report.metrics);
    let text = serde_json::to_string_pretty(&metrics).unwrap_or_default() + "\n";
    write_text(&dir.join("metrics.json"), &text)?;
    let html = index_html(&metrics, &report.figures, &report.views, materials.entries);
    write_text(&dir.join("index.html"), &html)?;
    Ok(DemoReport {
        metrics,
        figures: report.figures,
        seconds,
    })
}

/// Simulates each scan of a series with `receiver`'s sensor into `dir`.
fn simulate_series(
    scans: Vec<PresetScan>,
    receiver: &ScannerSpec,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for mut s in scans {
        s.scene.scanner = s.scene.scanner.with_receiver_of(receiver);
        let loaded = s
            .scene
            .load()
            .map_err(|e| Error::Usage(format!("preset {}: {e}", s.name)))?;
        let sim = crate::simulate::scan(&loaded.scene, &loaded.scanner, &loaded.receiver, 1);
        let path = dir.join(format!("{}.ply", s.name));
        crate::io::write(&path, &sim.cloud, &WriteOptions::default())?;
        out.push(path);
    }
    Ok(out)
}

/// A field's values as f64 (NaN where the cloud lacks it).
fn values(cloud: &PointCloud, name: &str) -> Vec<f64> {
    cloud
        .field(name)
        .map(|f| f.data.to_f64_vec())
        .unwrap_or_else(|| vec![f64::NAN; cloud.len()])
}

/// The intensity channel as f64 (`missing` when the cloud has none).
fn intensity_of(cloud: &PointCloud, missing: impl FnOnce(usize) -> Vec<f64>) -> Vec<f64> {
    cloud.intensity.as_ref().map_or_else(
        || missing(cloud.len()),
        |i| i.values.iter().map(|v| *v as f64).collect(),
    )
}

/// The `q` quantile of the finite values (rounded to the nearest rank).
fn percentile(v: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v.get(((v.len() - 1) as f64 * q).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

/// The real scan of the shared data the demo maps by default.
const REAL_SCAN: &str = "e57_pumpA/pumpAVisualReferenceImage.e57";

/// Where the shared scans usually are: `ALBEDO_SHARED_DATA`, then
/// `../shared/data` beside the working directory.
pub fn shared_roots() -> Vec<PathBuf> {
    let mut roots: Vec<PathBuf> = std::env::var_os("ALBEDO_SHARED_DATA")
        .map(PathBuf::from)
        .into_iter()
        .collect();
    roots.push(PathBuf::from("../shared/data"));
    roots
}

/// A file of the shared data, from the first root that has it.
fn shared_file(roots: &[PathBuf], rel: &str) -> Option<PathBuf> {
    roots.iter().map(|r| r.join(rel)).find(|p| p.is_file())
}
