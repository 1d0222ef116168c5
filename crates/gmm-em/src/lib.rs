//! # gmm-em
//!
//! Fitting Gaussian mixtures by expectation-maximisation (full and diagonal
//! covariances, log-space E-step, k-means++ initialisation, restarts, BIC/AIC), built
//! on [`gmm_core`]. Work in progress: the EM issue fills this crate.
