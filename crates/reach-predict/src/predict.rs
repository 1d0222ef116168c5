//! The analytic prediction: a Gaussian-mixture state pushed through `x' = A x + B u`
//! with the human model's `P(u | t_k)`, reduced each step (eqs. 11-18 of the paper).

use crate::error::PredictError;
use gmm_core::region::box_probability_raw;
use gmm_core::{BoxRegion, Mixture, ReduceOptions, Reducer};
use gmr::Conditioner;

/// A linear system `x' = A x + B u` in flat row-major form (`A`: n x n, `B`: n x m).
#[derive(Debug, Clone, PartialEq)]
pub struct Dynamics {
    /// State dimension `n`.
    pub n: usize,
    /// Input dimension `m`.
    pub m: usize,
    /// `A`, row-major `n x n`.
    pub a: Vec<f64>,
    /// `B`, row-major `n x m`.
    pub b: Vec<f64>,
}

impl Dynamics {
    /// Checks shapes and finiteness.
    pub fn new(n: usize, m: usize, a: Vec<f64>, b: Vec<f64>) -> Result<Self, PredictError> {
        if n == 0 || m == 0 || a.len() != n * n || b.len() != n * m {
            return Err(PredictError::Shape(format!(
                "A must be {n}x{n} and B {n}x{m} (got {} and {} entries)",
                a.len(),
                b.len()
            )));
        }
        if a.iter().chain(&b).any(|v| !v.is_finite()) {
            return Err(PredictError::NonFinite("system matrices".into()));
        }
        Ok(Dynamics { n, m, a, b })
    }
}

/// What to predict: the time grid and the component cap.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictConfig {
    /// Step length (s).
    pub dt: f64,
    /// Time of step 0 (s since the obstacle appeared); `t_k = start_time + k dt`.
    pub start_time: f64,
    /// Number of steps `K` (the prediction covers k = 0..=K).
    pub steps: usize,
    /// At most this many components after each step (Runnalls' reduction).
    pub max_components: usize,
    /// The danger zone over state dimensions; `None` means no collision probability.
    pub danger_zone: Option<BoxRegion>,
}

impl PredictConfig {
    fn validate(&self, n: usize) -> Result<(), PredictError> {
        if !(self.dt > 0.0) || !self.dt.is_finite() {
            return Err(PredictError::Config(format!("dt must be positive and finite, got {}", self.dt)));
        }
        if !self.start_time.is_finite() {
            return Err(PredictError::Config("start_time is not finite".into()));
        }
        if self.max_components == 0 {
            return Err(PredictError::Config("max_components must be at least 1".into()));
        }
        if let Some(z) = &self.danger_zone {
            z.check_dim(n).map_err(|e| PredictError::Config(format!("danger zone: {e}")))?;
        }
        Ok(())
    }

    /// The time of step `k`, computed (not accumulated).
    pub fn time(&self, k: usize) -> f64 {
        self.start_time + k as f64 * self.dt
    }
}

/// One predicted step.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictedStep {
    /// Step index.
    pub k: usize,
    /// Its time `t_k`.
    pub t: f64,
    /// The state distribution at `t_k`.
    pub mixture: Mixture,
    /// Mass in the danger zone, when one is configured.
    pub collision_probability: Option<f64>,
}

/// The human input model: a joint mixture over `[t, u]` conditioned on time.
#[derive(Debug, Clone)]
pub struct HumanModel {
    gmr: Conditioner,
}

impl HumanModel {
    /// From a joint mixture whose dimension `time_dim` is time and whose other
    /// dimensions, in order, are the system's inputs.
    pub fn new(joint: &Mixture, time_dim: usize, inputs: usize) -> Result<Self, PredictError> {
        if joint.dim() != inputs + 1 {
            return Err(PredictError::Shape(format!(
                "the human model has {} dimensions but the system has {inputs} inputs (+1 for time expected)",
                joint.dim()
            )));
        }
        let gmr = Conditioner::new(joint, &[time_dim])?;
        Ok(HumanModel { gmr })
    }

