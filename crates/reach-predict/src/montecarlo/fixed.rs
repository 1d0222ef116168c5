//! The fixed-size loop: groups of eight samples of a 6 x 2 or 4 x 2 system advanced side
//! by side on stack arrays, with the same operations in the same order as the general
//! loop (so the same values).

use super::laws::{StepLaw, draw_input};
use super::stream::{Replay, Stream, fast_normal, ziggurat_layers};
use super::{InputLaw, SparseRows};
use gmm_core::Mixture;
use hilcps_dynamics::InputBounds;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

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
/// `[x; u]`, a value), its non-zeros in [`SparseRows`]' order and then zero terms on
/// the always-zero slot. A zero term adds `0 x 0 = +0` to a partial sum that is never
/// `-0` (it starts at `+0`, and round-to-nearest turns an exact cancellation into
/// `+0`), so it changes nothing, even for a state that overflowed to infinity: the rows
/// equal [`SparseRows::apply`]'s. Each row sums in registers, where the
/// sparse loop's read-modify-write of the output waits on the previous store.
#[derive(Debug, Clone)]
struct Rows<const N: usize, const W: usize> {
    col: [[usize; W]; N],
    value: [[f64; W]; N],
}

impl<const N: usize, const W: usize> Rows<N, W> {
    /// `None` when a row has more than `W` non-zeros.
    fn new(sparse: &SparseRows) -> Option<Self> {
        let mut rows = Rows { col: [[ZERO_SLOT; W]; N], value: [[0.0; W]; N] };
        for (r, terms) in sparse.rows.iter().enumerate() {
            if terms.len() > W {
                return None;
            }
            for (w, &(c, v)) in terms.iter().enumerate() {
                if c >= ZERO_SLOT {
                    return None;
                }
                (rows.col[r][w], rows.value[r][w]) = (c, v);
            }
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
pub(super) struct FixedRun<'a> {
    pub(super) initial: &'a Mixture,
    pub(super) clip: Option<&'a InputBounds>,
    pub(super) slot: &'a [usize],
    pub(super) seed: u64,
    pub(super) first: usize,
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
    pub(super) fn run_law<const N: usize, const M: usize>(
        &self,
        sparse: &SparseRows,
        outs: &mut [&mut [f64]],
        count: usize,
        law: &InputLaw,
        laws: Option<&[StepLaw]>,
    ) -> bool {
        macro_rules! with_width {
            ($($w:literal)*) => {
                $(
                    if let Some(rows) = Rows::<N, $w>::new(sparse) {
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
