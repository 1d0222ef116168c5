//! The EM driver: initialise, iterate, restart, keep the best, report.

use crate::data::Dataset;
use crate::error::{EmError, Result};
use crate::estep::{Transform, e_step};
use crate::init::{Working, kmeans_plus_plus, lloyd, model_from_labels, model_from_mixture, random_from_data};
use crate::mstep::Model;
use crate::params::{CovarianceType, GmmParams, Init, RegCovar, Scaling};
use crate::report::{FitReport, n_parameters};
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
    let model = model_from_mixture(mixture, &tf, mixture.len(), covariance_type == CovarianceType::Diagonal)?;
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
}

pub(crate) fn fit(p: &GmmParams, data: &Dataset) -> Result<FittedGmm> {
    let (n, d, k) = (data.n_samples(), data.dim(), p.n_components);
    if n < k {
        return Err(EmError::TooFewSamples { n_samples: n, n_components: k });
    }
    if let Init::Params(m) = &p.init
        && m.dim() != d
    {
        return Err(EmError::InvalidInit(format!("dimension {} given, the data has {d} columns", m.dim())));
    }
    let diag = p.covariance_type == CovarianceType::Diagonal;
    let Setup { tf, reg, log_jacobian } = setup(p, data);
    let working = Working { data, tf: &tf };
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let n_runs = if matches!(p.init, Init::Params(_)) { 1 } else { p.n_init };
    let mut labels = vec![0usize; n];
    let mut runs: Vec<Run> = Vec::with_capacity(n_runs);
    for _ in 0..n_runs {
        let start = match &p.init {
            Init::Params(m) => model_from_mixture(m, &tf, k, diag)?,
            Init::KMeansPlusPlus | Init::RandomFromData => {
                let seeds = if p.init == Init::KMeansPlusPlus {
                    kmeans_plus_plus(&working, k, &mut rng)
                } else {
                    random_from_data(&working, k, &mut rng)
                };
                working.labels_into(&seeds, &mut labels);
                model_from_labels(&working, &labels, k, diag, &reg)?
            }
            Init::KMeans => {
                let seeds = kmeans_plus_plus(&working, k, &mut rng);
                lloyd(&working, seeds, &mut labels);
                model_from_labels(&working, &labels, k, diag, &reg)?
            }
        };
        runs.push(run_em(start, data, &tf, &reg, p, log_jacobian)?);
    }
    // The best final log-likelihood; the first run wins a tie.
    let best = (0..runs.len()).fold(0, |b, i| if runs[i].score > runs[b].score { i } else { b });
    let init_scores: Vec<f64> = runs.iter().map(|r| r.score).collect();
    let mut warnings = Vec::new();
    let kept = &runs[best];
    if !kept.converged {
        warnings.push(format!(
            "EM did not converge in {} iterations (last change of the mean log-likelihood {:e}, \
             tol {:e}); increase max_iter or tol",
            kept.n_iter, kept.last_change, p.tol
        ));
    }
    let others = runs.iter().enumerate().filter(|(i, r)| *i != best && !r.converged).count();
    if others > 0 {
        warnings.push(format!("{others} of the {} other initialisations did not converge", runs.len() - 1));
    }
    let run = runs.swap_remove(best);
    let mixture = to_mixture(&run.model, &tf)?;
    let n_params = n_parameters(k, d, p.covariance_type);
    let report =
        FitReport::new(run.score, n, n_params, run.n_iter, run.converged, run.history, best, init_scores, warnings);
    Ok(FittedGmm { mixture, covariance_type: p.covariance_type, report })
}

/// The working coordinates, the regularisation in them, and the log-Jacobian.
struct Setup {
    tf: Transform,
    reg: Vec<f64>,
    log_jacobian: f64,
}

fn setup(p: &GmmParams, data: &Dataset) -> Setup {
    let d = data.dim();
    let constant: Vec<bool> = (0..d).map(|j| data.min()[j] == data.max()[j]).collect();
    let tf = match p.scaling {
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
/// a custom stopping rule. [`GmmParams::fit`] is the usual entry point.
///
/// ```
/// use gmm_em::{Dataset, Em, GmmParams};
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let data = Dataset::from_rows(&[0.0, 0.1, 0.2, 5.0, 5.1, 5.3], 1)?;
/// let fit = GmmParams::new(2).n_init(1).max_iter(1).fit(&data)?;
/// let mut em = Em::new(&GmmParams::new(2), &data, fit.mixture())?;
/// let before = em.step()?; // mean log-likelihood of the parameters going in
/// let after = em.score();
/// assert!(after >= before - 1e-12);
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone)]
pub struct Em<'a> {
    data: &'a Dataset,
    tf: Transform,
    reg: Vec<f64>,
    log_jacobian: f64,
    model: Model,
    iteration: usize,
}

impl<'a> Em<'a> {
    /// EM on `data` with the settings of `params` (covariance type, scaling,
    /// regularisation; initialisation, restarts and stopping are ignored), from `start`.
    pub fn new(params: &GmmParams, data: &'a Dataset, start: &Mixture) -> Result<Self> {
        params.check()?;
        if start.dim() != data.dim() {
            return Err(EmError::InvalidInit(format!(
                "dimension {} given, the data has {} columns",
                start.dim(),
                data.dim()
            )));
        }
        let Setup { tf, reg, log_jacobian } = setup(params, data);
        let diag = params.covariance_type == CovarianceType::Diagonal;
        let model = model_from_mixture(start, &tf, start.len(), diag)?;
        Ok(Em { data, tf, reg, log_jacobian, model, iteration: 0 })
    }

    /// One E-step and M-step; returns the mean log-likelihood of the parameters before it.
    pub fn step(&mut self) -> Result<f64> {
        self.iteration += 1;
        let pass = e_step(self.data, &self.tf, &self.model, true);
        self.model = self.model.m_step(&pass.stats, &self.reg, self.iteration)?;
        Ok(pass.sum_log_lik / self.data.n_samples() as f64 + self.log_jacobian)
    }

    /// Mean log-likelihood of the current parameters.
    pub fn score(&self) -> f64 {
        e_step(self.data, &self.tf, &self.model, false).sum_log_lik / self.data.n_samples() as f64 + self.log_jacobian
    }

    /// The current parameters, in the data's coordinates.
    pub fn mixture(&self) -> Result<Mixture> {
        to_mixture(&self.model, &self.tf)
    }
}

/// EM from `model` until the mean log-likelihood changes by less than `tol`.
fn run_em(mut model: Model, data: &Dataset, tf: &Transform, reg: &[f64], p: &GmmParams, log_jac: f64) -> Result<Run> {
    let n = data.n_samples() as f64;
    let mut prev = f64::NEG_INFINITY;
    let mut history = Vec::new();
    let mut converged = false;
    let mut last_change = f64::INFINITY;
    let mut n_iter = 0;
    for it in 1..=p.max_iter {
        // As scikit-learn: the log-likelihood of the parameters going into this M-step.
        let pass = e_step(data, tf, &model, true);
        model = model.m_step(&pass.stats, reg, it)?;
        let ll = pass.sum_log_lik / n;
        history.push(ll + log_jac);
        last_change = ll - prev;
        n_iter = it;
        if last_change.abs() < p.tol {
            converged = true;
            break;
        }
        prev = ll;
    }
    // The score of the parameters actually returned (scikit-learn's `score(X)`, not its
    // `lower_bound_`, which belongs to the parameters before the last M-step).
    let score = e_step(data, tf, &model, false).sum_log_lik / n + log_jac;
    Ok(Run { model, score, n_iter, converged, history, last_change })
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
