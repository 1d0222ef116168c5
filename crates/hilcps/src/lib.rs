//! # hilcps
//!
//! The command-line front end of the hilcps workspace, and the pieces of it other
//! tools reuse: model and scenario files with errors that name the file and field
//! ([`files`]), whole-or-nothing output files, the human model from pilot logs
//! ([`model`]), held-out calibration ([`calibration`]), the paper's experiment
//! ([`demo`]) and its figures ([`plot`], [`figures`]). Each module is a namespace the
//! binary's subcommands call.
//!
//! The binary `hilcps` offers subcommands such as `fit`, `predict` and `reduce`:
//!
//! ```text
//! hilcps fit --data pilot_train.csv --columns t,alpha,thrust --components 3 --output model.json
//! hilcps predict --model model.json --output pred.json
//! ```
//!
//! The same steps from Rust: fit the human model (EM, then the input process chosen
//! from the trials), predict from a held-out trial's start known to a few
//! centimetres, and ask where its true position falls.
//!
//! ```
//! # fn main() -> anyhow::Result<()> {
//! use hilcps::calibration::{BatchPlan, Start, evaluate, trials_of};
//! use hilcps_dynamics::{Scenario, parse_log};
//!
//! let train = parse_log(hilcps::demo::TRAIN_CSV)?;
//! let model = hilcps::model::fit_log(&train, 3)?;
//! let human = model.human()?; // the regression with its fitted input process
//! let held = trials_of(&parse_log(hilcps::demo::HELDOUT_CSV)?);
//! let plan = BatchPlan { times: &[1.5], draws: 2000, seed: 0, estimates: 1 };
//! let c = evaluate(&human, &Scenario::paper_default(), &held[..3], &Start::tight(), &plan)?;
//! assert_eq!(c.verdicts[0].len(), 3);
//! assert!(c.verdicts[0].iter().all(|v| (0.0..=1.0).contains(&v.level)));
//! # Ok(())
//! # }
//! ```

pub mod calibration;
pub mod demo;
pub mod figures;
pub mod files;
pub mod model;
pub mod plot;
pub mod safety;
