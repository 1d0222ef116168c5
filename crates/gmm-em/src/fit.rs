//! The EM driver: initialise, iterate, restart, keep the best, report.

use crate::data::Dataset;
use crate::error::{EmError, Result};
use crate::estep::{Transform, e_step};
use crate::init::{Working, kmeans_plus_plus, lloyd, model_from_labels, model_from_mixture, random_from_data};
use crate::mstep::Model;
use crate::params::{CovarianceType, GmmParams, Init, RegCovar, Scaling, ValidGmmParams};
use crate::report::{FitReport, FitReportParts, n_parameters};
use gmm_core::{Gaussian, Mixture};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A fitted mixture and the report of its fit.
#[derive(Debug, Clone)]
pub struct FittedGmm {
    mixture: Mixture,
    covariance_type: CovarianceType,
    report: FitReport,
}

impl FittedGmm {
    /// The fitted mixture, in the data's coordinates.
    pub fn mixture(&self) -> &Mixture {
        &self.mixture
    }

    /// The fitted mixture, by value.
    pub fn into_mixture(self) -> Mixture {
        self.mixture
    }

    /// The covariance type it was fitted with.
    pub fn covariance_type(&self) -> CovarianceType {
        self.covariance_type
    }

    /// How the fit went: log-likelihood, iterations, convergence, BIC/AIC.
    pub fn report(&self) -> &FitReport {
        &self.report
    }

    /// Mean log-likelihood per sample of `data` under the fitted mixture (scikit-learn's
    /// `score`), with the same chunked, thread-count-independent kernel as the fit.
    pub fn score(&self, data: &Dataset) -> Result<f64> {
        score(&self.mixture, self.covariance_type, data)
    }
}

/// Mean log-likelihood per sample of `data` under `mixture`.
pub fn score(mixture: &Mixture, covariance_type: CovarianceType, data: &Dataset) -> Result<f64> {
    let d = data.dim();
    let tf = Transform { shift: vec![0.0; d], inv_scale: vec![1.0; d] };
    let model = model_from_mixture(mixture, &tf, mixture.len(), covariance_type)?;
    Ok(e_step(data, &tf, &model, false).sum_log_lik / data.n_samples() as f64)
}

/// One initialisation's run.
struct Run {
    model: Model,
    score: f64,
    n_iter: usize,
    converged: bool,
    history: Vec<f64>,
    last_change: f64,
    /// The mean log-likelihood (working coordinates) entering the last M-step, which
    /// the convergence test of a resumed run compares against.
    prev: f64,
    /// Stopped early by [`Init::Auto`]'s successive halving.
    screened_out: bool,
}

/// One start's initial parameters (not for [`Init::Params`]). [`Init::Auto`] cycles
/// through four kinds of start ([`auto_start`]); the parameters are those of the
/// clusters found.
fn start_model(
    p: &GmmParams,
    data: &Dataset,
    setup: &Setup,
    index: usize,
    rng: &mut ChaCha8Rng,
    labels: &mut [usize],
) -> Result<Model> {
    let (k, kind) = (p.n_components, p.covariance_type);
    let working = Working { data, tf: &setup.tf };
    let own = Transform { shift: setup.tf.shift.clone(), inv_scale: vec![1.0; data.dim()] };
    let (init, own_metric) = match p.init {
        Init::Auto => auto_start(index),
        ref other => (other.clone(), false),
    };
    let metric = Working { data, tf: if own_metric { &own } else { &setup.tf } };
    match init {
        Init::RandomFromData => {
            let seeds = random_from_data(&metric, k, rng);
            metric.labels_into(&seeds, labels);
        }
        Init::KMeans => {
            let seeds = kmeans_plus_plus(&metric, k, rng);
            lloyd(&metric, seeds, labels);
        }
        _ => {
            let seeds = kmeans_plus_plus(&metric, k, rng);
            metric.labels_into(&seeds, labels);
        }
    }
    model_from_labels(&working, labels, k, kind, &setup.reg)
}

