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
use rand::{Rng, RngExt, SeedableRng, TryRng};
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
/// Each row sums its `A` terms in column order, then its `B` terms, from zero: the
/// fixed-size loop adds in exactly this order too, so both give the same values.
#[derive(Debug, Clone)]
struct SparseStep {
    n: usize,
    /// `(row, col, value)` of the non-zeros of `A`, then of `B`, row-major.
    a: Vec<(usize, usize, f64)>,
    b: Vec<(usize, usize, f64)>,
}

impl SparseStep {
    fn new(sys: &Dynamics) -> Self {
        let nz = |mat: &[f64], cols: usize| {
            mat.iter().enumerate().filter(|(_, v)| **v != 0.0).map(|(i, v)| (i / cols, i % cols, *v)).collect()
        };
        SparseStep { n: sys.n, a: nz(&sys.a, sys.n), b: nz(&sys.b, sys.m) }
    }

    #[inline]
    fn apply(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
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

/// Sample `s`'s random stream: ChaCha8 (`seed`, stream `s`) read a buffer of 32 words at
/// a time. The `u64`s come out exactly as `ChaCha8Rng::next_u64` gives them (two
/// consecutive 32-bit words, little-endian, which is what `fill_bytes` writes), but a
/// draw is a load and an increment instead of the block RNG's bookkeeping. (`next_u32`
/// takes the low half of the next `u64`; nothing here draws one.)
struct Stream {
    rng: ChaCha8Rng,
    buf: [u8; 8 * STREAM_WORDS],
    pos: usize,
}

const STREAM_WORDS: usize = 32;

impl Stream {
    fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Stream { rng, buf: [0; 8 * STREAM_WORDS], pos: STREAM_WORDS }
    }

    #[inline(never)]
    fn refill(&mut self) {
        self.rng.fill_bytes(&mut self.buf);
        self.pos = 0;
    }

    #[inline(always)]
    fn next(&mut self) -> u64 {
        if self.pos >= STREAM_WORDS {
            self.refill();
        }
        let v = u64::from_le_bytes(self.buf.as_chunks::<8>().0[self.pos]);
        self.pos += 1;
        v
    }
}

/// A stream with words already read put back in front: a lane that misses the fast path
/// draws its normals through `StandardNormal` from the same words.
struct Replay<'a> {
    words: [u64; 2],
    used: usize,
    rng: &'a mut Stream,
}

impl TryRng for Replay<'_> {
    type Error = std::convert::Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok(self.try_next_u64()? as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        Ok(match self.words.get(self.used) {
            Some(&w) => {
                self.used += 1;
                w
            }
            None => self.rng.next(),
        })
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(8) {
            chunk.copy_from_slice(&self.try_next_u64()?.to_le_bytes()[..chunk.len()]);
        }
        Ok(())
    }
}

/// `rand_distr`'s `StandardNormal` is a 256-layer ziggurat: a word `w` gives the layer
/// `i = w & 0xff` and `u = 2 (1 + (w >> 12) / 2^52) - 3` in `[-1, 1)`, and
/// `x = u X[i]` is returned at once when `|x| < X[i + 1]` (about 99 % of draws). That
/// fast path is written out below for a whole group of samples at a time; any lane that
/// misses it gives its words back and draws through `StandardNormal` itself, so every
/// value is `StandardNormal`'s. The table `X` is `rand_distr`'s, read off
/// `StandardNormal` (its tables are private): a word with layer `i` and `u = 2^-10`
/// takes the fast path and returns `2^-10 X[i]` exactly. Entries not read that way are
/// `NaN`, which fails the fast-path test: layer 255 (whose test always fails) and 254
/// (whose bound is `X[255]`) always take the full path, about 0.4 % of normals. The
/// table is then checked on 4096 words against `StandardNormal` itself; should a
/// future `rand_distr` draw differently, the check fails, the table is all `NaN`, and
/// every normal takes the full path.
fn ziggurat_layers() -> &'static [f64; 257] {
    static LAYERS: std::sync::OnceLock<[f64; 257]> = std::sync::OnceLock::new();
    LAYERS.get_or_init(|| {
        /// `(w >> 12)` for `u = 2^-10`: `2 (1 + 2^-1 + 2^-11) - 3`.
        const HALF_AND_A_BIT: u64 = (1 << 51) | (1 << 41);
        struct Probe(u64, u32);
        impl TryRng for Probe {
            type Error = std::convert::Infallible;
            fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
                Ok(self.try_next_u64()? as u32)
            }
            fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
                self.1 += 1;
                // After the first word (a missed fast path), words the fast path takes.
                Ok(if self.1 == 1 { self.0 } else { (HALF_AND_A_BIT << 12) | 1 })
            }
            fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
                dst.fill(0);
                Ok(())
            }
        }
        let mut layers = [f64::NAN; 257];
        for (i, x) in layers.iter_mut().enumerate().take(255) {
            let mut probe = Probe((HALF_AND_A_BIT << 12) | i as u64, 0);
            let v: f64 = StandardNormal.sample(&mut probe);
            if probe.1 == 1 {
                *x = v * 1024.0;
            }
        }
        let mut words = Stream::new(0, 0);
        let agrees = (0..4096).all(|_| {
            let w = words.next();
            let (x, fast) = fast_normal(&layers, w);
            let mut probe = Probe(w, 0);
            let v: f64 = StandardNormal.sample(&mut probe);
            !fast || (probe.1 == 1 && v.to_bits() == x.to_bits())
        });
        if agrees { layers } else { [f64::NAN; 257] }
    })
}

