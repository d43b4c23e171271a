//! Segmentation by reflectance (section V): a k_d threshold, region growing
//! over the neighbour graph, and labelling segments against known material
//! signatures.

mod graph;
mod materials;
mod model_merge;
mod region;
mod threshold;

pub(crate) use graph::{Graph, Table};
pub use materials::{label_segments, merge_and_label, MaterialLabels, MergeLimits};
pub use model_merge::{
    fit_segments, medians as segment_medians, merge_by_model, ModelMerge, ModelMergeOptions,
    SegmentModel, ROUGH,
};
pub(crate) use region::{grow_over_graph, Rows};
pub use region::{
    region_grow, segment_adjacency, segment_table, RegionOptions, Regions, SegmentRow, SegmentSums,
    MAX_K,
};
pub use threshold::{threshold, train_interval, Interval};

/// `segment` value of a point that belongs to no segment.
pub const NO_SEGMENT: i32 = -1;

/// Union-find root of `a`, halving the path.
pub(crate) fn find(parent: &mut [usize], mut a: usize) -> usize {
    while parent[a] != a {
        parent[a] = parent[parent[a]];
        a = parent[a];
    }
    a
}

/// Graph edges between the current (union-find) roots of touching
/// segments: (root a < root b) → edges, from `adjacency` (a, b, edges)
/// over segment ids 0..count.
pub(crate) fn touching_roots(
    adjacency: &[(i32, i32, u32)],
    count: usize,
    parent: &mut [usize],
) -> std::collections::HashMap<(usize, usize), u32> {
    let mut pairs = std::collections::HashMap::new();
    for &(a, b, e) in adjacency {
        let (Ok(a), Ok(b)) = (usize::try_from(a), usize::try_from(b)) else {
            continue;
        };
        if a >= count || b >= count {
            continue;
        }
        let (ra, rb) = (find(parent, a), find(parent, b));
        if ra != rb {
            *pairs.entry((ra.min(rb), ra.max(rb))).or_insert(0) += e;
        }
    }
    pairs
}