/// [`Init::Auto`]'s start `index`: the initialisation and whether its distances are
/// taken in the data's own coordinates (else the standardised ones). In turn: k-means++
/// seeds (standardised), Lloyd's k-means in the data's own coordinates, Lloyd's k-means
/// standardised, k-means++ seeds in the data's own coordinates. Each kind finds the
/// best optimum somewhere the others miss it (see `docs/decisions.md`).
fn auto_start(index: usize) -> (Init, bool) {
    match index % 4 {
        0 => (Init::KMeansPlusPlus, false),
        1 => (Init::KMeans, true),
        2 => (Init::KMeans, false),
        _ => (Init::KMeansPlusPlus, true),
    }
}

/// Every start run to convergence, or, for [`Init::Auto`], successive halving: every
/// start run for [`SCREEN_ITER`] iterations, then the better half of those still going
/// for twice as many, and so on, the last one to convergence. Returns the runs in start
/// order (those stopped early marked `screened_out`).
fn search(p: &GmmParams, data: &Dataset, setup: &Setup) -> Result<Vec<Run>> {
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let mut labels = vec![0usize; data.n_samples()];
    let screening = p.init == Init::Auto;
    let first_leg = if screening { SCREEN_ITER.min(p.max_iter) } else { p.max_iter };
    let n_init = p.n_init_for(p.n_components);
    let mut runs = Vec::with_capacity(n_init);
    for index in 0..n_init {
        let model = start_model(p, data, setup, index, &mut rng, &mut labels)?;
        runs.push(Em { data, setup: setup.clone(), model, iteration: 0 }.run(p.tol, first_leg)?);
    }
    if !screening {
        return Ok(runs);
    }
    // Successive halving: the better half of the runs still going (by log-likelihood,
    // the earlier start first among equals) gets twice the iterations, until one is left
    // or every survivor has stopped.
    let mut alive: Vec<usize> = (0..runs.len()).collect();
    let mut budget = first_leg;
    loop {
        alive.sort_by(|&a, &b| runs[b].score.total_cmp(&runs[a].score).then(a.cmp(&b)));
        let keep = alive.len().div_ceil(2);
        for &i in &alive[keep..] {
            runs[i].screened_out = !runs[i].converged && runs[i].n_iter < p.max_iter;
        }
        alive.truncate(keep);
        alive.retain(|&i| !runs[i].converged && runs[i].n_iter < p.max_iter);
        if alive.is_empty() {
            return Ok(runs);
        }
        budget = if alive.len() > 1 { (2 * budget).min(p.max_iter) } else { p.max_iter };
        for &i in &alive {
            let run = std::mem::replace(&mut runs[i], Run::placeholder());
            let em = Em { data, setup: setup.clone(), model: run.model, iteration: run.n_iter };
            runs[i] = em.resume(p.tol, budget, run.history, run.prev)?;
        }
    }
}

/// Iterations of every start's first leg in [`Init::Auto`]'s successive halving.
pub(crate) const SCREEN_ITER: usize = 5;

impl Run {
    /// An empty run, in the slot of a run being resumed.
    fn placeholder() -> Self {
        Run {
            model: Model::empty(),
            score: f64::NEG_INFINITY,
            n_iter: 0,
            converged: false,
            history: Vec::new(),
            last_change: f64::INFINITY,
            prev: f64::NEG_INFINITY,
            screened_out: false,
        }
    }
}

