//! Monte-Carlo simulation of the same system, for checking the analytic mixture and for
//! the paper's conservative baseline.
//!
//! Two input laws:
//! - [`InputLaw::Model`]: inputs drawn from the human model with its input process —
//!   independently from `P(u | t_k)` each step (the paper's), or through the latent
//!   process's state — exactly the distribution the analytic mixture claims, so its
//!   moments and shape can be tested against the samples;
//! - [`InputLaw::Uniform`]: inputs uniform in their bounds — the paper's 5000-sample
//!   conventional reachable set.
//!
//! Sample `s` draws from its own ChaCha8 stream (`seed`, stream `s`), so results are
//! bit-identical whatever the thread count. Only the requested steps are stored:
//! memory is `O(samples x state x recorded steps)` whatever the horizon.
//!
//! Files: `stream` (random streams and normal draws), `laws` (the per-step input laws),
//! `general` (the loop for any system and law), `fixed` (the 6 x 2 and 4 x 2 systems a
//! group of samples at a time, the same values as the general loop).

mod fixed;
mod general;
mod laws;
mod stream;

use crate::error::PredictError;
use crate::human::HumanModel;
use crate::params::ValidMonteCarloParams;
use fixed::FixedRun;
use gmm_core::Mixture;
use gmr::InputProcess;
use hilcps_dynamics::{InputBounds, LinearSystem};
use laws::{LatentLaws, StepLaw, model_laws};

/// Samples handled together (the unit of parallel work and of progress reports).
pub const CHUNK: usize = 1024;

/// How the inputs of a Monte-Carlo run are drawn.
#[derive(Debug, Clone)]
pub enum InputLaw {
    /// The human model: `u_k ~ P(u | t_k)` independently at every step (the paper's
    /// process), or through its latent input process.
    Model(HumanModel),
    /// `u_k` uniform in the box, independently at every step.
    Uniform(InputBounds),
}

/// The states at the recorded steps: `states[r]` holds `samples x n` values for
/// `record[r]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    /// The recorded steps.
    pub record: Vec<usize>,
    /// Their times.
    pub times: Vec<f64>,
    /// State dimension.
    pub n: usize,
    /// One `samples x n` block per recorded step.
    pub states: Vec<Vec<f64>>,
}

impl Samples {
    /// The number of samples.
    pub fn len(&self) -> usize {
        self.states.first().map_or(0, |s| s.len() / self.n)
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The states at recorded step `k`, if it was recorded.
    pub fn at_step(&self, k: usize) -> Option<&[f64]> {
        self.record.iter().position(|&r| r == k).map(|i| &self.states[i][..])
    }
}

/// `x' = A x + B u` with the zero entries of `A` and `B` skipped: the paper's `A` has 11
/// non-zeros of 36 and `B` 2 of 12, and a million samples a step make it worth it. Row
/// `r` is a list of terms (a column of the stacked `[x; u]`, a value), `A`'s in column
/// order then `B`'s, summed from zero in that order: the one representation both loops
/// step with (the fixed-size loop copies it into stack arrays), so both give the same
/// values.
#[derive(Debug, Clone)]
struct SparseRows {
    n: usize,
    rows: Vec<Vec<(usize, f64)>>,
}

impl SparseRows {
    fn new(sys: &LinearSystem) -> Self {
        let (n, m) = (sys.state_dim(), sys.input_dim());
        let rows = (0..n)
            .map(|r| {
                let a = (0..n).map(|c| (c, sys.a()[r * n + c]));
                let b = (0..m).map(|c| (n + c, sys.b()[r * m + c]));
                a.chain(b).filter(|&(_, v)| v != 0.0).collect()
            })
            .collect();
        SparseRows { n, rows }
    }

