//! A self-calibration over a cloud too large to hold at once: each part
//! (an out-of-core run's tile) finds its surface patches with its halo,
//! keeps the patched points of its core, and one solve runs over what all
//! the parts kept. A patch that crosses a tile's edge becomes two patches,
//! one each side; each still ties range to angle on its own.

use super::{patches, solve, usable_and_log, Samples, Scan, SelfCalOptions, SelfCalibration};

/// The patched points of the parts added so far: what the solver needs
/// of each (24 bytes a point).
#[derive(Clone, Debug, Default)]
pub struct PooledSamples {
    pub patch: Vec<u32>,
    pub log_i: Vec<f64>,
    pub range: Vec<f32>,
    pub incidence_deg: Vec<f32>,
    pub ring: Option<Vec<u32>>,
    /// Patch ids used so far: the next part's are numbered after them.
    pub patches: u32,
}

impl PooledSamples {
    pub fn len(&self) -> usize {
        self.patch.len()
    }

    pub fn is_empty(&self) -> bool {
        self.patch.is_empty()
    }

    /// Adds the patched points of `scan` that `keep` selects (a tile's
    /// core points, perhaps thinned), their patches numbered after those
    /// already held. Patches are found over all of `scan` (core and halo),
    /// so that a patch is cut only where the halo ends.
    pub fn add(&mut self, scan: &Scan, keep: &dyn Fn(usize) -> bool, options: &SelfCalOptions) {
        let Some((usable, log_i)) = usable_and_log(
            scan.cloud,
            scan.range,
            scan.incidence_deg,
            scan.normals,
            options,
        ) else {
            return;
        };
        let patch = patches(scan.cloud, scan.normals, &log_i, &usable, options);
        // The part's patches that keep a point, numbered on from the last
        // part's (those only in the halo are another part's to keep).
        let mut renumbered: Vec<u32> = Vec::new();
        for (i, &p) in patch.iter().enumerate() {
            if p == u32::MAX || !keep(i) {
                continue;
            }
            let (Some(&r), Some(&t), Some(&l)) =
                (scan.range.get(i), scan.incidence_deg.get(i), log_i.get(i))
            else {
                continue;
            };
            let slot = p as usize;
            if renumbered.len() <= slot {
                renumbered.resize(slot + 1, u32::MAX);
            }
            if renumbered[slot] == u32::MAX {
                renumbered[slot] = self.patches;
                self.patches = self.patches.saturating_add(1);
            }
            self.patch.push(renumbered[slot]);
            self.log_i.push(l);
            self.range.push(r);
            self.incidence_deg.push(t);
            if let Some(rings) = scan.ring {
                let ring = rings.get(i).copied().unwrap_or(u32::MAX);
                self.ring.get_or_insert_with(Vec::new).push(ring);
            }
        }
    }

    /// The one solve over every part's points.
    pub fn solve(&self, options: &SelfCalOptions) -> Option<SelfCalibration> {
        let ring = self.ring.as_deref().filter(|r| r.len() == self.patch.len());
        let samples = Samples {
            patch: &self.patch,
            log_i: &self.log_i,
            range: &self.range,
            incidence_deg: &self.incidence_deg,
            ring,
            scan: None,
        };
        solve(&samples, options)
    }
}
