//! Monte-Carlo simulation of the same system, for checking the analytic mixture and for
//! the paper's conservative baseline.
//!
//! Two input laws:
//! - [`InputLaw::Model`]: each `u_k` drawn independently from `P(u | t_k)` — exactly
//!   the distribution the analytic mixture claims, so its moments and shape can be
//!   tested against the samples;
//! - [`InputLaw::Uniform`]: inputs uniform in their bounds — the paper's 5000-sample
//!   conventional reachable set.
//!
//! Sample `s` draws from its own ChaCha8 stream (`seed`, stream `s`), so results are
//! bit-identical whatever the thread count. Only the requested steps are stored:
//! memory is `O(samples x state x recorded steps)` whatever the horizon.

use crate::error::PredictError;
use crate::predict::{Dynamics, HumanModel, PredictConfig};
use gmm_core::Mixture;
use hilcps_dynamics::InputBounds;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Samples handled together (the unit of parallel work and of progress reports).
pub const CHUNK: usize = 1024;

/// How the inputs of a Monte-Carlo run are drawn.
#[derive(Debug, Clone)]
pub enum InputLaw {
    /// `u_k ~ P(u | t_k)` from the human model, independently at every step.
    Model(HumanModel),
    /// `u_k` uniform in the box, independently at every step.
    Uniform(InputBounds),
}

/// A Monte-Carlo run's settings.
#[derive(Debug, Clone)]
pub struct MonteCarlo {
    /// Number of samples.
    pub samples: usize,
    /// Seed of the sample streams.
    pub seed: u64,
    /// The steps whose states are kept (each in `0..=steps`).
    pub record: Vec<usize>,
    /// Clip every drawn input to these bounds (for model-drawn inputs).
    pub clip: Option<InputBounds>,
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
/// non-zeros of 36 and `B` 2 of 12, and a million samples a step make it worth it.
#[derive(Debug, Clone)]
struct SparseStep {
    n: usize,
    /// `(row, col, value)` of the non-zeros of `A`, then of `B`.
    a: Vec<(usize, usize, f64)>,
    b: Vec<(usize, usize, f64)>,
    /// `(A, B)` column-major, for the fixed-size paths.
    dense6: Option<(Vec<f64>, Vec<f64>)>,
    dense4: Option<(Vec<f64>, Vec<f64>)>,
}

/// `out = A x + B u` for fixed sizes, each row summed in column order (`A` then `B`):
/// the sparse path's order of the non-zero terms, and an exact zero term never changes
/// a sum, so both paths give the same values. The loops run column by column (the
/// same order within each row) so that the rows vectorise.
#[inline(always)]
fn dense_step<const N: usize, const M: usize>(ab: &(Vec<f64>, Vec<f64>), x: &[f64], u: &[f64], out: &mut [f64]) {
    // `ab` holds A and B column-major: column c is contiguous, so each column's update
    // of all rows is one vector operation.
    let (a, b) = (&ab.0[..N * N], &ab.1[..N * M]);
    let x: &[f64; N] = x[..N].try_into().expect("state of size N");
    let u: &[f64; M] = u[..M].try_into().expect("input of size M");
    let mut acc = [0.0; N];
    for c in 0..N {
        for r in 0..N {
            acc[r] += a[c * N + r] * x[c];
        }
    }
    for c in 0..M {
        for r in 0..N {
            acc[r] += b[c * N + r] * u[c];
        }
    }
    out[..N].copy_from_slice(&acc);
}

impl SparseStep {
    fn new(sys: &Dynamics) -> Self {
        let nz = |mat: &[f64], cols: usize| {
            mat.iter().enumerate().filter(|(_, v)| **v != 0.0).map(|(i, v)| (i / cols, i % cols, *v)).collect()
        };
        // Column-major copies for the fixed-size paths.
        let transpose = |m: &[f64], rows: usize, cols: usize| -> Vec<f64> {
            (0..cols).flat_map(|c| (0..rows).map(move |r| m[r * cols + c])).collect()
        };
        let dense =
            |n: usize| (sys.n == n && sys.m == 2).then(|| (transpose(&sys.a, n, n), transpose(&sys.b, n, sys.m)));
        SparseStep { n: sys.n, a: nz(&sys.a, sys.n), b: nz(&sys.b, sys.m), dense6: dense(6), dense4: dense(4) }
    }

