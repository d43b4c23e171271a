//! Joint self-calibration of several scans of one scene: one Z(r), one g(θ)
//! (and ring gains) for all of them, with a gain per scan.
//!
//! One scan alone can hardly tell Z from g: on a plane seen from one
//! position cos θ = d / r, so range and angle change together over every
//! patch. A surface seen from two positions is seen at two ranges and two
//! angles; where patches of different scans cover the same surface (same
//! place, normals within a few degrees) they share one ρ — tie patches —
//! and their difference pins down what each curve does on its own. The
//! per-scan gain takes what differs between the receivers' settings.

use super::{patches, solve, usable_and_log, Samples, SelfCalOptions, SelfCalibration};
use crate::eval::compare::{match_surfaces, MatchOptions};
use crate::PointCloud;

/// One scan of a joint calibration: its points, normals and geometry, all
/// in the common frame.
#[derive(Clone, Copy)]
pub struct Scan<'a> {
    pub cloud: &'a PointCloud,
    pub normals: [&'a [f32]; 3],
    pub range: &'a [f32],
    pub incidence_deg: &'a [f32],
    pub ring: Option<&'a [u32]>,
}

/// One scan's share of a joint calibration, computed where the scan is
/// (on a worker of a cluster, or in one process): its points that lie in a
/// surface patch, with what the tie search and the solver need of them.
#[derive(Clone, Debug, Default)]
pub struct ScanSamples {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub normals: [Vec<f32>; 3],
    pub range: Vec<f32>,
    pub incidence_deg: Vec<f32>,
    pub log_i: Vec<f64>,
    pub ring: Option<Vec<u32>>,
    /// The patch of each point, numbered within this scan.
    pub patch: Vec<u32>,
}

impl ScanSamples {
    pub fn len(&self) -> usize {
        self.patch.len()
    }

    pub fn is_empty(&self) -> bool {
        self.patch.is_empty()
    }

    /// The points as a cloud (coordinates only), for the tie search.
    fn cloud(&self) -> PointCloud {
        PointCloud {
            x: self.x.clone(),
            y: self.y.clone(),
            z: self.z.clone(),
            ..Default::default()
        }
    }

    fn normals(&self) -> [&[f32]; 3] {
        [&self.normals[0], &self.normals[1], &self.normals[2]]
    }
}

/// A scan's patches and the samples of its patched points. None without an
/// intensity.
pub fn scan_samples(scan: &Scan, options: &SelfCalOptions) -> Option<ScanSamples> {
    let (usable, log_i) = usable_and_log(
        scan.cloud,
        scan.range,
        scan.incidence_deg,
        scan.normals,
        options,
    )?;
    let patch = patches(scan.cloud, scan.normals, &log_i, &usable, options);
    let keep: Vec<usize> = (0..patch.len()).filter(|&i| patch[i] != u32::MAX).collect();
    let pick = |v: &[f32]| -> Vec<f32> { keep.iter().map(|&i| v[i]).collect() };
    let c = scan.cloud;
    Some(ScanSamples {
        x: keep.iter().map(|&i| c.x[i]).collect(),
        y: keep.iter().map(|&i| c.y[i]).collect(),
        z: keep.iter().map(|&i| c.z[i]).collect(),
        normals: [
            pick(scan.normals[0]),
            pick(scan.normals[1]),
            pick(scan.normals[2]),
        ],
        range: pick(scan.range),
        incidence_deg: pick(scan.incidence_deg),
        log_i: keep.iter().map(|&i| log_i[i]).collect(),
        ring: scan.ring.map(|r| keep.iter().map(|&i| r[i]).collect()),
        patch: keep.iter().map(|&i| patch[i]).collect(),
    })
}

/// Tie patches must agree in normal within this angle.
const TIE_NORMAL_DEG: f64 = 10.0;

/// A joint calibration, and how the scans were tied together.
#[derive(Clone, Debug)]
pub struct JointCalibration {
    /// The shared curves; `scan_gain` holds one gain per scan.
    pub calibration: SelfCalibration,
    /// Patches of one scan tied to a patch of an earlier one.
    pub tie_patches: usize,
    /// Points of one scan matched to the same surface in an earlier one.
    pub tied_points: usize,
    /// Scans with no patch tied to another scan: their gain is not pinned down.
    pub untied_scans: Vec<usize>,
}

/// Patches of each scan, tied across scans, with ids global to all of them.
struct TiedPatches {
    /// Per scan, each point's global patch id (u32::MAX: none).
    patch: Vec<Vec<u32>>,
    ties: usize,
    tied_points: usize,
    /// Per scan, whether any of its patches was tied to another scan's.
    tied: Vec<bool>,
}

/// Union-find over patch ids.
fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        parent[a as usize] = parent[parent[a as usize] as usize];
        a = parent[a as usize];
    }
    a
}

/// Whether two clouds' bounding boxes, grown by `margin`, overlap: scans
/// (or tiles) that cannot share a surface are not searched.
fn boxes_overlap(a: &PointCloud, b: &PointCloud, margin: f64) -> bool {
    let (Some(ba), Some(bb)) = (a.bounds(), b.bounds()) else {
        return false;
    };
    (0..3).all(|k| ba.0[k] - margin <= bb.1[k] && bb.0[k] - margin <= ba.1[k])
}

