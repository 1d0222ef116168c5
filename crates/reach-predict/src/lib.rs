//! # reach-predict
//!
//! The paper's algorithm end to end: propagate a Gaussian-mixture state through the
//! dynamics with the GMR input distribution, reduce each step, and compute collision
//! probabilities; Monte-Carlo baselines and the conservativeness comparison.
//! Work in progress: the prediction issue fills this crate.
