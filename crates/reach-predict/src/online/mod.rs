//! The online predictor a safety layer runs every step: from the current state
//! estimate and what the operator has done so far, the collision risk over the next
//! seconds.
//!
//! Each [`OnlinePredictor::update`] takes the time, the state estimate (exact, a
//! Gaussian or a mixture) and, optionally, the input applied over the previous step.
//! With a latent input process the inputs condition the latent state exactly (a Kalman
//! filter per component of the process's initial mixture, `filter`); the prediction
//! then runs from the state estimate beside that posterior, the two independent (the
//! state estimate comes from the vehicle's own sensors; only the inputs inform the
//! operator's latent state). With the paper's independent process the history carries
//! no information and the prediction runs from the state estimate alone.
//!
//! At the scenario's start time with no history the update gives exactly the batch
//! prediction from that state ([`crate::Predictor::predict`]): the same engine runs.

mod filter;

use crate::error::PredictError;
use crate::human::HumanModel;
use crate::params::{PredictParams, ValidPredictParams};
use crate::predict::{Flat, Predictor, Start};
use filter::LatentFilter;
use gmm_core::linalg::symmetric_eigen_into;
use gmm_core::{Gaussian, Mixture};
use hilcps_dynamics::LinearSystem;

/// The online predictor's settings: the prediction's (its grid's `start_time` is the
/// scenario's start, `dt` the step and `steps` the horizon of every update), the
/// look-ahead times reported in full, and the alarm threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineParams {
    /// The grid (start time, step, horizon in steps), cap and danger zone.
    pub predict: PredictParams,
    /// Look-ahead times (s after each update, rounded to the nearest step, ties up:
    /// 0.5 s is 13 steps of 0.04 s; at least one step and within the horizon) whose
    /// mixtures every assessment carries, with their actual times.
    pub ahead: Vec<f64>,
    /// The collision probability above which an alarm is raised, in `[0, 1]`.
    pub threshold: f64,
}

/// [`OnlineParams`] that passed [`OnlineParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValidOnlineParams {
    predict: ValidPredictParams,
    ahead: Vec<f64>,
    ahead_steps: Vec<usize>,
    threshold: f64,
}

impl OnlineParams {
    /// Checks the prediction's params, the look-ahead times and the threshold.
    pub fn check(&self) -> Result<ValidOnlineParams, PredictError> {
        let predict = self.predict.check()?;
        let grid = *predict.grid();
        let horizon = grid.steps as f64 * grid.dt;
        let mut ahead_steps = Vec::with_capacity(self.ahead.len());
        for &a in &self.ahead {
            let k = hilcps_dynamics::step_of(a, grid.dt);
            if !(a > 0.0) || !a.is_finite() || k == 0 || k > grid.steps {
                return Err(PredictError::Config(format!(
                    "look-ahead time {a} s must be at least one step (dt = {} s) and at most the horizon {horizon} s",
                    grid.dt
                )));
            }
            ahead_steps.push(k);
        }
        if !(0.0..=1.0).contains(&self.threshold) {
            return Err(PredictError::Config(format!("threshold {} must lie in [0, 1]", self.threshold)));
        }
        Ok(ValidOnlineParams { predict, ahead: self.ahead.clone(), ahead_steps, threshold: self.threshold })
    }
}

impl ValidOnlineParams {
    /// The prediction's params.
    pub fn predict(&self) -> &ValidPredictParams {
        &self.predict
    }

    /// The look-ahead times, s.
    pub fn ahead(&self) -> &[f64] {
        &self.ahead
    }

    /// The alarm threshold.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }
}

