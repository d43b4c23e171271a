//! Evaluation against a labelled truth: ROC curve, AUC and the confusion
//! counts at a threshold (the paper's section V analysis).

mod roc;

pub use roc::{roc, Confusion, Direction, Roc};