/// The patch of `later` each of its patches shares a surface with in
/// `earlier`: each point of `later` in a patch is matched to the nearest
/// patched point of `earlier` on the same surface, and a patch is tied to
/// the patch most of its matched points fall in (at least half of them,
/// and at least five).
fn ties_between(
    (earlier, cloud_e): (&ScanSamples, &PointCloud),
    (later, cloud_l): (&ScanSamples, &PointCloud),
) -> (Vec<(u32, u32)>, usize) {
    let (patch_l, patch_e) = (&later.patch, &earlier.patch);
    let options = MatchOptions {
        radius: None,
        max_normal_deg: TIE_NORMAL_DEG,
    };
    let m = match_surfaces(
        (cloud_l, &|_| true),
        (cloud_e, &|_| true),
        Some((later.normals(), earlier.normals())),
        &options,
    );
    let mut votes: Vec<(u32, u32)> =
        m.a.iter()
            .zip(&m.b)
            .map(|(&i, &j)| (patch_l[i as usize], patch_e[j as usize]))
            .collect();
    votes.sort_unstable();
    let mut ties = Vec::new();
    for group in votes.chunk_by(|x, y| x.0 == y.0) {
        let best = group
            .chunk_by(|x, y| x.1 == y.1)
            .max_by_key(|run| run.len())
            .unwrap_or(&[]);
        if best.len() >= 5 && 2 * best.len() >= group.len() {
            ties.push((group[0].0, best[0].1));
        }
    }
    (ties, votes.len())
}

/// Ties between every pair of scans whose boxes overlap; tied patches
/// take one id.
fn tied_patches(scans: &[ScanSamples], options: &SelfCalOptions) -> TiedPatches {
    let local: Vec<&[u32]> = scans.iter().map(|s| &s.patch[..]).collect();
    let clouds: Vec<PointCloud> = scans.iter().map(ScanSamples::cloud).collect();
    let count = |p: &[u32]| {
        p.iter()
            .filter(|&&v| v != u32::MAX)
            .map(|&v| v + 1)
            .max()
            .unwrap_or(0)
    };
    let mut offset = vec![0u32; scans.len() + 1];
    for (s, p) in local.iter().enumerate() {
        offset[s + 1] = offset[s] + count(p);
    }
    let mut parent: Vec<u32> = (0..offset[scans.len()]).collect();
    let (mut ties, mut tied_points) = (0, 0);
    let mut tied = vec![false; scans.len()];
    for l in 1..scans.len() {
        for e in 0..l {
            if !boxes_overlap(&clouds[e], &clouds[l], options.patch_voxel_m) {
                continue;
            }
            let (pairs, matched) = ties_between((&scans[e], &clouds[e]), (&scans[l], &clouds[l]));
            tied_points += matched;
            if !pairs.is_empty() {
                tied[e] = true;
                tied[l] = true;
            }
            for (pl, pe) in pairs {
                let a = find(&mut parent, offset[l] + pl);
                let b = find(&mut parent, offset[e] + pe);
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                    ties += 1;
                }
            }
        }
    }
    // Compact ids, in order of first appearance.
    let mut id = vec![u32::MAX; parent.len()];
    let mut next = 0u32;
    let patch = local
        .iter()
        .enumerate()
        .map(|(s, p)| {
            p.iter()
                .map(|&v| {
                    if v == u32::MAX {
                        return u32::MAX;
                    }
                    let root = find(&mut parent, offset[s] + v) as usize;
                    if id[root] == u32::MAX {
                        id[root] = next;
                        next += 1;
                    }
                    id[root]
                })
                .collect()
        })
        .collect();
    TiedPatches {
        patch,
        ties,
        tied_points,
        tied,
    }
}

/// The scans' points end to end: the solver's samples, owned.
#[derive(Default)]
struct Joined {
    patch: Vec<u32>,
    log_i: Vec<f64>,
    range: Vec<f32>,
    incidence_deg: Vec<f32>,
    ring: Vec<u32>,
    scan: Vec<u32>,
}

fn joined(scans: &[ScanSamples], tied: &TiedPatches) -> Joined {
    let mut j = Joined::default();
    for (s, scan) in scans.iter().enumerate() {
        j.patch.extend_from_slice(&tied.patch[s]);
        j.log_i.extend_from_slice(&scan.log_i);
        j.range.extend_from_slice(&scan.range);
        j.incidence_deg.extend_from_slice(&scan.incidence_deg);
        match &scan.ring {
            Some(r) => j.ring.extend_from_slice(r),
            None => j.ring.extend(std::iter::repeat_n(0, scan.len())),
        }
        j.scan.extend(std::iter::repeat_n(s as u32, scan.len()));
    }
    j
}

/// Fits one response to all scans together. None when too few points lie
/// in patches. With no tie patches the scans' gains and curves are not
/// separable: the caller should calibrate them one by one
/// (`tie_patches == 0`).
pub fn self_calibrate_joint(scans: &[Scan], options: &SelfCalOptions) -> Option<JointCalibration> {
    let samples: Vec<ScanSamples> = scans
        .iter()
        .map(|s| scan_samples(s, options))
        .collect::<Option<_>>()?;
    solve_joint(&samples, options)
}

/// The joint solve from each scan's samples (however they were made: in
/// this process, or on the workers of a cluster).
pub fn solve_joint(scans: &[ScanSamples], options: &SelfCalOptions) -> Option<JointCalibration> {
    let tied = tied_patches(scans, options);
    let j = joined(scans, &tied);
    let any_ring = scans.iter().any(|s| s.ring.is_some());
    let samples = Samples {
        patch: &j.patch,
        log_i: &j.log_i,
        range: &j.range,
        incidence_deg: &j.incidence_deg,
        ring: any_ring.then_some(&j.ring[..]),
        scan: (scans.len() > 1).then_some(&j.scan[..]),
    };
    let calibration = solve(&samples, options)?;
    Some(JointCalibration {
        calibration,
        tie_patches: tied.ties,
        tied_points: tied.tied_points,
        untied_scans: (0..scans.len()).filter(|&s| !tied.tied[s]).collect(),
    })
}