/// The ziggurat's first test on word `w` (see [`ziggurat_layers`]): the value, and
/// whether it is `StandardNormal`'s draw from `w`.
#[inline(always)]
fn fast_normal(layers: &[f64; 257], w: u64) -> (f64, bool) {
    let i = (w & 0xff) as usize;
    let x = (f64::from_bits((w >> 12) | EXPONENT_ONE) - 3.0) * layers[i];
    (x, x.abs() < layers[i + 1])
}

/// `f64::from_bits(EXPONENT_ONE | m)` is `2 (1 + m / 2^52)`.
const EXPONENT_ONE: u64 = 1024 << 52;

impl TryRng for Stream {
    type Error = std::convert::Infallible;

    #[inline(always)]
    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok(self.next() as u32)
    }

    #[inline(always)]
    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        Ok(self.next())
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(8) {
            chunk.copy_from_slice(&self.next().to_le_bytes()[..chunk.len()]);
        }
        Ok(())
    }
}

/// An input law as the fixed-size loop draws it.
trait Draw<const M: usize> {
    /// Draws step `k`'s input into `u`.
    fn draw(&self, rng: &mut Stream, k: usize, u: &mut [f64; M]);

    /// Draws step `k`'s inputs of a group, sample `g` from `rngs[g]` into `u[..][g]`.
    #[inline(always)]
    fn draw_group<const G: usize>(&self, rngs: &mut [Stream; G], k: usize, u: &mut [[f64; G]; M]) {
        draw_each(self, rngs, k, u);
    }
}

/// [`Draw::draw_group`] one sample after the other.
#[inline(always)]
fn draw_each<const M: usize, const G: usize, D: Draw<M> + ?Sized>(
    law: &D,
    rngs: &mut [Stream; G],
    k: usize,
    u: &mut [[f64; G]; M],
) {
    for (g, rng) in rngs.iter_mut().enumerate() {
        let mut ug = [0.0; M];
        law.draw(rng, k, &mut ug);
        for c in 0..M {
            u[c][g] = ug[c];
        }
    }
}

/// `P(u | t_k)`: [`draw_input`]'s operations on fixed-size arrays.
struct ModelDraw<'a>(&'a [StepLaw]);

impl<const M: usize> Draw<M> for ModelDraw<'_> {
    #[inline(always)]
    fn draw(&self, rng: &mut Stream, k: usize, u: &mut [f64; M]) {
        let mut z = [0.0; M];
        draw_input(&self.0[k], M, rng, &mut z, u);
    }
}

/// The most mixture components of `P(u | t_k)` that [`FixedLaws`] holds.
const MAX_LAW: usize = 4;