    #[inline]
    fn apply(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        // The paper's size (and the car-like 4 x 2) as dense fixed-size products: the
        // zero entries cost less than the sparse bookkeeping.
        match (&self.dense6, &self.dense4) {
            (Some(d), _) if x.len() == 6 && u.len() == 2 => return dense_step::<6, 2>(d, x, u, out),
            (_, Some(d)) if x.len() == 4 && u.len() == 2 => return dense_step::<4, 2>(d, x, u, out),
            _ => {}
        }
        out[..self.n].fill(0.0);
        for &(r, c, v) in &self.a {
            out[r] += v * x[c];
        }
        for &(r, c, v) in &self.b {
            out[r] += v * u[c];
        }
    }
}

/// The input law at one step, ready to sample: cumulative weights, means and square
/// roots of the covariances of `P(u | t_k)`.
#[derive(Debug, Clone)]
struct StepLaw {
    cumulative: Vec<f64>,
    means: Vec<f64>,
    factors: Vec<f64>,
}

/// Per-step input laws for the model, computed once for all samples.
fn model_laws(human: &HumanModel, config: &PredictConfig, m: usize) -> Result<Vec<StepLaw>, PredictError> {
    let gmr = human.conditioner();
    let factors: Vec<f64> = gmr
        .covariances()
        .map(|s| gmm_core::Gaussian::new(vec![0.0; m], s.to_vec()).map(|g| g.factor().to_vec()))
        .collect::<Result<Vec<_>, _>>()?
        .concat();
    (0..config.steps)
        .map(|k| {
            let c = gmr.condition_flat(&[config.time(k)])?;
            let mut acc = 0.0;
            let cumulative = c.weights.iter().map(|w| {
                acc += w;
                acc
            });
            Ok(StepLaw { cumulative: cumulative.collect(), means: c.means, factors: factors.clone() })
        })
        .collect()
}

/// Draws `u` from one step's law into `u` (scratch `z`).
#[inline(always)]
fn draw_input<R: Rng>(law: &StepLaw, m: usize, rng: &mut R, z: &mut [f64], u: &mut [f64]) {
    let target: f64 = rng.random::<f64>() * law.cumulative[law.cumulative.len() - 1];
    let i = law.cumulative.iter().position(|&c| target < c).unwrap_or(law.cumulative.len() - 1);
    for zj in z.iter_mut() {
        *zj = StandardNormal.sample(rng);
    }
    let f = &law.factors[i * m * m..(i + 1) * m * m];
    for r in 0..m {
        let mut acc = law.means[i * m + r];
        for c in 0..m {
            acc += f[r * m + c] * z[c];
        }
        u[r] = acc;
    }
}

/// Everything a chunk of samples needs, for the fixed-size loop.
struct FixedRun<'a> {
    initial: &'a Mixture,
    law: &'a InputLaw,
    laws: Option<&'a [StepLaw]>,
    clip: Option<&'a InputBounds>,
    slot: &'a [usize],
    seed: u64,
    first: usize,
}

impl FixedRun<'_> {
    /// Samples `first..first + count` for an `N`-state, `M`-input system whose column-major
    /// `A` and `B` are `ab`, recording into `outs`.
    fn run<const N: usize, const M: usize>(&self, ab: &(Vec<f64>, Vec<f64>), outs: &mut [&mut [f64]], count: usize) {
        let steps = self.slot.len() - 1;
        for s in 0..count {
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
            rng.set_stream((self.first + s) as u64);
            let mut x = [0.0; N];
            let mut zx = [0.0; N];
            self.initial.sample_into(&mut rng, &mut zx, &mut x);
            let mut record = |k: usize, x: &[f64; N]| {
                let r = self.slot[k];
                if r != usize::MAX {
                    outs[r][s * N..(s + 1) * N].copy_from_slice(x);
                }
            };
            record(0, &x);
            let mut u = [0.0; M];
            let mut z = [0.0; M];
            for k in 0..steps {
                match (self.law, self.laws) {
                    (InputLaw::Model(_), Some(l)) => draw_input(&l[k], M, &mut rng, &mut z, &mut u),
                    (InputLaw::Uniform(b), _) => b.sample_uniform_into(&mut rng, &mut u),
                    _ => unreachable!("model laws are built for the model law"),
                }
                if let Some(c) = self.clip {
                    c.clamp(&mut u);
                }
                let mut y = [0.0; N];
                dense_step::<N, M>(ab, &x, &u, &mut y);
                x = y;
                record(k + 1, &x);
            }
        }
    }
}