/// The state estimate an update starts from.
#[derive(Debug, Clone, Copy)]
pub enum StateEstimate<'a> {
    /// Known exactly.
    Known(&'a [f64]),
    /// A Gaussian: mean (`n`) and covariance (`n x n`, row-major, symmetric positive
    /// semi-definite).
    Gaussian {
        /// The mean.
        mean: &'a [f64],
        /// The covariance.
        covariance: &'a [f64],
    },
    /// A mixture over the state.
    Mixture(&'a Mixture),
}

/// One step's observation.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// The time since the scenario's start time, on its step grid: `start_time + k dt`.
    pub t: f64,
    /// The state estimate at `t`.
    pub state: StateEstimate<'a>,
    /// The input applied over the previous step (from `t - dt` to `t`), if known.
    pub input: Option<&'a [f64]>,
}

/// A look-ahead time's prediction.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ahead {
    /// Its absolute time.
    pub t: f64,
    /// The state dimension.
    pub dim: usize,
    /// The state mixture, flat: weights, means (`len x dim`), covariances.
    pub weights: Vec<f64>,
    /// Means.
    pub means: Vec<f64>,
    /// Covariances.
    pub covs: Vec<f64>,
    /// Its danger-zone mass, with a danger zone.
    pub collision_probability: Option<f64>,
}

impl Ahead {
    /// The state mixture.
    pub fn mixture(&self) -> Result<Mixture, PredictError> {
        Ok(Mixture::from_flat(self.dim, &self.weights, &self.means, &self.covs)?)
    }
}

/// What one update says about the horizon ahead.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Assessment {
    /// The update's time and step on the scenario's grid.
    pub t: f64,
    /// Its step `k`.
    pub step: usize,
    /// The danger-zone mass at each step `t, t + dt, .., t + horizon` (empty without a
    /// danger zone).
    pub collision: Vec<f64>,
    /// Its maximum over the horizon (`None` without a danger zone).
    pub max_collision: Option<f64>,
    /// The first time at which it exceeds the threshold.
    pub first_risk_t: Option<f64>,
    /// Whether it exceeds the threshold anywhere in the horizon.
    pub alarm: bool,
    /// The look-ahead predictions, in the order of [`OnlineParams::ahead`].
    pub ahead: Vec<Ahead>,
}

/// The online predictor: the model, the scenario's system and settings, the latent
/// filter and preallocated buffers. After the first updates warm its buffers, an update
/// allocates nothing.
#[derive(Debug, Clone)]
pub struct OnlinePredictor {
    predictor: Predictor,
    human: HumanModel,
    params: ValidOnlineParams,
    n: usize,
    m: usize,
    filter: Option<LatentFilter>,
    /// The step of the last update, if any since the start or the last reset.
    last: Option<usize>,
    state: Flat,
    eig_work: Vec<f64>,
    eig_vectors: Vec<f64>,
    eig_values: Vec<f64>,
    assessment: Assessment,
}

impl OnlinePredictor {
    /// Sets up the predictor for `sys` and the human model `human`.
    pub fn new(sys: &LinearSystem, human: &HumanModel, params: &ValidOnlineParams) -> Result<Self, PredictError> {
        let (n, m) = (sys.state_dim(), sys.input_dim());
        let origin = Mixture::single(Gaussian::point_mass(vec![0.0; n])?);
        let predictor = Predictor::new(sys, human, &params.predict, &origin)?;
        let grid = *params.predict.grid();
        let filter = match human.process().latent() {
            Some(process) => Some(LatentFilter::new(human, process, grid.dt)?),
            None => None,
        };
        let assessment = Assessment {
            collision: Vec::with_capacity(grid.steps + 1),
            ahead: params.ahead_steps.iter().map(|_| Ahead { dim: n, ..Ahead::default() }).collect(),
            ..Assessment::default()
        };
        Ok(OnlinePredictor {
            predictor,
            human: human.clone(),
            params: params.clone(),
            n,
            m,
            filter,
            last: None,
            state: Flat::default(),
            eig_work: vec![0.0; n * n],
            eig_vectors: vec![0.0; n * n],
            eig_values: vec![0.0; n],
            assessment,
        })
    }

    /// The settings.
    pub fn params(&self) -> &ValidOnlineParams {
        &self.params
    }

