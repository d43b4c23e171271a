//! Segmentation by reflectance (section V): a k_d threshold, region growing
//! over the neighbour graph, and labelling segments against known material
//! signatures.

mod materials;
mod region;
mod threshold;

pub use materials::{label_segments, MaterialLabels};
pub use region::{region_grow, segment_table, RegionOptions, Regions, SegmentRow};
pub use threshold::{threshold, train_interval, Interval};

/// `segment` value of a point that belongs to no segment.
pub const NO_SEGMENT: i32 = -1;
