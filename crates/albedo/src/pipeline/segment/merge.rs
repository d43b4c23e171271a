//! Merging grown regions by reflectance behaviour: touching segments that
//! one fitted model explains as well as a model each become one.

use super::SegmentJob;
use crate::cloud::{names, PointCloud};
use crate::error::{Error, Result};
use crate::pipeline::inputs::field_f32;
use crate::pipeline::Log;
use crate::segment::{merge_by_model, segment_adjacency, ModelMerge, ModelMergeOptions};
use std::path::Path;

/// Whether region growing's segments are merged by one fitted reflectance
/// model (`merge_by_model`). The merge needs each point's incidence, which
/// the k_d map writes (`incidence_deg`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ModelMerging {
    /// Not merged (`--no-merge`).
    Off,
    /// Merged where the cloud carries incidence_deg; a note, and the grown
    /// regions as they are, where it does not (the default: a k_d field
    /// from elsewhere still segments).
    #[default]
    WhereMapped,
    /// Merged; a cloud without incidence_deg is refused (`--merge-by-model`).
    Required,
}

impl ModelMerging {
    /// Whether a cloud whose fields do (`has_incidence`) or do not carry
    /// incidence_deg is merged; an error where the merge was required.
    pub fn applies(self, has_incidence: bool, input: &Path, log: &mut Log) -> Result<bool> {
        match (self, has_incidence) {
            (Self::Off, _) => Ok(false),
            (_, true) => Ok(true),
            (Self::Required, false) => Err(no_incidence(input)),
            (Self::WhereMapped, false) => {
                log.note(format!(
                    "{}: no incidence_deg, so the grown regions are not merged by reflectance behaviour (run `albedo reflectance` for the fields the merge needs; --no-merge silences this)",
                    input.display()
                ));
                Ok(false)
            }
        }
    }
}

fn no_incidence(input: &Path) -> Error {
    Error::bad_input(
        input,
        "needs incidence_deg to merge regions by reflectance behaviour (--merge-by-model); run `albedo reflectance` first",
    )
}

/// Merges touching regions that one fitted reflectance model explains as
/// well as a model each (no material library): the samples are what the
/// k_d map says each point returns, y = k_d f_d(θ) + k_s f_s(θ) (I/Z,
/// smoothed over the map's neighbourhood), at its incidence θ.
pub(super) fn merge_regions(
    job: &SegmentJob,
    cloud: &PointCloud,
    kd: &[f32],
    segment: &mut [i32],
    count: usize,
    adjacency: Option<&[(i32, i32, u32)]>,
    log: &mut Log,
) -> Result<(ModelMerge, usize)> {
    let samples = merge_samples(cloud, kd, &job.input)?;
    let computed;
    let adjacency = match adjacency {
        Some(a) => a,
        None => {
            computed = segment_adjacency(cloud, segment, job.region.k);
            &computed
        }
    };
    let merged = merge_segments(&job.input, segment, count, &samples, adjacency, log);
    Ok((merged, samples.creases))
}

/// Grown regions merged by reflectance behaviour in place, as `albedo
/// segment --method region --merge-by-model` does after its growing: for
/// callers that grew them themselves (Python's `albedo.segment`). `source`
/// names the cloud in messages; it needs incidence_deg.
pub fn merge_grown_regions(
    cloud: &PointCloud,
    kd: &[f32],
    regions: &mut crate::segment::Regions,
    source: &Path,
    log: &mut Log,
) -> Result<ModelMerge> {
    let samples = merge_samples(cloud, kd, source)?;
    let merged = merge_segments(
        source,
        &mut regions.segment,
        regions.count,
        &samples,
        &regions.adjacency,
        log,
    );
    regions.count = merged.models.len();
    Ok(merged)
}