    /// Forgets the history: the next update starts a new trial.
    pub fn reset(&mut self) {
        self.last = None;
        if let Some(f) = &mut self.filter {
            f.reset();
        }
    }

    /// The latent state's posterior mixture at the last update (`None` for the paper's
    /// independent process), as weights, means and covariances of dimension `p`.
    pub fn latent_posterior(&self) -> Option<(&[f64], &[f64], &[f64])> {
        self.filter.as_ref().map(|f| {
            let post = f.posterior();
            (post.weights, post.means, post.covs)
        })
    }

    /// Each component of [`OnlinePredictor::latent_posterior`]'s trial scale class
    /// (`gmr::ScaleClass::scale`; all 1 for a process without classes).
    pub fn latent_scales(&self) -> Option<&[f64]> {
        self.filter.as_ref().map(|f| f.scales())
    }

    /// One step: conditions the latent state on the input, then predicts the horizon
    /// from `obs.state`. A time at the scenario's start begins a new trial; otherwise
    /// times must increase along the grid (a skipped step is predicted through without
    /// its input). A bad observation (time, sizes, non-finite values, a covariance that
    /// is not symmetric positive semi-definite) is an error that changes nothing; an
    /// error past those checks (a degenerate likelihood) also forgets the history, as
    /// [`OnlinePredictor::reset`] does.
    pub fn update(&mut self, obs: &Observation<'_>) -> Result<&Assessment, PredictError> {
        let grid = *self.params.predict.grid();
        let k = self.step_of(obs.t)?;
        if let Some(u) = obs.input {
            if k == 0 {
                return Err(PredictError::Config(format!(
                    "an input at the start time t = {}: there is no previous step to have applied it over",
                    obs.t
                )));
            }
            if u.len() != self.m {
                return Err(PredictError::Shape(format!(
                    "the input has {} values, the system {} inputs",
                    u.len(),
                    self.m
                )));
            }
            if let Some(i) = u.iter().position(|x| !x.is_finite()) {
                return Err(PredictError::NonFinite(format!("input[{i}]")));
            }
        }
        let from = match self.last {
            Some(l) if k > 0 && k <= l => {
                return Err(PredictError::Config(format!(
                    "t = {} is not after the last update's {} (a new trial starts at the start time {})",
                    obs.t,
                    grid.time(l),
                    grid.start_time
                )));
            }
            Some(l) if k > 0 => l,
            _ => 0,
        };
        self.load_state(&obs.state)?;
        if let Some(f) = &mut self.filter {
            if from == 0 {
                f.reset();
            }
            // The input is the one applied at step k - 1.
            if let Some(u) = obs.input {
                while f.step + 1 < k {
                    f.advance();
                }
                if let Err(e) = f.observe(&self.human, grid.time(k - 1), u) {
                    // The filter may have moved past the last update: start afresh.
                    self.last = None;
                    return Err(e);
                }
            }
            while f.step < k {
                f.advance();
            }
        }
        self.last = Some(k);
        if let Err(e) = self.predict_from(obs.t, k) {
            self.last = None;
            return Err(e);
        }
        Ok(&self.assessment)
    }

    /// The step of `t` on the scenario's grid (any step from 0 on).
    fn step_of(&self, t: f64) -> Result<usize, PredictError> {
        let grid = self.params.predict.grid();
        let r = (t - grid.start_time) / grid.dt;
        let k = r.round();
        if !t.is_finite() || (r - k).abs() > 1e-6 || k < 0.0 {
            return Err(PredictError::Config(format!(
                "t = {t} is not on the scenario's grid ({} + k {} s, k >= 0)",
                grid.start_time, grid.dt
            )));
        }
        Ok(k as usize)
    }

