//! The analytic prediction: a Gaussian-mixture state pushed through `x' = A x + B u`
//! with the human model's inputs, reduced to the cap (eqs. 11-18 of the paper).
//!
//! Two input processes, one predictor over flat component buffers:
//! - **independent** (the paper's, `independent`): each step convolves the `L` state
//!   components with the `M` components of `P(u | t_k)`, giving `M L` (eq. 16; when
//!   Runnalls' reduction follows, less those below half an ulp of the heaviest
//!   weight), then reduces to the cap;
//! - **latent** (`latent`): the process's latent state `h` rides beside the state and
//!   each step is one linear-Gaussian map of `[x; h]`, the same for every component: the
//!   `L K` components (state components times the process's prior components) never
//!   multiply, so none is merged and every step is exact.

mod independent;
mod latent;
mod products;

use crate::error::PredictError;
use crate::human::HumanModel;
use crate::params::ValidPredictParams;
use gmm_core::region::mixture_box_probability_raw;

use gmm_core::{Method, Mixture, ReduceOptions, Reducer, reduce_flat_by};
use gmr::InputProcess;
use hilcps_dynamics::{LinearSystem, TimeGrid};
use independent::Independent;
use latent::Latent;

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

/// One step of a running prediction, borrowed from the predictor's buffers: the state
/// mixture, flat, and its danger-zone mass.
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    /// Step index.
    pub k: usize,
    /// Its time `t_k`.
    pub t: f64,
    /// The state's dimension `n`.
    pub dim: usize,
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
    /// The state distribution as a [`Mixture`].
    pub fn mixture(&self) -> Result<Mixture, PredictError> {
        Ok(Mixture::from_flat(self.dim, self.weights, self.means, self.covs)?)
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
    fn of(m: &Mixture) -> Flat {
        Flat { weights: m.weights().to_vec(), means: m.flat_means(), covs: m.flat_covariances() }
    }

    pub(crate) fn copy_from(&mut self, other: &Flat) {
        self.weights.clone_from(&other.weights);
        self.means.clone_from(&other.means);
        self.covs.clone_from(&other.covs);
    }
}

/// A borrowed flat mixture: weights, means (`len x dim`), covariances (`len x dim x dim`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FlatRef<'a> {
    pub weights: &'a [f64],
    pub means: &'a [f64],
    pub covs: &'a [f64],
}

impl FlatRef<'_> {
    /// Copies into `out`, reusing its buffers.
    fn copy_into(&self, out: &mut Flat) {
        for (dst, src) in [(&mut out.weights, self.weights), (&mut out.means, self.means), (&mut out.covs, self.covs)] {
            dst.clear();
            dst.extend_from_slice(src);
        }
    }
}

impl Flat {
    pub(crate) fn as_ref(&self) -> FlatRef<'_> {
        FlatRef { weights: &self.weights, means: &self.means, covs: &self.covs }
    }
}

/// Where a run of its own starts ([`Predictor::run_from`]): a time, the state mixture
/// and, with a latent input process, the latent state's distribution beside it
/// (independent of the state) with each component's scale class (`None`: the
/// process's initial ones).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Start<'a> {
    pub time: f64,
    pub state: FlatRef<'a>,
    pub latent: Option<(FlatRef<'a>, &'a [f64])>,
}

#[derive(Debug, Clone)]
enum Engine {
    Independent(Box<Independent>),
    Latent(Box<Latent>),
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
    reducer: Reducer,
    cur: Flat,
    next: Flat,
    tmp: Vec<f64>,
}

