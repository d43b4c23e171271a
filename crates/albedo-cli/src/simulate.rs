//! `albedo simulate`: scans of a scene with a known truth.

use crate::cli::SimulateArgs;
use crate::output::{print_json, with_terminal};
use albedo::pipeline::simulate::{self, SceneSource, SimulateJob};
use anyhow::bail;

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let (scene, output) = match (&args.preset, args.paths.as_slice()) {
        (Some(name), [out]) => (SceneSource::Preset(name.clone()), out.clone()),
        (Some(_), _) => {
            bail!("with --preset give only the output (a file, or a folder for setup1, setup2 and setup2-outdoor)")
        }
        (None, [scene, out]) => (SceneSource::File(scene.clone()), out.clone()),
        (None, _) => bail!("give SCENE.toml OUT, or --preset NAME OUT"),
    };
    let job = SimulateJob {
        scene,
        output,
        seed: args.seed,
        write_scene: args.write_scene.clone(),
        write: args.output.write_options(),
    };
    let r = with_terminal(|log| simulate::run(&job, log))?;
    if args.json {
        return print_json(&r);
    }
    eprintln!(
        "simulated {} rays, {} points in {} file(s) ({:.2} M rays/s) -> {}",
        r.rays,
        r.points,
        r.files.len(),
        r.rays_per_second / 1e6,
        job.output.display()
    );
    Ok(())
}