/// `P(u | t_k)` for every step on fixed-size arrays: [`draw_input`]'s operations without
/// its slicing. The cumulative weights are padded with `+inf`, so counting the ones at or
/// below the target finds the component `position(|c| target < c)` does (they are
/// non-decreasing: partial sums of non-negative weights).
struct FixedLaws<const M: usize> {
    steps: Vec<FixedLaw<M>>,
}

#[derive(Clone)]
struct FixedLaw<const M: usize> {
    cumulative: [f64; MAX_LAW],
    total: f64,
    last: usize,
    means: [[f64; M]; MAX_LAW],
    factors: [[[f64; M]; M]; MAX_LAW],
}

impl<const M: usize> FixedLaw<M> {
    /// `mean + F z` of the component that `below` cumulative weights lie at or under
    /// the target (the last one when all do): [`draw_input`]'s arithmetic.
    #[inline(always)]
    fn input(&self, below: usize, z: [f64; M]) -> [f64; M] {
        let i = below.min(self.last) % MAX_LAW;
        let (mean, f) = (&self.means[i], &self.factors[i]);
        std::array::from_fn(|r| {
            let mut acc = mean[r];
            for c in 0..M {
                acc += f[r][c] * z[c];
            }
            acc
        })
    }
}

impl<const M: usize> FixedLaws<M> {
    /// `None` when a step's law has more than [`MAX_LAW`] components.
    fn new(laws: &[StepLaw]) -> Option<Self> {
        let fixed = |law: &StepLaw| {
            let len = law.cumulative.len();
            if len > MAX_LAW || len == 0 {
                return None;
            }
            let mut f = FixedLaw {
                cumulative: [f64::INFINITY; MAX_LAW],
                total: law.cumulative[len - 1],
                last: len - 1,
                means: [[0.0; M]; MAX_LAW],
                factors: [[[0.0; M]; M]; MAX_LAW],
            };
            for i in 0..len {
                f.cumulative[i] = law.cumulative[i];
                for r in 0..M {
                    f.means[i][r] = law.means[i * M + r];
                    for c in 0..M {
                        f.factors[i][r][c] = law.factors[i * M * M + r * M + c];
                    }
                }
            }
            Some(f)
        };
        Some(FixedLaws { steps: laws.iter().map(fixed).collect::<Option<_>>()? })
    }
}

impl<const M: usize> Draw<M> for FixedLaws<M> {
    /// The group's draws side by side: per sample, the words of a component choice and
    /// two normals, then the arithmetic of [`FixedLaws::draw`] lane by lane, with the
    /// normals' fast path as described at [`ziggurat_layers`].
    #[inline(always)]
    fn draw_group<const G: usize>(&self, rngs: &mut [Stream; G], k: usize, u: &mut [[f64; G]; M]) {
        if M != 2 {
            return draw_each(self, rngs, k, u);
        }
        let (law, layers) = (&self.steps[k], ziggurat_layers());
        let mut words = [[0u64; G]; 3];
        for (g, rng) in rngs.iter_mut().enumerate() {
            for w in &mut words {
                w[g] = rng.next();
            }
        }
        // `rng.random::<f64>()`: the top 53 bits times 2^-53.
        let target: [f64; G] = std::array::from_fn(|g| (1.0 / (1u64 << 53) as f64) * (words[0][g] >> 11) as f64);
        let target = target.map(|t| t * law.total);
        let mut below = [0usize; G];
        for c in law.cumulative {
            for g in 0..G {
                below[g] += usize::from(c <= target[g]);
            }
        }
        let mut z = [[0.0; G]; 2];
        let mut fast = [true; G];
        for j in 0..2 {
            for g in 0..G {
                let (x, ok) = fast_normal(layers, words[1 + j][g]);
                fast[g] &= ok;
                z[j][g] = x;
            }
        }
        for g in 0..G {
            if !fast[g] {
                let mut replay = Replay { words: [words[1][g], words[2][g]], used: 0, rng: &mut rngs[g] };
                z[0][g] = StandardNormal.sample(&mut replay);
                z[1][g] = StandardNormal.sample(&mut replay);
            }
        }
        for g in 0..G {
            let ug = law.input(below[g], std::array::from_fn(|c| z[c][g]));
            for r in 0..M {
                u[r][g] = ug[r];
            }
        }
    }

