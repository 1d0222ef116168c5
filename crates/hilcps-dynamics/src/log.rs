//! Pilot logs (CSV) and the committed fixtures `fixtures/pilot_train.csv` and
//! `fixtures/pilot_heldout.csv`.

use crate::csv::CsvTable;
use crate::error::{DynamicsError, Result};
use crate::pilot::{Pilot, PilotConfig, Trial};
use crate::scenario::Scenario;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;

/// The header row.
pub const LOG_HEADER: &str = "trial,t,alpha,thrust,px,py,theta,vx,vy,omega";
/// Rows a trial: `k = 0 .. 112`, the first 4.48 s after the obstacle appears (the
/// paper used 4.5 s).
pub const LOG_STEPS: usize = 113;

/// One row of a log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogRow {
    /// The trial's id.
    pub trial: usize,
    /// Time since the obstacle appeared, s.
    pub t: f64,
    /// `[alpha, thrust]`.
    pub input: [f64; 2],
    /// `[px, py, theta, vx, vy, omega]`.
    pub state: [f64; 6],
}

/// Writes trials as CSV (with the header), numbering them from `first_id`.
pub fn write_log(trials: &[Trial], first_id: usize, dt: f64) -> String {
    let rows: usize = trials.iter().map(|t| t.states.len()).sum();
    let mut out = String::with_capacity(64 + rows * 200);
    out.push_str(LOG_HEADER);
    out.push('\n');
    for (i, trial) in trials.iter().enumerate() {
        for (k, (x, u)) in trial.states.iter().zip(&trial.inputs).enumerate() {
            let t = k as f64 * dt;
            write!(out, "{},{t},{},{}", first_id + i, u[0], u[1]).expect("writing to a String cannot fail");
            for v in x {
                write!(out, ",{v}").expect("writing to a String cannot fail");
            }
            out.push('\n');
        }
    }
    out
}

/// Parses a log written by [`write_log`] (the header must match [`LOG_HEADER`]): the
/// format of `fixtures/pilot_train.csv` and `fixtures/pilot_heldout.csv`.
///
/// Columns: `trial,t,alpha,thrust,px,py,theta,vx,vy,omega`. Row `k` of a trial holds
/// `t_k = k dt` (computed, not accumulated; seconds since the obstacle appeared), the
/// input `u_k = [alpha, thrust]` applied on `[t_k, t_{k+1})` and the state `x_k`, so
/// consecutive rows satisfy `x_{k+1} = A x_k + B u_k`. Numbers are written in Rust's
/// shortest round-trip form, so a reader recovers the exact `f64` values and the files
/// are the same bytes on every platform.
pub fn parse_log(text: &str) -> Result<Vec<LogRow>> {
    let table = CsvTable::parse(text)?;
    if table.header().join(",") != LOG_HEADER {
        return Err(DynamicsError::Csv { line: 1, message: format!("header must be `{LOG_HEADER}`") });
    }
    let trials = table.counts(0)?;
    let columns: Vec<Vec<f64>> = (1..10).map(|c| table.numbers(c)).collect::<Result<_>>()?;
    Ok((0..table.len())
        .map(|r| {
            let v = |c: usize| columns[c][r];
            LogRow { trial: trials[r], t: v(0), input: [v(1), v(2)], state: [v(3), v(4), v(5), v(6), v(7), v(8)] }
        })
        .collect())
}

/// The two committed pilot fixtures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fixture {
    /// `fixtures/pilot_train.csv`: 121 trials (the paper's count), ids 0..=120.
    Train,
    /// `fixtures/pilot_heldout.csv`: 60 more, ids 121..=180.
    Heldout,
}

impl Fixture {
    /// Both, in order.
    pub const ALL: [Fixture; 2] = [Fixture::Train, Fixture::Heldout];

    /// The file name under `fixtures/`.
    pub fn file_name(self) -> &'static str {
        match self {
            Fixture::Train => "pilot_train.csv",
            Fixture::Heldout => "pilot_heldout.csv",
        }
    }

    /// The number of trials.
    pub fn trials(self) -> usize {
        match self {
            Fixture::Train => 121,
            Fixture::Heldout => 60,
        }
    }

    /// The id of the first trial.
    pub fn first_id(self) -> usize {
        match self {
            Fixture::Train => 0,
            Fixture::Heldout => 121,
        }
    }

    /// The `ChaCha8Rng` seed.
    pub fn seed(self) -> u64 {
        match self {
            Fixture::Train => 2207_03318,
            Fixture::Heldout => 2207_03319,
        }
    }

    /// Generates the fixture: the default pilot on [`Scenario::paper_default`], trials
    /// flown from `ChaCha8Rng::seed_from_u64(seed)` for [`LOG_STEPS`] steps, keeping
    /// only those that never enter the obstacle (the paper kept successful landings).
    /// Returns the CSV text and the number of rejected trials.
    pub fn generate(self) -> (String, usize) {
        pilot_log(self.trials(), self.first_id(), self.seed())
    }
}

/// A log of `count` trials of the fixtures' pilot, ids from `first_id`, flown from
/// `ChaCha8Rng::seed_from_u64(seed)` as [`Fixture::generate`] flies them (a fixture is
/// this with its own count, ids and seed; other seeds give new trials of the same
/// pilot). Returns the CSV text and the number of rejected trials.
pub fn pilot_log(count: usize, first_id: usize, seed: u64) -> (String, usize) {
    let scenario = Scenario::paper_default();
    let pilot = Pilot::new(PilotConfig::default(), &scenario).expect("the default scenario is a multi-rotor");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (trials, rejected) = pilot.successful_trials(&mut rng, count, LOG_STEPS, scenario.obstacle.as_ref());
    (write_log(&trials, first_id, scenario.dt), rejected)
}