/// Runs the simulation. `progress(done)` is called with the number of samples finished
/// after each chunk (from worker threads, so it must be `Sync`).
pub fn simulate(
    sys: &Dynamics,
    initial: &Mixture,
    config: &PredictConfig,
    law: &InputLaw,
    mc: &MonteCarlo,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Samples, PredictError> {
    let (n, m) = (sys.n, sys.m);
    if initial.dim() != n {
        return Err(PredictError::Shape(format!("the initial state has {} dimensions, the system {n}", initial.dim())));
    }
    if mc.samples == 0 {
        return Err(PredictError::Config("at least one sample is needed".into()));
    }
    if let Some(&k) = mc.record.iter().find(|&&k| k > config.steps) {
        return Err(PredictError::Config(format!("recorded step {k} is beyond the horizon ({} steps)", config.steps)));
    }
    if mc.record.is_empty() {
        return Err(PredictError::Config("no step to record".into()));
    }
    let laws = match law {
        InputLaw::Model(h) => {
            if h.conditioner().output().len() != m {
                return Err(PredictError::Shape(format!(
                    "the human model gives {} inputs, B has {m} columns",
                    h.conditioner().output().len()
                )));
            }
            Some(model_laws(h, config, m)?)
        }
        InputLaw::Uniform(b) if b.dim() != m => {
            return Err(PredictError::Shape(format!("the input bounds have {} entries, B has {m} columns", b.dim())));
        }
        InputLaw::Uniform(_) => None,
    };
    let stepper = SparseStep::new(sys);
    let mut states: Vec<Vec<f64>> = vec![vec![0.0; mc.samples * n]; mc.record.len()];
    // Which output block, if any, records step k (a table: no search in the loop).
    let mut slot = vec![usize::MAX; config.steps + 1];
    for (r, &k) in mc.record.iter().enumerate() {
        slot[k] = r;
    }
    let one_chunk = |first: usize, outs: &mut [&mut [f64]]| {
        let count = outs[0].len() / n;
        // The paper's size (and 4 x 2) on stack arrays: the same operations in the same
        // order as the general loop below, a third fewer instructions.
        let fixed =
            FixedRun { initial, law, laws: laws.as_deref(), clip: mc.clip.as_ref(), slot: &slot, seed: mc.seed, first };
        match (&stepper.dense6, &stepper.dense4) {
            (Some(d), _) => {
                fixed.run::<6, 2>(d, outs, count);
                progress(count);
                return;
            }
            (_, Some(d)) => {
                fixed.run::<4, 2>(d, outs, count);
                progress(count);
                return;
            }
            _ => {}
        }
        let mut x = vec![0.0; n];
        let mut y = vec![0.0; n];
        let mut z = vec![0.0; n.max(m)];
        let mut u = vec![0.0; m];
        for s in 0..count {
            let mut rng = ChaCha8Rng::seed_from_u64(mc.seed);
            rng.set_stream((first + s) as u64);
            initial.sample_into(&mut rng, &mut z[..n], &mut x);
            if slot[0] != usize::MAX {
                outs[slot[0]][s * n..(s + 1) * n].copy_from_slice(&x);
            }
            // One loop per input law, so the law is not re-matched every step.
            let mut advance = |k: usize, x: &mut Vec<f64>, y: &mut Vec<f64>, u: &[f64]| {
                stepper.apply(x, u, y);
                std::mem::swap(x, y);
                let r = slot[k + 1];
                if r != usize::MAX {
                    outs[r][s * n..(s + 1) * n].copy_from_slice(x);
                }
            };
            match (law, &laws) {
                (InputLaw::Model(_), Some(l)) => {
                    for (k, step_law) in l.iter().enumerate() {
                        draw_input(step_law, m, &mut rng, &mut z[..m], &mut u);
                        if let Some(c) = &mc.clip {
                            c.clamp(&mut u);
                        }
                        advance(k, &mut x, &mut y, &u);
                    }
                }
                (InputLaw::Uniform(b), _) => {
                    for k in 0..config.steps {
                        b.sample_uniform_into(&mut rng, &mut u);
                        advance(k, &mut x, &mut y, &u);
                    }
                }
                _ => unreachable!("model laws are built for the model law"),
            }
        }
        progress(count);
    };
    run_chunks(&mut states, n, &one_chunk);
    let times = mc.record.iter().map(|&k| config.time(k)).collect();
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
