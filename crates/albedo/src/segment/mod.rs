//! Segmentation by reflectance (section V): a k_d threshold, region growing
//! over the neighbour graph, and labelling segments against known material
//! signatures.

mod materials;
mod model_merge;
mod region;
mod threshold;

pub use materials::{label_segments, merge_and_label, MaterialLabels, MergeLimits};
pub use model_merge::{merge_by_model, ModelMerge, ModelMergeOptions, SegmentModel};
pub use region::{
    region_grow, segment_adjacency, segment_table, RegionOptions, Regions, SegmentRow,
};
pub use threshold::{threshold, train_interval, Interval};

/// `segment` value of a point that belongs to no segment.
pub const NO_SEGMENT: i32 = -1;