impl Predictor {
    /// Sets up a prediction from `initial`, a mixture over the system's state (any
    /// positive semi-definite covariances, including a point mass). With a latent input
    /// process the latent state starts from the process's initial distribution,
    /// independent of the state.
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
        let grid = *params.grid();
        let (engine, room) = match human.process() {
            InputProcess::Independent => {
                // Buffers for the largest mixture a step can produce: the cap (or,
                // without an effective cap, the unreduced count L M^K) times M.
                let big_m = human.conditioner().len();
                let reachable = (0..grid.steps).fold(initial.len(), |c, _| c.saturating_mul(big_m));
                let cap = params.max_components.min(reachable).max(initial.len());
                let room = cap.saturating_mul(big_m);
                check_room(room, n)?;
                (
                    Engine::Independent(Box::new(Independent::new(
                        sys,
                        human,
                        Flat::of(initial),
                        grid.start_time,
                        room,
                        (params.reduction == Method::Runnalls).then_some(params.max_components),
                    )?)),
                    room,
                )
            }
            InputProcess::Latent(process) => {
                let engine = Latent::new(sys, human, process, initial, grid.dt)?;
                let room = engine.len();
                check_room(room, n)?;
                (Engine::Latent(Box::new(engine)), room)
            }
        };
        let buffers = |c: usize| Flat {
            weights: Vec::with_capacity(c),
            means: Vec::with_capacity(c * n),
            covs: Vec::with_capacity(c * n * n),
        };
        Ok(Predictor {
            sys: sys.clone(),
            human: human.clone(),
            params: params.clone(),
            engine,
            reducer: Reducer::new(n),
            cur: buffers(room),
            next: buffers(room),
            tmp: vec![0.0; n * n.max(m)],
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ValidPredictParams {
        &self.params
    }

    /// Runs `K` steps from the initial state, calling `visit` for k = 0..=K with the
    /// flat state mixture (no allocation between calls). Each call starts afresh.
    pub fn run(&mut self, visit: impl FnMut(&StepView<'_>) -> Result<(), PredictError>) -> Result<(), PredictError> {
        match &mut self.engine {
            Engine::Independent(e) => self.cur.copy_from(&e.start),
            Engine::Latent(e) => e.restart(&mut self.cur),
        }
        let grid = *self.params.grid();
        self.steps(grid, visit)
    }

    /// Runs `steps` steps of the grid's `dt` from `start` instead of the initial state
    /// (the online predictor's runs). The state mixture may have at most
    /// `max_components` components. Allocates nothing once a start of as many
    /// components has been seen.
    pub(crate) fn run_from(
        &mut self,
        start: &Start<'_>,
        steps: usize,
        visit: impl FnMut(&StepView<'_>) -> Result<(), PredictError>,
    ) -> Result<(), PredictError> {
        let len = start.state.weights.len();
        match &mut self.engine {
            Engine::Independent(_) => {
                if len > self.params.max_components {
                    return Err(PredictError::Shape(format!(
                        "the state has {len} components, more than max_components = {}",
                        self.params.max_components
                    )));
                }
                start.state.copy_into(&mut self.cur);
            }
            Engine::Latent(e) => e.start_from(&mut self.cur, start.state, start.latent),
        }
        let grid = TimeGrid { start_time: start.time, dt: self.params.grid().dt, steps };
        self.steps(grid, visit)
    }

    /// Steps `k = 0..=K` of `grid` from the mixture in `cur`.
    fn steps(
        &mut self,
        grid: TimeGrid,
        mut visit: impl FnMut(&StepView<'_>) -> Result<(), PredictError>,
    ) -> Result<(), PredictError> {
        for k in 0..=grid.steps {
            let t = grid.time(k);
            let view = StepView {
                k,
                t,
                dim: self.sys.state_dim(),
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
                mixture: v.mixture()?,
                collision_probability: v.collision_probability,
            });
            Ok(())
        })?;
        Ok(out)
    }

    /// The danger-zone mass of the current mixture.
    fn collision(&self) -> Option<f64> {
        let zone = self.params.danger_zone.as_ref()?;
        let d = self.sys.state_dim();
        let cur = &self.cur;
        let parts = (0..cur.weights.len())
            .map(|c| (cur.weights[c], &cur.means[c * d..(c + 1) * d], &cur.covs[c * d * d..(c + 1) * d * d]));
        Some(mixture_box_probability_raw(parts, d, zone).probability)
    }

    /// One step from `t_k`.
    fn step(&mut self, t: f64) -> Result<(), PredictError> {
        match &mut self.engine {
            Engine::Independent(e) => {
                e.step(&self.sys, &self.human, &self.cur, &mut self.next, &mut self.tmp, t)?;
                if self.next.weights.len() > self.params.max_components {
                    let options = ReduceOptions::new(self.params.max_components);
                    let next = &mut self.next;
                    match self.params.reduction {
                        Method::Runnalls => {
                            self.reducer.reduce_flat(&mut next.weights, &mut next.means, &mut next.covs, &options)?
                        }
                        method => {
                            let d = self.sys.state_dim();
                            reduce_flat_by(method, d, &mut next.weights, &mut next.means, &mut next.covs, &options)?
                        }
                    }
                }
                std::mem::swap(&mut self.cur, &mut self.next);
            }
            Engine::Latent(e) => e.step(&self.sys, &self.human, &mut self.cur, t)?,
        }
        Ok(())
    }
}

/// Refuses buffers that would not fit in memory.
fn check_room(room: usize, n: usize) -> Result<(), PredictError> {
    if room.saturating_mul(n * n) > 1 << 28 {
        return Err(PredictError::Config(format!(
            "up to {room} components of dimension {n} would not fit in memory: lower max_components or the horizon"
        )));
    }
    Ok(())
}