    /// The conditioner (for example, to clamp time to the training range).
    pub fn conditioner(&self) -> &Conditioner {
        &self.gmr
    }

    /// Replaces the conditioner (for example, one with clamping).
    pub fn with_conditioner(gmr: Conditioner) -> Self {
        HumanModel { gmr }
    }
}

/// Flat storage of a mixture being propagated.
#[derive(Debug, Clone, Default)]
struct Flat {
    weights: Vec<f64>,
    means: Vec<f64>,
    covs: Vec<f64>,
}

/// The propagation engine. After the first step it allocates nothing: every buffer is
/// sized for `max_components x M` components and reused.
#[derive(Debug, Clone)]
pub struct Predictor {
    sys: Dynamics,
    human: HumanModel,
    config: PredictConfig,
    /// `B S_i B^T` of each input component (constant in t: GMR covariances are).
    b_cov_b: Vec<f64>,
    reducer: Reducer,
    cur: Flat,
    next: Flat,
    /// `A mu_j` and `A S_j A^T` of the current components.
    a_mean: Vec<f64>,
    a_cov_a: Vec<f64>,
    tmp: Vec<f64>,
    cond: gmr::Conditional,
    scratch: Vec<f64>,
    bu: Vec<f64>,
}

impl Predictor {
    /// Sets up a prediction from `initial` (any positive semi-definite covariances,
    /// including a point mass).
    pub fn new(
        sys: Dynamics,
        human: HumanModel,
        config: PredictConfig,
        initial: &Mixture,
    ) -> Result<Self, PredictError> {
        config.validate(sys.n)?;
        if initial.dim() != sys.n {
            return Err(PredictError::Shape(format!(
                "the initial state has {} dimensions, the system {}",
                initial.dim(),
                sys.n
            )));
        }
        if human.gmr.output().len() != sys.m {
            return Err(PredictError::Shape(format!(
                "the human model gives {} inputs, B has {} columns",
                human.gmr.output().len(),
                sys.m
            )));
        }
        let (n, m, big_m) = (sys.n, sys.m, human.gmr.len());
        let mut b_cov_b = vec![0.0; big_m * n * n];
        let mut tmp = vec![0.0; n * n.max(m)];
        for (i, s) in human.gmr.covariances().enumerate() {
            gmm_core::linalg::congruence(&sys.b, n, m, s, &mut tmp, &mut b_cov_b[i * n * n..(i + 1) * n * n]);
        }
        let cur =
            Flat { weights: initial.weights().to_vec(), means: initial.flat_means(), covs: initial.flat_covariances() };
        // Buffers for the largest mixture a step can produce: the cap (or, without an
        // effective cap, the unreduced count L M^K) times M.
        let reachable = (0..config.steps).fold(initial.len(), |c, _| c.saturating_mul(big_m));
        let cap = config.max_components.min(reachable).max(initial.len()).saturating_mul(big_m);
        if cap.saturating_mul(n * n) > 1 << 28 {
            return Err(PredictError::Config(format!(
                "up to {cap} components of dimension {n} would not fit in memory: lower max_components or the horizon"
            )));
        }
        let cond = human.gmr.condition_flat(&[config.start_time])?;
        Ok(Predictor {
            reducer: Reducer::new(n),
            next: Flat {
                weights: Vec::with_capacity(cap),
                means: Vec::with_capacity(cap * n),
                covs: Vec::with_capacity(cap * n * n),
            },
            a_mean: vec![0.0; cap * n],
            a_cov_a: vec![0.0; cap * n * n],
            tmp,
            cond,
            scratch: vec![0.0; 1],
            bu: vec![0.0; big_m * n],
            b_cov_b,
            sys,
            human,
            config,
            cur,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PredictConfig {
        &self.config
    }

    /// Runs `K` steps, calling `visit(k, t_k, weights, means, covs, collision)` for
    /// k = 0..=K with the flat state mixture (no allocation between calls).
    pub fn run(
        &mut self,
        mut visit: impl FnMut(usize, f64, &[f64], &[f64], &[f64], Option<f64>) -> Result<(), PredictError>,
    ) -> Result<(), PredictError> {
        for k in 0..=self.config.steps {
            let t = self.config.time(k);
            let p = self.collision();
            visit(k, t, &self.cur.weights, &self.cur.means, &self.cur.covs, p)?;
            if k < self.config.steps {
                self.step(t)?;
            }
        }
        Ok(())
    }

    /// Runs the prediction and collects every step as a [`Mixture`].
    pub fn predict(&mut self) -> Result<Vec<PredictedStep>, PredictError> {
        let n = self.sys.n;
        let mut out = Vec::with_capacity(self.config.steps + 1);
        self.run(|k, t, w, m, s, p| {
            let mixture = Mixture::from_flat(n, w, m, s)?;
            out.push(PredictedStep { k, t, mixture, collision_probability: p });
            Ok(())
        })?;
        Ok(out)
    }

    /// The danger-zone mass of the current mixture.
    fn collision(&self) -> Option<f64> {
        let zone = self.config.danger_zone.as_ref()?;
        let n = self.sys.n;
        let mut total = 0.0;
        for (c, w) in self.cur.weights.iter().enumerate() {
            let (m, s) = (&self.cur.means[c * n..(c + 1) * n], &self.cur.covs[c * n * n..(c + 1) * n * n]);
            total += w * box_probability_raw(m, s, n, zone).probability;
        }
        Some(total.clamp(0.0, 1.0))
    }

    /// One step from `t_k`: eq. 16, then reduction to the cap.
    fn step(&mut self, t: f64) -> Result<(), PredictError> {
        let (n, m) = (self.sys.n, self.sys.m);
        self.scratch[0] = t;
        self.human.gmr.condition_into(&self.scratch, &mut self.tmp[..1], &mut self.cond)?;
        let big_m = self.cond.weights.len();
        for i in 0..big_m {
            gmm_core::linalg::mat_vec(
                &self.sys.b,
                n,
                m,
                &self.cond.means[i * m..(i + 1) * m],
                &mut self.bu[i * n..(i + 1) * n],
            );
        }
        let l = self.cur.weights.len();
        for j in 0..l {
            let (mu, s) = (&self.cur.means[j * n..(j + 1) * n], &self.cur.covs[j * n * n..(j + 1) * n * n]);
            gmm_core::linalg::mat_vec(&self.sys.a, n, n, mu, &mut self.a_mean[j * n..(j + 1) * n]);
            gmm_core::linalg::congruence(
                &self.sys.a,
                n,
                n,
                s,
                &mut self.tmp,
                &mut self.a_cov_a[j * n * n..(j + 1) * n * n],
            );
        }
        // Component (i, j) at index i * L + j, as eq. 16 orders its double sum.
        let next = &mut self.next;
        next.weights.clear();
        next.means.clear();
        next.covs.clear();
        for i in 0..big_m {
            for j in 0..l {
                next.weights.push(self.cond.weights[i] * self.cur.weights[j]);
                for r in 0..n {
                    next.means.push(self.a_mean[j * n + r] + self.bu[i * n + r]);
                }
                for e in 0..n * n {
                    next.covs.push(self.a_cov_a[j * n * n + e] + self.b_cov_b[i * n * n + e]);
                }
            }
        }
        if next.weights.len() > self.config.max_components {
            let options = ReduceOptions::new(self.config.max_components);
            self.reducer.reduce_flat(&mut next.weights, &mut next.means, &mut next.covs, &options)?;
        }
        std::mem::swap(&mut self.cur, &mut self.next);
        Ok(())
    }
}