/// Points whose neighbourhood is no plane — planarity (λ1 − λ0) / λ2 of
/// the normals' fit below this: where a statue's head meets its
/// shoulders, a limb's last rows, an edge — give no sample to the merge by
/// model (they keep their segment). Their normals, hence θ, are off by
/// 10–20° (the sculpture preset's neck read 20° where the beam met it at
/// 6°; a statue's limb 63° at 82°), their k_d by up to a factor of three,
/// and least squares bends a part's fit towards them until it no longer
/// matches the rest of its surface. With the jet normals (the default),
/// this took the bronze's best IoU after the merge from 0.595 to 0.989 on
/// `examples/scenes/statue_near.toml` and from 0.743 to 0.956 on
/// `bust.toml`, the other five scenes of `scripts/merge_table.sh` staying
/// at 0.985–0.991 (0.55: the value session 17 had tried, not tuned again;
/// at 0.4 the near statue splits again, at 0.5 the pairs' gloss sphere).
/// The k_d map's crease rule uses the same threshold.
pub const CREASE_PLANARITY: f32 = crate::reflectance::kd_map::CREASE_PLANARITY;

/// Each point's sample for the merge by model.
#[derive(Clone, Debug, Default)]
pub(crate) struct MergeSamples {
    /// Incidence, radians.
    pub theta: Vec<f64>,
    /// What the k_d map says the point returns; NaN for a crease.
    pub y: Vec<f64>,
    /// Points left out as creases ([`CREASE_PLANARITY`]).
    pub creases: usize,
}

impl MergeSamples {
    /// Another chunk's samples after these.
    pub fn extend(&mut self, other: MergeSamples) {
        self.theta.extend(other.theta);
        self.y.extend(other.y);
        self.creases += other.creases;
    }
}

/// Each point's sample for the merge by model: θ, and y = what the k_d
/// map says it returns (NaN for a crease, [`CREASE_PLANARITY`]). Needs
/// incidence_deg.
pub(crate) fn merge_samples(cloud: &PointCloud, kd: &[f32], input: &Path) -> Result<MergeSamples> {
    let Some(inc) = field_f32(cloud, names::INCIDENCE_DEG) else {
        return Err(no_incidence(input));
    };
    let ks = field_f32(cloud, names::KS);
    // A point inverted under a material's or the scene's own curve
    // (`kd_material` ≥ 0) has its lobe out of k_d already: its sample is
    // k_d cos θ, and its `ks` belongs to that curve's shape, not n = 20.
    let under_curve = field_f32(cloud, "kd_material");
    let planarity = field_f32(cloud, names::PLANARITY);
    let map_basis =
        crate::reflectance::Basis::new(&crate::reflectance::models::BlinnPhong, &[20.0]);
    let is_crease = |i: usize| {
        planarity
            .as_ref()
            .is_some_and(|p| p.get(i).is_some_and(|&p| p < CREASE_PLANARITY))
    };
    let mut creases = 0;
    let (theta, y): (Vec<f64>, Vec<f64>) = inc
        .iter()
        .zip(kd)
        .enumerate()
        .map(|(i, (&inc, &kd))| {
            let t = (inc as f64).to_radians();
            if is_crease(i) {
                creases += usize::from(kd.is_finite());
                return (t, f64::NAN);
            }
            let (fd, fs) = map_basis.terms(t);
            let curve = under_curve
                .as_ref()
                .is_some_and(|c| c.get(i).is_some_and(|&c| c >= 0.0));
            let s = match ks.as_ref().and_then(|k| k.get(i)) {
                Some(&k) if !curve && k.is_finite() => k as f64,
                _ => 0.0,
            };
            (t, kd as f64 * fd + s * fs)
        })
        .unzip();
    Ok(MergeSamples { theta, y, creases })
}

/// Merges touching segments that one fitted model explains as well, in
/// place (the ids renumbered), and says how many.
pub(crate) fn merge_segments(
    input: &Path,
    segment: &mut [i32],
    count: usize,
    samples: &MergeSamples,
    adjacency: &[(i32, i32, u32)],
    log: &mut Log,
) -> ModelMerge {
    let merged = merge_by_model(
        segment,
        count,
        (&samples.theta, &samples.y),
        adjacency,
        &ModelMergeOptions::default(),
    );
    for s in segment.iter_mut() {
        if let Some(&new) = usize::try_from(*s).ok().and_then(|s| merged.remap.get(s)) {
            *s = new;
        }
    }
    log.info(format!(
        "{}: {} touching segments merged where one fitted reflectance model explains their union as well (BIC, or within 3 % of each part); {} segments; {} crease points (planarity < {CREASE_PLANARITY}) gave no sample",
        input.display(),
        merged.merges,
        merged.models.len(),
        samples.creases
    ));
    merged
}