    /// `out = A x + B u`.
    #[inline]
    fn apply(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        let n = self.n;
        for (o, terms) in out.iter_mut().zip(&self.rows) {
            let mut acc = 0.0;
            for &(c, v) in terms {
                acc += v * if c < n { x[c] } else { u[c - n] };
            }
            *o = acc;
        }
    }
}

/// The prepared input law of a run.
enum Prepared<'a> {
    /// The paper's process: each step's mixture `P(u | t_k)`.
    Independent(Vec<StepLaw>),
    /// A latent process: its maps, the latent state's initial distribution and the
    /// trial scale's classes.
    Latent(Box<LatentLaws>, Mixture, Vec<gmr::ScaleClass>),
    /// Uniform inputs.
    Uniform(&'a InputBounds),
}

/// Runs the simulation. `progress(done)` is called with the number of samples finished
/// after each chunk (from worker threads, so it must be `Sync`).
pub fn simulate(
    sys: &LinearSystem,
    initial: &Mixture,
    law: &InputLaw,
    params: &ValidMonteCarloParams,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Samples, PredictError> {
    simulate_with(sys, initial, law, params, progress, false)
}

/// [`simulate`], optionally forcing the general loop (for testing the fixed-size one).
fn simulate_with(
    sys: &LinearSystem,
    initial: &Mixture,
    law: &InputLaw,
    mc: &ValidMonteCarloParams,
    progress: &(dyn Fn(usize) + Sync),
    general: bool,
) -> Result<Samples, PredictError> {
    let (n, m) = (sys.state_dim(), sys.input_dim());
    if initial.dim() != n {
        return Err(PredictError::Shape(format!("the initial state has {} dimensions, the system {n}", initial.dim())));
    }
    let prepared = match law {
        InputLaw::Model(h) if h.inputs() != m => {
            return Err(PredictError::Shape(format!("the human model gives {} inputs, B has {m} columns", h.inputs())));
        }
        InputLaw::Model(h) => match h.process() {
            InputProcess::Independent => Prepared::Independent(model_laws(h, &mc.grid, m)?),
            InputProcess::Latent(p) => {
                Prepared::Latent(Box::new(LatentLaws::new(h, p, &mc.grid)?), p.initial()?, p.scale_classes().to_vec())
            }
        },
        InputLaw::Uniform(b) if b.dim() != m => {
            return Err(PredictError::Shape(format!("the input bounds have {} entries, B has {m} columns", b.dim())));
        }
        InputLaw::Uniform(b) => Prepared::Uniform(b),
    };
    let sparse = SparseRows::new(sys);
    let mut states: Vec<Vec<f64>> = vec![vec![0.0; mc.samples * n]; mc.record.len()];
    // Which output block, if any, records step k (a table: no search in the loop).
    let mut slot = vec![usize::MAX; mc.grid.steps + 1];
    for (r, &k) in mc.record.iter().enumerate() {
        slot[k] = r;
    }
    let one_chunk = |first: usize, outs: &mut [&mut [f64]]| {
        let count = outs[0].len() / n;
        // The paper's size (and 4 x 2) on stack arrays, a group of samples at a time: the
        // same operations in the same order as the general loop.
        let fixed = FixedRun { initial, clip: mc.clip.as_ref(), slot: &slot, seed: mc.seed, first };
        let laws = match &prepared {
            Prepared::Independent(l) => Some(&l[..]),
            _ => None,
        };
        let done = match (&prepared, n, m, general) {
            (Prepared::Latent(..), ..) => false,
            (_, 6, 2, false) => fixed.run_law::<6, 2>(&sparse, outs, count, law, laws),
            (_, 4, 2, false) => fixed.run_law::<4, 2>(&sparse, outs, count, law, laws),
            _ => false,
        };
        if !done {
            general::run(
                &general::Run { sys, initial, sparse: &sparse, law: &prepared, mc, slot: &slot, first },
                outs,
                count,
            );
        }
        progress(count);
    };
    run_chunks(&mut states, n, &one_chunk);
    let times = mc.record.iter().map(|&k| mc.grid.time(k)).collect();
    Ok(Samples { record: mc.record.clone(), times, n, states })
}

/// Splits every recorded block into chunks of [`CHUNK`] samples and runs `f` on each
/// (in parallel with the `rayon` feature; the chunking never depends on the threads).
fn run_chunks(states: &mut [Vec<f64>], n: usize, f: &(dyn Fn(usize, &mut [&mut [f64]]) + Sync)) {
    let mut per_block: Vec<std::slice::ChunksMut<'_, f64>> =
        states.iter_mut().map(|b| b.chunks_mut(CHUNK * n)).collect();
    let mut jobs: Vec<(usize, Vec<&mut [f64]>)> = Vec::new();
    let mut first = 0;
    loop {
        let parts: Vec<&mut [f64]> = per_block.iter_mut().filter_map(Iterator::next).collect();
        if parts.is_empty() {
            break;
        }
        let count = parts[0].len() / n;
        jobs.push((first, parts));
        first += count;
    }
    #[cfg(feature = "rayon")]
    {
        use rayon::prelude::*;
        jobs.par_iter_mut().for_each(|(first, parts)| f(*first, parts));
    }
    #[cfg(not(feature = "rayon"))]
    for (first, parts) in jobs.iter_mut() {
        f(*first, parts);
    }
}

#[cfg(test)]
mod tests {
    use super::stream::{Stream, ziggurat_layers};
    use super::*;
    use crate::params::MonteCarloParams;
    use hilcps_dynamics::{Scenario, TimeGrid};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn model() -> Mixture {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json");
        Mixture::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    /// The layers read off `StandardNormal` are a ziggurat's: `X[1]` is Marsaglia and
    /// Tsang's `r = 3.6541528853610088` for 256 layers, and they fall to the top.
    #[test]
    fn the_ziggurat_layers_are_read_off_standard_normal() {
        let x = ziggurat_layers();
        assert_eq!(x[1], 3.654_152_885_361_009);
        assert!(x[..255].windows(2).all(|w| w[0] > w[1] && w[1] > 0.0), "not decreasing");
        assert!(x[255].is_nan() && x[256].is_nan());
    }

    /// The fixed-size grouped loop and the general loop give the same bits, for both
    /// input laws, with clipping, over a chunk with a partial group at its end.
    #[test]
    fn the_fixed_size_loop_equals_the_general_loop() {
        let model = model();
        let mut scn = Scenario::paper_default();
        scn.horizon = 0.6;
        let sys = scn.linear_system().unwrap();
        let grid = scn.time_grid();
        let record = vec![0, 3, grid.steps];
        let m = sys.input_dim();
        let laws = [
            (InputLaw::Model(HumanModel::new(&model, 0, m).unwrap()), None),
            (InputLaw::Model(HumanModel::new(&model, 0, m).unwrap()), Some(InputBounds::paper())),
            (InputLaw::Uniform(InputBounds::paper()), None),
            (
                InputLaw::Uniform(InputBounds::paper()),
                Some(InputBounds::new(vec![-0.01, 0.0], vec![0.01, 1.0]).unwrap()),
            ),
        ];
        for (law, clip) in laws {
            // The second chunk holds a whole group and a partial one.
            let mc =
                MonteCarloParams { grid, samples: CHUNK + 13, seed: 11, record: record.clone(), clip }.check().unwrap();
            let run = |general| simulate_with(&sys, &scn.initial, &law, &mc, &|_| {}, general).unwrap();
            let (fixed, general) = (run(false), run(true));
            assert!(fixed.states.iter().flatten().all(|v| v.is_finite()));
            assert_eq!(fixed, general);
        }
    }

    /// The same for a 4-state, 2-input system (the other fixed size).
    #[test]
    fn the_fixed_size_loop_equals_the_general_loop_for_four_states() {
        let a = vec![1.0, 0.04, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.04, 0.0, 0.0, 0.0, 0.95];
        let b = vec![0.0, 0.0, 0.04, 0.0, 0.0, 0.0, 0.0, 0.04];
        let sys = LinearSystem::new(4, 2, a, b).unwrap();
        let cov: Vec<f64> = (0..16).map(|i| if i % 5 == 0 { 0.1 } else { 0.0 }).collect();
        let x0 = Mixture::single(gmm_core::Gaussian::new(vec![0.0, 1.0, 0.0, 0.5], cov).unwrap());
        let law = InputLaw::Model(HumanModel::new(&model(), 0, 2).unwrap());
        let grid = TimeGrid::new(0.0, 0.04, 20).unwrap();
        let mc =
            MonteCarloParams { grid, samples: 101, seed: 2, record: vec![0, 20], clip: Some(InputBounds::paper()) }
                .check()
                .unwrap();
        let run = |general| simulate_with(&sys, &x0, &law, &mc, &|_| {}, general).unwrap();
        assert_eq!(run(false), run(true));
    }

    /// The sparse rows give the dense product's values.
    #[test]
    fn the_sparse_rows_step_as_the_system_does() {
        let sys = Scenario::paper_default().linear_system().unwrap();
        let rows = SparseRows::new(&sys);
        assert_eq!(rows.rows.iter().map(Vec::len).sum::<usize>(), 13, "the paper's A and B have 11 + 2 non-zeros");
        let x = [0.3, 10.0, 0.01, -0.2, -2.0, 0.05];
        let u = [0.02, -0.05];
        let mut out = [0.0; 6];
        rows.apply(&x, &u, &mut out);
        for (a, b) in out.iter().zip(sys.step(&x, &u)) {
            assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0), "{a} vs {b}");
        }
    }

    /// The buffered reader gives `ChaCha8Rng::next_u64`'s words.
    #[test]
    fn the_stream_reader_gives_chacha8_s_words() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        rng.set_stream(4);
        let mut stream = Stream::new(9, 4);
        for _ in 0..100 {
            assert_eq!(stream.next(), rng.next_u64());
        }
    }
}
