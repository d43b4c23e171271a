//! Evaluation against a labelled truth: ROC curve, AUC and the confusion
//! counts at a threshold (the paper's section V analysis); and, without
//! labels, the stripes that uncalibrated beams leave in a spinning frame;
//! controls without physics (intensity smoothed over the same neighbourhood).

pub mod compare;
pub mod controls;
mod regions;
mod roc;
mod stripes;

pub use controls::{smoothed_intensity, smoothed_intensity_within};
pub use regions::{best_region, RegionOverlap};
pub use roc::{roc, Confusion, Direction, Roc};
pub use stripes::stripe_contrast;
