//! The analytic prediction: a Gaussian-mixture state pushed through `x' = A x + B u`
//! with the human model's inputs, reduced to the cap (eqs. 11-18 of the paper).
//!
//! Two input processes, one engine over flat component buffers:
//! - **independent** (the paper's): each step convolves the `L` state components with
//!   the `M` components of `P(u | t_k)`, giving `M L` (eq. 16), then reduces;
//! - **latent**: the state is augmented with the process's latent state `h`, and each
//!   step is one linear-Gaussian map of `[x; h]`, so the component count stays what it
//!   was at the start (reduced once to the cap) and every step is exact.

use crate::error::PredictError;
use crate::human::{HumanModel, Moments};
use crate::params::ValidPredictParams;
use gmm_core::linalg::{congruence, mat_vec};
use gmm_core::region::box_probability_raw;
use gmm_core::{Mixture, ReduceOptions, Reducer};
use gmr::{Conditional, InputProcess, LatentProcess};
use hilcps_dynamics::LinearSystem;

/// One predicted step, as [`Predictor::predict`] collects it.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictedStep {
    /// Step index.
    pub k: usize,
    /// Its time `t_k`.
    pub t: f64,
    /// The state distribution at `t_k` (the system's state; a latent process's state is
    /// marginalised out).
    pub mixture: Mixture,
    /// Mass in the danger zone, when one is configured.
    pub collision_probability: Option<f64>,
}

/// One step of a running prediction, borrowed from the predictor's buffers: the
/// mixture over the (augmented) state, flat, and its danger-zone mass.
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    /// Step index.
    pub k: usize,
    /// Its time `t_k`.
    pub t: f64,
    /// The dimension of each component: the system's state, then the latent state.
    pub dim: usize,
    /// The system's state dimension `n` (the first `n` coordinates).
    pub state_dim: usize,
    /// Component weights.
    pub weights: &'a [f64],
    /// Component means, `len x dim`.
    pub means: &'a [f64],
    /// Component covariances, `len x dim x dim`.
    pub covs: &'a [f64],
    /// Mass in the danger zone, when one is configured.
    pub collision_probability: Option<f64>,
}

impl StepView<'_> {
    /// The state distribution (the first `state_dim` coordinates) as a [`Mixture`].
    pub fn state_mixture(&self) -> Result<Mixture, PredictError> {
        let full = Mixture::from_flat(self.dim, self.weights, self.means, self.covs)?;
        if self.dim == self.state_dim {
            return Ok(full);
        }
        let dims: Vec<usize> = (0..self.state_dim).collect();
        Ok(full.marginal(&dims)?)
    }
}

/// Flat storage of a mixture being propagated.
#[derive(Debug, Clone, Default)]
pub(crate) struct Flat {
    pub weights: Vec<f64>,
    pub means: Vec<f64>,
    pub covs: Vec<f64>,
}

impl Flat {
    fn copy_from(&mut self, other: &Flat) {
        self.weights.clone_from(&other.weights);
        self.means.clone_from(&other.means);
        self.covs.clone_from(&other.covs);
    }
}

/// The independent process's per-step buffers.
#[derive(Debug, Clone)]
struct IndependentStep {
    /// `B S_i B^T` of each input component (constant in t: GMR covariances are).
    b_cov_b: Vec<f64>,
    cond: Conditional,
    /// `B mu_i(t_k)`.
    bu: Vec<f64>,
    /// `A mu_j` and `A S_j A^T` of the current components.
    a_mean: Vec<f64>,
    a_cov_a: Vec<f64>,
}

/// The latent process's per-step buffers: `z' = T z + b + N(0, Q)` over `z = [x; h]`.
#[derive(Debug, Clone)]
struct LatentStep {
    process: LatentProcess,
    moments: Moments,
    /// `T` and `Q` (`N x N`), `b` (`N`).
    transition: Vec<f64>,
    noise: Vec<f64>,
    offset: Vec<f64>,
    /// `C(t)` (`m x p`), the white part's sd (`m`), `F` and `Q_h` (`p x p`).
    obs: Vec<f64>,
    white: Vec<f64>,
    latent_f: Vec<f64>,
    latent_q: Vec<f64>,
    /// `B S(t)` (`n x m`) and `B S(t) C(t)` (`n x p`).
    bs: Vec<f64>,
    bsc: Vec<f64>,
}

#[derive(Debug, Clone)]
enum Engine {
    Independent(IndependentStep),
    Latent(Box<LatentStep>),
}