pub(crate) fn fit(params: &ValidGmmParams, data: &Dataset) -> Result<FittedGmm> {
    let p = params.params();
    let (n, d, k) = (data.n_samples(), data.dim(), p.n_components);
    if n < k {
        return Err(EmError::TooFewSamples { n_samples: n, n_components: k });
    }
    let distinct = data.distinct_rows(k);
    if distinct < k {
        return Err(EmError::TooFewDistinctRows { distinct, n_components: k });
    }
    if matches!(p.covariance_type, CovarianceType::Full | CovarianceType::Tied)
        && let Some(column) = data.constant_column()
    {
        return Err(EmError::ConstantColumn { column, value: data.min()[column] });
    }
    if let Init::Params(m) = &p.init
        && m.dim() != d
    {
        return Err(EmError::InvalidInit(format!("dimension {} given, the data has {d} columns", m.dim())));
    }
    let setup = setup(p, data);
    let runs = match &p.init {
        Init::Params(m) => {
            let start = model_from_mixture(m, &setup.tf, k, p.covariance_type)?;
            vec![Em { data, setup: setup.clone(), model: start, iteration: 0 }.run(p.tol, p.max_iter)?]
        }
        _ => search(p, data, &setup)?,
    };
    // The best final log-likelihood; the first run wins a tie.
    let best = (0..runs.len()).fold(0, |b, i| if runs[i].score > runs[b].score { i } else { b });
    let init_log_likelihoods: Vec<f64> = runs.iter().map(|r| r.score).collect();
    let mut runs = runs;
    let mut warnings = Vec::new();
    let kept = &runs[best];
    if !kept.converged {
        warnings.push(format!(
            "EM did not converge in {} iterations (last change of the mean log-likelihood {:e}, \
             tol {:e}); increase max_iter or tol",
            kept.n_iter, kept.last_change, p.tol
        ));
    }
    // Runs stopped by the screening are not counted: they were not meant to converge.
    let finished = runs.iter().enumerate().filter(|(i, r)| *i != best && !r.screened_out);
    let (others, total) = finished.fold((0, 0), |(o, t), (_, r)| (o + usize::from(!r.converged), t + 1));
    if others > 0 {
        warnings.push(format!("{others} of the {total} other initialisations run to the end did not converge"));
    }
    let run = runs.swap_remove(best);
    let mixture = to_mixture(&run.model, &setup.tf)?;
    let report = FitReport::new(FitReportParts {
        log_likelihood: run.score,
        n_samples: n,
        n_parameters: n_parameters(k, d, p.covariance_type),
        n_iter: run.n_iter,
        converged: run.converged,
        history: run.history,
        best_init: best,
        init_log_likelihoods,
        warnings,
    });
    Ok(FittedGmm { mixture, covariance_type: p.covariance_type, report })
}

/// The working coordinates, the regularisation in them, and the log-Jacobian.
#[derive(Debug, Clone)]
struct Setup {
    tf: Transform,
    reg: Vec<f64>,
    log_jacobian: f64,
}

fn setup(p: &GmmParams, data: &Dataset) -> Setup {
    let d = data.dim();
    let constant: Vec<bool> = (0..d).map(|j| data.min()[j] == data.max()[j]).collect();
    let tf = match p.scaling {
        // One scale for every column keeps a spherical covariance spherical.
        Scaling::Standardise if p.covariance_type == CovarianceType::Spherical => {
            let varying: Vec<f64> = (0..d).filter(|&j| !constant[j]).map(|j| data.variance()[j]).collect();
            let s = if varying.is_empty() {
                1.0
            } else {
                1.0 / (varying.iter().sum::<f64>() / varying.len() as f64).sqrt()
            };
            Transform { shift: data.mean().to_vec(), inv_scale: vec![s; d] }
        }
        Scaling::Standardise => Transform {
            shift: data.mean().to_vec(),
            inv_scale: (0..d).map(|j| if constant[j] { 1.0 } else { 1.0 / data.variance()[j].sqrt() }).collect(),
        },
        Scaling::None => Transform { shift: vec![0.0; d], inv_scale: vec![1.0; d] },
    };
    // The regularisation in working coordinates.
    let reg: Vec<f64> = (0..d)
        .map(|j| {
            let is2 = tf.inv_scale[j] * tf.inv_scale[j];
            match p.reg_covar {
                RegCovar::Relative(r) if constant[j] => r * is2,
                RegCovar::Relative(r) => r * data.variance()[j] * is2,
                RegCovar::Absolute(a) => a * is2,
            }
        })
        .collect();
    // ln |det| of the map to working coordinates: log-densities there exceed those in
    // the data's coordinates by exactly this.
    let log_jacobian: f64 = tf.inv_scale.iter().map(|s| s.ln()).sum();
    Setup { tf, reg, log_jacobian }
}

/// EM one iteration at a time, from given parameters: for benchmarks, experiments, or
/// a custom stopping rule. [`GmmParams::fit`] is the usual entry point; it runs the
/// same iteration ([`Em::step`]) until convergence.
///
/// ```
/// use gmm_em::{Dataset, Em, GmmParams};
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let data = Dataset::from_rows(&[0.0, 0.1, 0.2, 5.0, 5.1, 5.3], 1)?;
/// let params = GmmParams::new(2).n_init(1).max_iter(1).check()?;
/// let fit = params.fit(&data)?;
/// let mut em = Em::new(&params, &data, fit.mixture())?;
/// let before = em.step()?; // mean log-likelihood of the parameters going in
/// let after = em.score();
/// assert!(after >= before - 1e-12);
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone)]
pub struct Em<'a> {
    data: &'a Dataset,
    setup: Setup,
    model: Model,
    /// M-steps made so far (the iteration an error names).
    iteration: usize,
}

