//! The simulate job: scans of a scene (a file or a preset) with their
//! ground truth and a sidecar naming the materials.

use super::{write_cloud, write_text, Log};
use crate::error::{Error, Result};
use crate::io::{Format, WriteOptions};
use crate::reflectance::materials::{MaterialEntry, MaterialsFile};
use crate::simulate::presets::{preset, PresetScan, PRESETS};
use crate::simulate::{scan, LoadedScene, SceneFile};
use serde::Serialize;
use serde_json::json;
use std::path::{Path, PathBuf};

/// What to simulate.
#[derive(Clone, Debug)]
pub enum SceneSource {
    /// A scene file (TOML).
    File(PathBuf),
    /// A built-in scene by name.
    Preset(String),
}

#[derive(Clone, Debug)]
pub struct SimulateJob {
    pub scene: SceneSource,
    /// A file, or a folder for presets of several scans.
    pub output: PathBuf,
    pub seed: Option<u64>,
    /// Also write the scene (for a preset, its TOML) here.
    pub write_scene: Option<PathBuf>,
    pub write: WriteOptions,
}

#[derive(Debug, Serialize)]
pub struct SimulateReport {
    pub files: Vec<String>,
    pub points: usize,
    pub rays: usize,
    pub seconds: f64,
    pub rays_per_second: f64,
}

pub fn run(job: &SimulateJob, log: &mut Log) -> Result<SimulateReport> {
    let (scans, folder, base) = scans_of(job)?;
    // Check every scene before writing anything.
    let loaded: Vec<(String, LoadedScene)> = scans
        .iter()
        .map(|p| p.scene.load_from(&base).map(|l| (p.name.clone(), l)))
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| Error::Usage(format!("{}: {e}", source_name(job).display())))?;
    if let Some(path) = &job.write_scene {
        let text: String = scans
            .iter()
            .map(|s| s.scene.to_toml())
            .collect::<Vec<_>>()
            .join("\n# ---- next scan ----\n");
        write_text(path, &text)?;
    }
    let ext = job.write.format.map_or("ply", |f| match f {
        Format::Kitti => "bin",
        other => other.name(),
    });
    if folder {
        std::fs::create_dir_all(&job.output).map_err(|e| Error::io(&job.output, e))?;
    }
    let (mut files, mut points, mut rays) = (Vec::new(), 0usize, 0usize);
    let t0 = std::time::Instant::now();
    for (name, l) in &loaded {
        let seed = job.seed.or(l.seed).unwrap_or(1);
        let sim = scan(&l.scene, &l.scanner, &l.receiver, seed);
        rays += l.scanner.ray_count();
        points += sim.cloud.len();
        let path: PathBuf = if folder {
            job.output.join(format!("{name}.{ext}"))
        } else {
            job.output.clone()
        };
        write_cloud(&path, &sim.cloud, &job.write, log)?;
        if !folder {
            write_sidecar(&sidecar_path(&path), l, seed)?;
            write_truth(&path.with_file_name(format!("{}.", stem_of(&path))), l)?;
        }
        files.push(path.display().to_string());
    }
    if let (true, Some((_, l))) = (folder, loaded.first()) {
        let seed = job.seed.or(l.seed).unwrap_or(1);
        write_sidecar(&job.output.join("materials.json"), l, seed)?;
        write_truth(&job.output.join(""), l)?;
    }
    let seconds = t0.elapsed().as_secs_f64();
    Ok(SimulateReport {
        files,
        points,
        rays,
        seconds,
        rays_per_second: rays as f64 / seconds.max(1e-9),
    })
}

fn source_name(job: &SimulateJob) -> &Path {
    match &job.scene {
        SceneSource::File(p) => p,
        SceneSource::Preset(_) => &job.output,
    }
}

/// The scans, whether they go to a folder, and the folder scene files'
/// relative paths start from.
fn scans_of(job: &SimulateJob) -> Result<(Vec<PresetScan>, bool, PathBuf)> {
    match &job.scene {
        SceneSource::Preset(name) => {
            let Some(scans) = preset(name) else {
                return Err(Error::Usage(format!(
                    "unknown preset '{name}' (presets: {})",
                    PRESETS.join(", ")
                )));
            };
            let folder = scans.len() > 1;
            Ok((scans, folder, PathBuf::from(".")))
        }
        SceneSource::File(scene) => {
            let text = std::fs::read_to_string(scene).map_err(|e| Error::io(scene, e))?;
            let file = SceneFile::parse(&text)
                .map_err(|e| Error::Usage(format!("{}: {e}", scene.display())))?;
            let name = job
                .output
                .file_stem()
                .map_or("scan".into(), |s| s.to_string_lossy().into_owned());
            let base = scene.parent().map(Path::to_path_buf).unwrap_or_default();
            Ok((vec![PresetScan { name, scene: file }], false, base))
        }
    }
}

/// `scan.ply` → `scan.materials.json`.
fn sidecar_path(out: &Path) -> PathBuf {
    out.with_file_name(format!("{}.materials.json", stem_of(out)))
}

fn stem_of(out: &Path) -> String {
    let stem = out
        .file_stem()
        .map_or("scan".into(), |s| s.to_string_lossy().into_owned());
    stem.strip_suffix(".pcd").unwrap_or(&stem).to_string()
}

/// The scan's truth in albedo's own formats, for `albedo reflectance
/// --calibration … --materials …`: the receiver's Z_att as
/// `true_calibration.toml` and the scene's materials, exact, as
/// `true_materials.toml` — beside a file as `STEM.true_*.toml`, in a
/// preset's folder as they are. `prefix` is the path the names follow
/// (`dir/STEM.` or `dir/`).
fn write_truth(prefix: &Path, l: &LoadedScene) -> Result<()> {
    let name = |what: &str| PathBuf::from(format!("{}true_{what}.toml", prefix.display()));
    // Only [attenuation]: what a hand-written calibration.toml holds.
    #[derive(Serialize)]
    struct TrueCalibration<'a> {
        attenuation: &'a crate::reflectance::Attenuation,
    }
    let calibration = TrueCalibration {
        attenuation: &l.receiver.attenuation,
    };
    let text = toml::to_string(&calibration).unwrap_or_default();
    write_text(
        &name("calibration"),
        &format!("# The simulated receiver's Z_att (albedo simulate)\n{text}"),
    )?;
    let materials = MaterialsFile {
        materials: l
            .scene
            .materials
            .iter()
            .map(|m| MaterialEntry::exact(&m.name, m.model, &m.params))
            .collect(),
    };
    write_text(&name("materials"), &materials.to_toml())
}

/// The table of material ids (the `material` field) with names, models,
/// parameters and sources.
fn write_sidecar(path: &Path, l: &LoadedScene, seed: u64) -> Result<()> {
    let materials: Vec<serde_json::Value> = l
        .scene
        .materials
        .iter()
        .enumerate()
        .map(|(id, m)| {
            let params: serde_json::Map<String, serde_json::Value> = m
                .model
                .parameter_names()
                .iter()
                .zip(&m.params)
                .map(|(k, v)| (k.to_string(), json!(v)))
                .collect();
            json!({
                "id": id,
                "name": m.name,
                "model": m.model.name(),
                "parameters": params,
                "roughness_deg": m.roughness_deg,
                "source": l.sources.get(id).cloned().flatten(),
            })
        })
        .collect();
    let v = json!({ "seed": seed, "materials": materials });
    let text = serde_json::to_string_pretty(&v).unwrap_or_default() + "\n";
    write_text(path, &text)
}
