//! # hilcps
//!
//! The command-line front end of the hilcps workspace, and the pieces of it other
//! tools reuse: file loading with errors that name the file, whole-or-nothing output
//! files, and the paper's figures ([`plot`]).
//!
//! The binary `hilcps` offers subcommands such as `reduce`:
//!
//! ```text
//! hilcps reduce --input mixture.json --max-components 16 --output reduced.json
//! ```

pub mod calibration;
pub mod demo;
pub mod figures;
pub mod files;
pub mod model;
pub mod plot;