    /// Checks the state estimate and copies it into `self.state`.
    fn load_state(&mut self, estimate: &StateEstimate<'_>) -> Result<(), PredictError> {
        let n = self.n;
        let s = &mut self.state;
        for v in [&mut s.weights, &mut s.means, &mut s.covs] {
            v.clear();
        }
        match *estimate {
            StateEstimate::Known(mean) => {
                check_vector(mean, n, "state")?;
                s.weights.push(1.0);
                s.means.extend_from_slice(mean);
                s.covs.resize(n * n, 0.0);
            }
            StateEstimate::Gaussian { mean, covariance } => {
                check_vector(mean, n, "state")?;
                check_vector(covariance, n * n, "covariance")?;
                self.check_covariance(covariance)?;
                let s = &mut self.state;
                s.weights.push(1.0);
                s.means.extend_from_slice(mean);
                s.covs.extend_from_slice(covariance);
            }
            StateEstimate::Mixture(mix) => {
                if mix.dim() != n {
                    return Err(PredictError::Shape(format!(
                        "the state mixture has {} dimensions, the system {n}",
                        mix.dim()
                    )));
                }
                s.weights.extend_from_slice(mix.weights());
                for g in mix.components() {
                    s.means.extend_from_slice(g.mean());
                    s.covs.extend_from_slice(g.covariance());
                }
            }
        }
        Ok(())
    }

    /// A covariance must be symmetric and positive semi-definite (to rounding).
    fn check_covariance(&mut self, cov: &[f64]) -> Result<(), PredictError> {
        let n = self.n;
        let scale = (0..n).map(|i| cov[i * n + i].abs()).fold(0.0, f64::max);
        for i in 0..n {
            for j in 0..i {
                if (cov[i * n + j] - cov[j * n + i]).abs() > 1e-9 * scale.max(f64::MIN_POSITIVE) {
                    return Err(PredictError::Shape(format!("covariance is not symmetric at [{i}][{j}]")));
                }
            }
        }
        symmetric_eigen_into(cov, n, &mut self.eig_work, &mut self.eig_vectors, &mut self.eig_values);
        let min = self.eig_values.iter().copied().fold(f64::INFINITY, f64::min);
        if min < -1e-12 * scale.max(f64::MIN_POSITIVE) {
            return Err(PredictError::Shape(format!("covariance is not positive semi-definite (eigenvalue {min:e})")));
        }
        Ok(())
    }

    /// The horizon from step `k` at time `t`, into the assessment.
    fn predict_from(&mut self, t: f64, k: usize) -> Result<(), PredictError> {
        let grid = *self.params.predict.grid();
        let threshold = self.params.threshold;
        let latent = self.filter.as_ref().map(|f| (f.posterior(), f.scales()));
        let start = Start { time: t, state: self.state.as_ref(), latent };
        let a = &mut self.assessment;
        a.t = t;
        a.step = k;
        a.collision.clear();
        a.first_risk_t = None;
        let ahead_steps = &self.params.ahead_steps;
        self.predictor.run_from(&start, grid.steps, |v| {
            if let Some(p) = v.collision_probability {
                a.collision.push(p);
                if p > threshold && a.first_risk_t.is_none() {
                    a.first_risk_t = Some(v.t);
                }
            }
            for (out, _) in a.ahead.iter_mut().zip(ahead_steps).filter(|(_, s)| **s == v.k) {
                out.t = v.t;
                copy(&mut out.weights, v.weights);
                copy(&mut out.means, v.means);
                copy(&mut out.covs, v.covs);
                out.collision_probability = v.collision_probability;
            }
            Ok(())
        })?;
        a.max_collision = (!a.collision.is_empty()).then(|| a.collision.iter().copied().fold(0.0, f64::max));
        a.alarm = a.first_risk_t.is_some();
        Ok(())
    }
}

fn copy(dst: &mut Vec<f64>, src: &[f64]) {
    dst.clear();
    dst.extend_from_slice(src);
}

fn check_vector(v: &[f64], len: usize, what: &str) -> Result<(), PredictError> {
    if v.len() != len {
        return Err(PredictError::Shape(format!("{what} has {} values, expected {len}", v.len())));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PredictError::NonFinite(format!("{what}[{i}]")));
    }
    Ok(())
}
