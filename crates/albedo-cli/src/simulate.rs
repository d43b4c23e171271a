//! `albedo simulate`: scans of a scene with a known truth.

use crate::cli::SimulateArgs;
use crate::output::{print_stdout, warn};
use albedo::io::{atomic_write, Format};
use albedo::simulate::presets::{preset, PresetScan, PRESETS};
use albedo::simulate::{scan, LoadedScene, SceneFile};
use anyhow::{bail, Context};
use serde_json::json;
use std::path::{Path, PathBuf};

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let (scans, out, folder) = match (&args.preset, args.paths.as_slice()) {
        (Some(name), [out]) => {
            let Some(scans) = preset(name) else {
                bail!("unknown preset '{name}' (presets: {})", PRESETS.join(", "));
            };
            let folder = scans.len() > 1;
            (scans, out.clone(), folder)
        }
        (Some(_), _) => {
            bail!("with --preset give only the output (a file, or a folder for setup1, setup2 and setup2-outdoor)")
        }
        (None, [scene, out]) => {
            let text =
                std::fs::read_to_string(scene).with_context(|| format!("{}", scene.display()))?;
            let file =
                SceneFile::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", scene.display()))?;
            let name = out
                .file_stem()
                .map_or("scan".into(), |s| s.to_string_lossy().into_owned());
            (vec![PresetScan { name, scene: file }], out.clone(), false)
        }
        (None, _) => bail!("give SCENE.toml OUT, or --preset NAME OUT"),
    };
    // Check every scene before writing anything.
    let base = match (&args.preset, args.paths.first()) {
        (None, Some(scene)) => scene.parent().map(Path::to_path_buf).unwrap_or_default(),
        _ => PathBuf::from("."),
    };
    let loaded: Vec<(String, LoadedScene)> = scans
        .iter()
        .map(|p| p.scene.load_from(&base).map(|l| (p.name.clone(), l)))
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.paths[0].display()))?;
    if let Some(path) = &args.write_scene {
        let text: String = scans
            .iter()
            .map(|s| s.scene.to_toml())
            .collect::<Vec<_>>()
            .join("\n# ---- next scan ----\n");
        atomic_write(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    }
    let format = args.output.to;
    let ext = format.map_or("ply", |f| match f {
        Format::Kitti => "bin",
        other => other.name(),
    });
    if folder {
        std::fs::create_dir_all(&out).with_context(|| format!("{}", out.display()))?;
    }
    let mut files = Vec::new();
    let mut points = 0usize;
    let mut rays = 0usize;
    let t0 = std::time::Instant::now();
    for (name, l) in &loaded {
        let seed = args.seed.or(l.seed).unwrap_or(1);
        let sim = scan(&l.scene, &l.scanner, &l.receiver, seed);
        rays += l.scanner.ray_count();
        points += sim.cloud.len();
        let path: PathBuf = if folder {
            out.join(format!("{name}.{ext}"))
        } else {
            out.clone()
        };
        let lost = albedo::io::write(&path, &sim.cloud, &args.output.write_options())?;
        for what in &lost {
            warn(&format!(
                "{}: the target cannot hold {what}",
                path.display()
            ));
        }
        if !folder {
            write_sidecar(&sidecar_path(&path), l, seed)?;
        }
        files.push(path.display().to_string());
    }
    if folder {
        if let Some((_, l)) = loaded.first() {
            write_sidecar(
                &out.join("materials.json"),
                l,
                args.seed.or(l.seed).unwrap_or(1),
            )?;
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    if args.json {
        let v = json!({
            "files": files,
            "points": points,
            "rays": rays,
            "seconds": secs,
            "rays_per_second": rays as f64 / secs.max(1e-9),
        });
        print_stdout(&(serde_json::to_string_pretty(&v)? + "\n"))?;
    } else {
        eprintln!(
            "simulated {rays} rays, {points} points in {} file(s) ({:.2} M rays/s) -> {}",
            files.len(),
            rays as f64 / secs.max(1e-9) / 1e6,
            out.display()
        );
    }
    Ok(())
}

/// `scan.ply` → `scan.materials.json`.
fn sidecar_path(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .map_or("scan".into(), |s| s.to_string_lossy().into_owned());
    let stem = stem.strip_suffix(".pcd").unwrap_or(&stem).to_string();
    out.with_file_name(format!("{stem}.materials.json"))
}

/// The table of material ids (the `material` field) with names, models,
/// parameters and sources.
fn write_sidecar(path: &Path, l: &LoadedScene, seed: u64) -> anyhow::Result<()> {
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
    let text = serde_json::to_string_pretty(&v)? + "\n";
    atomic_write(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    Ok(())
}