impl<'a> Em<'a> {
    /// EM on `data` with the checked settings `params` (covariance type, scaling,
    /// regularisation; initialisation, restarts and stopping are ignored), from `start`.
    ///
    /// Errors: `start` of another dimension than the data, or with a covariance that is
    /// not positive definite in the working coordinates.
    pub fn new(params: &ValidGmmParams, data: &'a Dataset, start: &Mixture) -> Result<Self> {
        let p = params.params();
        if start.dim() != data.dim() {
            return Err(EmError::InvalidInit(format!(
                "dimension {} given, the data has {} columns",
                start.dim(),
                data.dim()
            )));
        }
        let setup = setup(p, data);
        let model = model_from_mixture(start, &setup.tf, start.len(), p.covariance_type)?;
        Ok(Em { data, setup, model, iteration: 0 })
    }

    /// One E-step and M-step; returns the mean log-likelihood of the parameters before it.
    pub fn step(&mut self) -> Result<f64> {
        Ok(self.advance()? + self.setup.log_jacobian)
    }

    /// [`Em::step`] with the mean log-likelihood in the working coordinates, which the
    /// convergence test compares (the log-Jacobian is a constant, and adding it first
    /// would round the change differently).
    fn advance(&mut self) -> Result<f64> {
        self.iteration += 1;
        let pass = e_step(self.data, &self.setup.tf, &self.model, true);
        self.model = self.model.m_step(&pass.stats, &self.setup.reg, self.iteration)?;
        Ok(pass.sum_log_lik / self.data.n_samples() as f64)
    }

    /// Mean log-likelihood of the current parameters.
    pub fn score(&self) -> f64 {
        let pass = e_step(self.data, &self.setup.tf, &self.model, false);
        pass.sum_log_lik / self.data.n_samples() as f64 + self.setup.log_jacobian
    }

    /// The current parameters, in the data's coordinates.
    pub fn mixture(&self) -> Result<Mixture> {
        to_mixture(&self.model, &self.setup.tf)
    }

    /// Iterates until the mean log-likelihood changes by less than `tol`, at most
    /// `max_iter` times.
    fn run(self, tol: f64, max_iter: usize) -> Result<Run> {
        self.resume(tol, max_iter, Vec::new(), f64::NEG_INFINITY)
    }

    /// [`Em::run`] continued: `history` and `prev` are the stopped run's, and the
    /// iterations already made count towards `max_iter`.
    fn resume(mut self, tol: f64, max_iter: usize, mut history: Vec<f64>, mut prev: f64) -> Result<Run> {
        let mut converged = false;
        let mut last_change = f64::INFINITY;
        while self.iteration < max_iter {
            // As scikit-learn: the log-likelihood of the parameters going into this M-step.
            let ll = self.advance()?;
            history.push(ll + self.setup.log_jacobian);
            last_change = ll - prev;
            if last_change.abs() < tol {
                converged = true;
                break;
            }
            prev = ll;
        }
        // The score of the parameters actually returned (scikit-learn's `score(X)`, not
        // its `lower_bound_`, which belongs to the parameters before the last M-step).
        let score = self.score();
        let n_iter = self.iteration;
        Ok(Run { model: self.model, score, n_iter, converged, history, last_change, prev, screened_out: false })
    }
}

/// The working-coordinate model mapped back to the data's coordinates.
fn to_mixture(model: &Model, tf: &Transform) -> Result<Mixture> {
    let d = model.d;
    let mut comps = Vec::with_capacity(model.k);
    for c in 0..model.k {
        let mean = (0..d).map(|j| model.means[c * d + j] / tf.inv_scale[j] + tf.shift[j]).collect();
        let mut cov = vec![0.0; d * d];
        for a in 0..d {
            for b in 0..d {
                if !model.diag || a == b {
                    cov[a * d + b] = model.covs[c * d * d + a * d + b] / (tf.inv_scale[a] * tf.inv_scale[b]);
                }
            }
        }
        comps.push(Gaussian::new(mean, cov)?);
    }
    Ok(Mixture::normalised(model.weights.clone(), comps)?)
}