/// The propagation engine. After the first run it allocates nothing: every buffer is
/// sized for the largest mixture a step can hold and reused. Every [`Predictor::run`]
/// starts again from the initial state.
#[derive(Debug, Clone)]
pub struct Predictor {
    sys: LinearSystem,
    human: HumanModel,
    params: ValidPredictParams,
    engine: Engine,
    /// The dimension of a component: the state's, then the latent state's.
    dim: usize,
    reducer: Reducer,
    /// The initial (augmented, reduced) mixture every run starts from.
    initial: Flat,
    cur: Flat,
    next: Flat,
    tmp: Vec<f64>,
}

impl Predictor {
    /// Sets up a prediction from `initial`, a mixture over the system's state (any
    /// positive semi-definite covariances, including a point mass). With a latent input
    /// process the latent state starts from the process's initial distribution.
    pub fn new(
        sys: &LinearSystem,
        human: &HumanModel,
        params: &ValidPredictParams,
        initial: &Mixture,
    ) -> Result<Self, PredictError> {
        let (n, m) = (sys.state_dim(), sys.input_dim());
        if initial.dim() != n {
            return Err(PredictError::Shape(format!(
                "the initial state has {} dimensions, the system {n}",
                initial.dim()
            )));
        }
        if human.inputs() != m {
            return Err(PredictError::Shape(format!(
                "the human model gives {} inputs, B has {m} columns",
                human.inputs()
            )));
        }
        if let Some(z) = &params.danger_zone {
            z.check_dim(n).map_err(|e| PredictError::Config(format!("danger zone: {e}")))?;
        }
        let p = human.latent_dim();
        let dim = n + p;
        let joint = match human.process() {
            InputProcess::Independent => initial.clone(),
            InputProcess::Latent(process) => {
                // The latent state's prior (one component a training trial, for a kernel
                // prior) is capped on its own first: with a single state component the
                // merges are the same as over the joint (the state blocks are equal and
                // cancel in every cost), at a fraction of the dimension.
                let latent = process.initial()?;
                let latent =
                    if latent.len() > params.max_components { latent.reduce(params.max_components)? } else { latent };
                augment(initial, &latent)?
            }
        };
        let big_m = match human.process() {
            InputProcess::Independent => human.conditioner().len(),
            InputProcess::Latent(_) => 1,
        };
        // Buffers for the largest mixture a step can produce: the cap (or, without an
        // effective cap, the unreduced count L M^K) times M.
        let steps = params.grid().steps;
        let reachable = (0..steps).fold(joint.len(), |c, _| c.saturating_mul(big_m));
        let cap = params.max_components.min(reachable).max(joint.len().min(params.max_components)).max(1);
        let room = cap.max(joint.len()).saturating_mul(big_m);
        if room.saturating_mul(dim * dim) > 1 << 28 {
            return Err(PredictError::Config(format!(
                "up to {room} components of dimension {dim} would not fit in memory: lower max_components or the horizon"
            )));
        }
        let mut reducer = Reducer::new(dim);
        let mut start =
            Flat { weights: joint.weights().to_vec(), means: joint.flat_means(), covs: joint.flat_covariances() };
        if start.weights.len() > params.max_components {
            let options = ReduceOptions::new(params.max_components);
            reducer.reduce_flat(&mut start.weights, &mut start.means, &mut start.covs, &options)?;
        }
        let engine = match human.process() {
            InputProcess::Independent => {
                let mut b_cov_b = vec![0.0; big_m * n * n];
                let mut tmp = vec![0.0; n * n.max(m)];
                for (i, s) in human.conditioner().covariances().enumerate() {
                    congruence(sys.b(), n, m, s, &mut tmp, &mut b_cov_b[i * n * n..(i + 1) * n * n]);
                }
                Engine::Independent(IndependentStep {
                    b_cov_b,
                    cond: human.conditioner().condition_flat(&[params.grid().start_time])?,
                    bu: vec![0.0; big_m * n],
                    a_mean: vec![0.0; room * n],
                    a_cov_a: vec![0.0; room * n * n],
                })
            }
            InputProcess::Latent(process) => {
                let mut latent_f = vec![0.0; p * p];
                let mut latent_q = vec![0.0; p * p];
                process.transition_into(params.grid().dt, &mut latent_f, &mut latent_q);
                Engine::Latent(Box::new(LatentStep {
                    process: (**process).clone(),
                    moments: Moments::new(human)?,
                    transition: vec![0.0; dim * dim],
                    noise: vec![0.0; dim * dim],
                    offset: vec![0.0; dim],
                    obs: vec![0.0; m * p],
                    white: vec![0.0; m],
                    latent_f,
                    latent_q,
                    bs: vec![0.0; n * m],
                    bsc: vec![0.0; n * p],
                }))
            }
        };
        let buffers = |c: usize| Flat {
            weights: Vec::with_capacity(c),
            means: Vec::with_capacity(c * dim),
            covs: Vec::with_capacity(c * dim * dim),
        };
        Ok(Predictor {
            sys: sys.clone(),
            human: human.clone(),
            params: params.clone(),
            engine,
            dim,
            reducer,
            cur: buffers(room),
            next: buffers(room),
            initial: start,
            tmp: vec![0.0; dim * dim.max(m)],
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ValidPredictParams {
        &self.params
    }

    /// The dimension of a component (the state's plus the latent state's).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The number of components the prediction starts from (after the cap).
    pub fn initial_len(&self) -> usize {
        self.initial.weights.len()
    }

    /// Runs `K` steps from the initial state, calling `visit` for k = 0..=K with the
    /// flat mixture (no allocation between calls). Each call starts afresh.
    pub fn run(
        &mut self,
        mut visit: impl FnMut(&StepView<'_>) -> Result<(), PredictError>,
    ) -> Result<(), PredictError> {
        self.cur.copy_from(&self.initial);
        let grid = *self.params.grid();
        for k in 0..=grid.steps {
            let t = grid.time(k);
            let view = StepView {
                k,
                t,
                dim: self.dim,
                state_dim: self.sys.state_dim(),
                weights: &self.cur.weights,
                means: &self.cur.means,
                covs: &self.cur.covs,
                collision_probability: self.collision(),
            };
            visit(&view)?;
            if k < grid.steps {
                self.step(t)?;
            }
        }
        Ok(())
    }

    /// Runs the prediction and collects every step's state distribution.
    pub fn predict(&mut self) -> Result<Vec<PredictedStep>, PredictError> {
        let mut out = Vec::with_capacity(self.params.grid().steps + 1);
        self.run(|v| {
            out.push(PredictedStep {
                k: v.k,
                t: v.t,
                mixture: v.state_mixture()?,
                collision_probability: v.collision_probability,
            });
            Ok(())
        })?;
        Ok(out)
    }

    /// The danger-zone mass of the current mixture.
    fn collision(&self) -> Option<f64> {
        let zone = self.params.danger_zone.as_ref()?;
        let d = self.dim;
        let mut total = 0.0;
        for (c, w) in self.cur.weights.iter().enumerate() {
            let (m, s) = (&self.cur.means[c * d..(c + 1) * d], &self.cur.covs[c * d * d..(c + 1) * d * d]);
            total += w * box_probability_raw(m, s, d, zone).probability;
        }
        Some(total.clamp(0.0, 1.0))
    }

    /// One step from `t_k`.
    fn step(&mut self, t: f64) -> Result<(), PredictError> {
        match &mut self.engine {
            Engine::Independent(e) => {
                independent_step(&self.sys, &self.human, e, &self.cur, &mut self.next, &mut self.tmp, t)?
            }
            Engine::Latent(e) => latent_step(&self.sys, &self.human, e, &self.cur, &mut self.next, &mut self.tmp, t)?,
        }
        if self.next.weights.len() > self.params.max_components {
            let options = ReduceOptions::new(self.params.max_components);
            let next = &mut self.next;
            self.reducer.reduce_flat(&mut next.weights, &mut next.means, &mut next.covs, &options)?;
        }
        std::mem::swap(&mut self.cur, &mut self.next);
        Ok(())
    }
}

/// The state mixture beside the latent one: every pair of components, covariances
/// block-diagonal (the state and the input process start independent).
pub(crate) fn augment(state: &Mixture, latent: &Mixture) -> Result<Mixture, PredictError> {
    let (n, p) = (state.dim(), latent.dim());
    let d = n + p;
    let (mut weights, mut means, mut covs) = (Vec::new(), Vec::new(), Vec::new());
    for (ws, gs) in state.weights().iter().zip(state.components()) {
        for (wl, gl) in latent.weights().iter().zip(latent.components()) {
            weights.push(ws * wl);
            means.extend_from_slice(gs.mean());
            means.extend_from_slice(gl.mean());
            let start = covs.len();
            covs.resize(start + d * d, 0.0);
            let c = &mut covs[start..];
            for i in 0..n {
                c[i * d..i * d + n].copy_from_slice(&gs.covariance()[i * n..(i + 1) * n]);
            }
            for i in 0..p {
                c[(n + i) * d + n..(n + i) * d + d].copy_from_slice(&gl.covariance()[i * p..(i + 1) * p]);
            }
        }
    }
    Ok(Mixture::from_flat(d, &weights, &means, &covs)?)
}

/// Eq. 16: component `(i, j)` at index `i L + j`, as the paper orders its double sum.
fn independent_step(
    sys: &LinearSystem,
    human: &HumanModel,
    e: &mut IndependentStep,
    cur: &Flat,
    next: &mut Flat,
    tmp: &mut [f64],
    t: f64,
) -> Result<(), PredictError> {
    let (n, m) = (sys.state_dim(), sys.input_dim());
    human.conditioner().condition_into(&[t], &mut tmp[..1], &mut e.cond)?;
    let big_m = e.cond.weights.len();
    for i in 0..big_m {
        mat_vec(sys.b(), n, m, &e.cond.means[i * m..(i + 1) * m], &mut e.bu[i * n..(i + 1) * n]);
    }
    let l = cur.weights.len();
    for j in 0..l {
        let (mu, s) = (&cur.means[j * n..(j + 1) * n], &cur.covs[j * n * n..(j + 1) * n * n]);
        mat_vec(sys.a(), n, n, mu, &mut e.a_mean[j * n..(j + 1) * n]);
        congruence(sys.a(), n, n, s, tmp, &mut e.a_cov_a[j * n * n..(j + 1) * n * n]);
    }
    next.weights.clear();
    next.means.clear();
    next.covs.clear();
    for i in 0..big_m {
        for j in 0..l {
            next.weights.push(e.cond.weights[i] * cur.weights[j]);
            for r in 0..n {
                next.means.push(e.a_mean[j * n + r] + e.bu[i * n + r]);
            }
            for k in 0..n * n {
                next.covs.push(e.a_cov_a[j * n * n + k] + e.b_cov_b[i * n * n + k]);
            }
        }
    }
    Ok(())
}

/// `[x; h]' = T [x; h] + b + N(0, Q)`: `x' = A x + B S C h + B m`, `h' = F h`, the
/// noise `B S diag(white)^2 S^T B^T` on `x` and `Q_h` on `h`.
fn latent_step(
    sys: &LinearSystem,
    human: &HumanModel,
    e: &mut LatentStep,
    cur: &Flat,
    next: &mut Flat,
    tmp: &mut [f64],
    t: f64,
) -> Result<(), PredictError> {
    let (n, m) = (sys.state_dim(), sys.input_dim());
    let p = e.process.latent_dim();
    let d = n + p;
    e.moments.at(human, t)?;
    e.process.observation_into(t, &mut e.obs, &mut e.white);
    let (a, b) = (sys.a(), sys.b());
    // B S (n x m), then B S C (n x p).
    for r in 0..n {
        for c in 0..m {
            e.bs[r * m + c] = (0..m).map(|k| b[r * m + k] * e.moments.chol[k * m + c]).sum();
        }
        for c in 0..p {
            e.bsc[r * p + c] = (0..m).map(|k| e.bs[r * m + k] * e.obs[k * p + c]).sum();
        }
    }
    e.transition.fill(0.0);
    e.noise.fill(0.0);
    for r in 0..n {
        e.transition[r * d..r * d + n].copy_from_slice(&a[r * n..(r + 1) * n]);
        e.transition[r * d + n..(r + 1) * d].copy_from_slice(&e.bsc[r * p..(r + 1) * p]);
        e.offset[r] = (0..m).map(|k| b[r * m + k] * e.moments.mean[k]).sum();
        for c in 0..=r {
            let v: f64 = (0..m).map(|k| e.bs[r * m + k] * e.white[k] * e.white[k] * e.bs[c * m + k]).sum();
            e.noise[r * d + c] = v;
            e.noise[c * d + r] = v;
        }
    }
    for i in 0..p {
        e.transition[(n + i) * d + n..(n + i) * d + d].copy_from_slice(&e.latent_f[i * p..(i + 1) * p]);
        e.noise[(n + i) * d + n..(n + i) * d + d].copy_from_slice(&e.latent_q[i * p..(i + 1) * p]);
        e.offset[n + i] = 0.0;
    }
    let l = cur.weights.len();
    next.weights.clear();
    next.weights.extend_from_slice(&cur.weights);
    next.means.resize(l * d, 0.0);
    next.covs.resize(l * d * d, 0.0);
    for j in 0..l {
        let out = &mut next.means[j * d..(j + 1) * d];
        mat_vec(&e.transition, d, d, &cur.means[j * d..(j + 1) * d], out);
        for (o, b) in out.iter_mut().zip(&e.offset) {
            *o += b;
        }
        let cov = &mut next.covs[j * d * d..(j + 1) * d * d];
        congruence(&e.transition, d, d, &cur.covs[j * d * d..(j + 1) * d * d], tmp, cov);
        for (c, q) in cov.iter_mut().zip(&e.noise) {
            *c += q;
        }
    }
    Ok(())
}