    #[inline(always)]
    fn draw(&self, rng: &mut Stream, k: usize, u: &mut [f64; M]) {
        let law = &self.steps[k];
        let target: f64 = rng.random::<f64>() * law.total;
        // Branch-free: the component is random, so a search would mispredict.
        let mut below = 0;
        for c in law.cumulative {
            below += usize::from(c <= target);
        }
        let mut z = [0.0; M];
        for zj in &mut z {
            *zj = StandardNormal.sample(rng);
        }
        *u = law.input(below, z);
    }
}

/// Uniform in the bounds.
struct UniformDraw<'a>(&'a InputBounds);

impl<const M: usize> Draw<M> for UniformDraw<'_> {
    #[inline(always)]
    fn draw(&self, rng: &mut Stream, _k: usize, u: &mut [f64; M]) {
        self.0.sample_uniform_into(rng, u);
    }
}

/// Samples advanced side by side by the fixed-size loop, their states stored
/// coordinate-major (`x[i][g]`), so that each term of the sparse step is one vector
/// operation on the whole group and the samples' chains of dependent multiply-adds
/// overlap. Every sample still performs exactly its own operations in its own order,
/// so the grouping changes no result.
const GROUP: usize = 8;

/// Room for the state and the input side by side in the fixed-size loop, and a last
/// slot that stays zero: the padding terms read it. A power of two, so that the
/// bounds-check-free index `col % STACKED` is a mask.
const STACKED: usize = 16;
const ZERO_SLOT: usize = STACKED - 1;

/// The fixed-size loop's step: row `r` of `[A B]` as `W` terms (a column of the stacked
/// `[x; u]`, a value), its non-zeros in [`SparseStep`]'s order and then zero terms on
/// the always-zero slot. A zero term adds `0 x 0 = +0` to a partial sum that is never
/// `-0` (it starts at `+0`, and round-to-nearest turns an exact cancellation into
/// `+0`), so it changes nothing, even for a state that overflowed to infinity: the rows
/// equal [`SparseStep::apply`]'s. Each row sums in registers, where the
/// sparse loop's read-modify-write of the output waits on the previous store.
#[derive(Debug, Clone)]
struct Rows<const N: usize, const W: usize> {
    col: [[usize; W]; N],
    value: [[f64; W]; N],
}

impl<const N: usize, const W: usize> Rows<N, W> {
    /// `None` when a row has more than `W` non-zeros.
    fn new(step: &SparseStep) -> Option<Self> {
        let mut rows = Rows { col: [[ZERO_SLOT; W]; N], value: [[0.0; W]; N] };
        let mut len = [0; N];
        let a = step.a.iter().map(|&(r, c, v)| (r, c, v));
        let b = step.b.iter().map(|&(r, c, v)| (r, N + c, v));
        // Per row, `A`'s terms (column order) then `B`'s: the sparse loop's order.
        for (r, c, v) in a.chain(b) {
            if len[r] == W || c >= ZERO_SLOT {
                return None;
            }
            (rows.col[r][len[r]], rows.value[r][len[r]]) = (c, v);
            len[r] += 1;
        }
        Some(rows)
    }

    /// `x <- A x + B u` on the stacked `xu = [x; u]` of a group.
    #[inline(always)]
    fn apply<const G: usize>(&self, xu: &mut [[f64; G]; STACKED]) {
        let mut next = [[0.0; G]; N];
        for r in 0..N {
            let mut acc = [0.0; G];
            for w in 0..W {
                let (v, src) = (self.value[r][w], &xu[self.col[r][w] % STACKED]);
                for g in 0..G {
                    acc[g] += v * src[g];
                }
            }
            next[r] = acc;
        }
        xu[..N].copy_from_slice(&next);
    }
}

/// Everything a chunk of samples needs, for the fixed-size loop.
#[derive(Clone, Copy)]
struct FixedRun<'a> {
    initial: &'a Mixture,
    clip: Option<&'a InputBounds>,
    slot: &'a [usize],
    seed: u64,
    first: usize,
}

