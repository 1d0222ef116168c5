//! # gmr
//!
//! Gaussian mixture regression: conditioning a joint mixture on some of its dimensions
//! gives the conditional mixture over the rest (eqs. 6-10 of Choi, Byeon & Hwang), with
//! weights normalised in log space. Work in progress: the GMR issue fills this crate.