impl FixedRun<'_> {
    /// Samples `first..first + count` of an `N`-state, `M`-input system, recording into
    /// `outs`.
    #[inline(always)]
    fn run<const N: usize, const M: usize, const W: usize>(
        &self,
        rows: &Rows<N, W>,
        outs: &mut [&mut [f64]],
        count: usize,
        law: &impl Draw<M>,
    ) {
        let whole = count / GROUP * GROUP;
        for s in (0..whole).step_by(GROUP) {
            self.run_group::<N, M, W, GROUP>(rows, outs, s, law);
        }
        for s in whole..count {
            self.run_group::<N, M, W, 1>(rows, outs, s, law);
        }
    }

    /// Samples `first + s..first + s + G`, in lockstep.
    #[inline(always)]
    fn run_group<const N: usize, const M: usize, const W: usize, const G: usize>(
        &self,
        rows: &Rows<N, W>,
        outs: &mut [&mut [f64]],
        s: usize,
        law: &impl Draw<M>,
    ) {
        let mut rngs: [Stream; G] = std::array::from_fn(|g| Stream::new(self.seed, (self.first + s + g) as u64));
        let mut xu = [[0.0; G]; STACKED];
        for (g, rng) in rngs.iter_mut().enumerate() {
            let (mut z, mut x0) = ([0.0; N], [0.0; N]);
            self.initial.sample_into(rng, &mut z, &mut x0);
            for i in 0..N {
                xu[i][g] = x0[i];
            }
        }
        let mut record = |k: usize, xu: &[[f64; G]; STACKED]| {
            let r = self.slot[k];
            if r != usize::MAX {
                for g in 0..G {
                    for i in 0..N {
                        outs[r][(s + g) * N + i] = xu[i][g];
                    }
                }
            }
        };
        record(0, &xu);
        for k in 0..self.slot.len() - 1 {
            let mut u = [[0.0; G]; M];
            law.draw_group(&mut rngs, k, &mut u);
            if let Some(c) = self.clip {
                for g in 0..G {
                    let mut ug: [f64; M] = std::array::from_fn(|r| u[r][g]);
                    c.clamp(&mut ug);
                    for r in 0..M {
                        u[r][g] = ug[r];
                    }
                }
            }
            xu[N..N + M].copy_from_slice(&u);
            rows.apply(&mut xu);
            record(k + 1, &xu);
        }
    }

    /// [`FixedRun::run`] with the draw of `law` and the narrowest rows that hold `[A B]`,
    /// under `pulp`'s runtime CPU dispatch (the group's operations compile for AVX2
    /// where the CPU has it: the same IEEE operations, so the same bits, on every
    /// path). `false` when no fixed-size loop fits.
    fn run_law<const N: usize, const M: usize>(
        &self,
        step: &SparseStep,
        outs: &mut [&mut [f64]],
        count: usize,
        law: &InputLaw,
        laws: Option<&[StepLaw]>,
    ) -> bool {
        macro_rules! with_width {
            ($($w:literal)*) => {
                $(
                    if let Some(rows) = Rows::<N, $w>::new(step) {
                        let fixed_laws = laws.and_then(FixedLaws::<M>::new);
                        match (law, laws) {
                            (InputLaw::Model(_), Some(_)) if fixed_laws.is_some() => pulp::Arch::new()
                                .dispatch(Chunk::<N, M, $w, _> { run: self, rows: &rows, outs, count, law: fixed_laws.as_ref().expect("checked") }),
                            (InputLaw::Model(_), Some(l)) => pulp::Arch::new()
                                .dispatch(Chunk::<N, M, $w, _> { run: self, rows: &rows, outs, count, law: &ModelDraw(l) }),
                            // Clipping is for model-drawn inputs; uniform ones are in bounds.
                            (InputLaw::Uniform(b), _) => pulp::Arch::new().dispatch(Chunk::<N, M, $w, _> {
                                run: &FixedRun { clip: None, ..*self },
                                rows: &rows,
                                outs,
                                count,
                                law: &UniformDraw(b),
                            }),
                            _ => unreachable!("model laws are built for the model law"),
                        }
                        return true;
                    }
                )*
            };
        }
        with_width!(2 3 4 8);
        false
    }
}

/// A chunk of the fixed-size loop as a `pulp` operation.
struct Chunk<'a, 'b, const N: usize, const M: usize, const W: usize, D> {
    run: &'a FixedRun<'a>,
    rows: &'a Rows<N, W>,
    outs: &'a mut [&'b mut [f64]],
    count: usize,
    law: &'a D,
}

impl<const N: usize, const M: usize, const W: usize, D: Draw<M>> pulp::WithSimd for Chunk<'_, '_, N, M, W, D> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.run.run::<N, M, W>(self.rows, self.outs, self.count, self.law);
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
    simulate_with(sys, initial, config, law, mc, progress, false)
}

/// [`simulate`], optionally forcing the general loop (for testing the fixed-size one).
fn simulate_with(
    sys: &Dynamics,
    initial: &Mixture,
    config: &PredictConfig,
    law: &InputLaw,
    mc: &MonteCarlo,
    progress: &(dyn Fn(usize) + Sync),
    general: bool,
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
        // The paper's size (and 4 x 2) on stack arrays, a group of samples at a time: the
        // same operations in the same order as the general loop below.
        let fixed = FixedRun { initial, clip: mc.clip.as_ref(), slot: &slot, seed: mc.seed, first };
        let done = match (n, m, general) {
            (6, 2, false) => fixed.run_law::<6, 2>(&stepper, outs, count, law, laws.as_deref()),
            (4, 2, false) => fixed.run_law::<4, 2>(&stepper, outs, count, law, laws.as_deref()),
            _ => false,
        };
        if done {
            progress(count);
            return;
        }
        let mut x = vec![0.0; n];
        let mut y = vec![0.0; n];
        let mut z = vec![0.0; n.max(m)];
        let mut u = vec![0.0; m];
        for s in 0..count {
            let mut rng = Stream::new(mc.seed, (first + s) as u64);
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

#[cfg(test)]
mod tests {
    use super::*;
    use hilcps_dynamics::Scenario;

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
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json");
        let model = Mixture::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let mut scn = Scenario::paper_default();
        scn.horizon = 0.6;
        let (sys, config) = crate::scenario::setup(&scn).unwrap();
        let record = vec![0, 3, config.steps];
        let laws = [
            (InputLaw::Model(HumanModel::new(&model, 0, sys.m).unwrap()), None),
            (InputLaw::Model(HumanModel::new(&model, 0, sys.m).unwrap()), Some(InputBounds::paper())),
            (InputLaw::Uniform(InputBounds::paper()), None),
            (
                InputLaw::Uniform(InputBounds::paper()),
                Some(InputBounds::new(vec![-0.01, 0.0], vec![0.01, 1.0]).unwrap()),
            ),
        ];
        for (law, clip) in laws {
            // The second chunk holds a whole group and a partial one.
            let mc = MonteCarlo { samples: CHUNK + 13, seed: 11, record: record.clone(), clip };
            let run = |general| simulate_with(&sys, &scn.initial, &config, &law, &mc, &|_| {}, general).unwrap();
            let (fixed, general) = (run(false), run(true));
            assert!(fixed.states.iter().flatten().all(|v| v.is_finite()));
            assert_eq!(fixed, general);
        }
    }

    /// The same for a 4-state, 2-input system (the other fixed size).
    #[test]
    fn the_fixed_size_loop_equals_the_general_loop_for_four_states() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/model_m3.json");
        let model = Mixture::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let a = vec![1.0, 0.04, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.04, 0.0, 0.0, 0.0, 0.95];
        let b = vec![0.0, 0.0, 0.04, 0.0, 0.0, 0.0, 0.0, 0.04];
        let sys = Dynamics::new(4, 2, a, b).unwrap();
        let config = PredictConfig { dt: 0.04, start_time: 0.0, steps: 20, max_components: 8, danger_zone: None };
        let cov: Vec<f64> = (0..16).map(|i| if i % 5 == 0 { 0.1 } else { 0.0 }).collect();
        let x0 = Mixture::single(gmm_core::Gaussian::new(vec![0.0, 1.0, 0.0, 0.5], cov).unwrap());
        let law = InputLaw::Model(HumanModel::new(&model, 0, 2).unwrap());
        let mc = MonteCarlo { samples: 101, seed: 2, record: vec![0, 20], clip: Some(InputBounds::paper()) };
        let run = |general| simulate_with(&sys, &x0, &config, &law, &mc, &|_| {}, general).unwrap();
        assert_eq!(run(false), run(true));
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
