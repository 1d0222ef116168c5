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
}

pub(crate) fn fit(params: &ValidGmmParams, data: &Dataset) -> Result<FittedGmm> {
    let p = params.params();
    let (n, d, k) = (data.n_samples(), data.dim(), p.n_components);
    if n < k {
        return Err(EmError::TooFewSamples { n_samples: n, n_components: k });
    }
    if let Init::Params(m) = &p.init
        && m.dim() != d
    {
        return Err(EmError::InvalidInit(format!("dimension {} given, the data has {d} columns", m.dim())));
    }
    let kind = p.covariance_type;
    let setup = setup(p, data);
    let working = Working { data, tf: &setup.tf };
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let n_runs = if matches!(p.init, Init::Params(_)) { 1 } else { p.n_init };
    let mut labels = vec![0usize; n];
    let mut runs: Vec<Run> = Vec::with_capacity(n_runs);
    for _ in 0..n_runs {
        let start = match &p.init {
            Init::Params(m) => model_from_mixture(m, &setup.tf, k, kind)?,
            Init::KMeansPlusPlus | Init::RandomFromData => {
                let seeds = if p.init == Init::KMeansPlusPlus {
                    kmeans_plus_plus(&working, k, &mut rng)
                } else {
                    random_from_data(&working, k, &mut rng)
                };
                working.labels_into(&seeds, &mut labels);
                model_from_labels(&working, &labels, k, kind, &setup.reg)?
            }
            Init::KMeans => {
                let seeds = kmeans_plus_plus(&working, k, &mut rng);
                lloyd(&working, seeds, &mut labels);
                model_from_labels(&working, &labels, k, kind, &setup.reg)?
            }
        };
        let em = Em { data, setup: setup.clone(), model: start, iteration: 0 };
        runs.push(em.run(p.tol, p.max_iter)?);
    }
    // The best final log-likelihood; the first run wins a tie.
    let best = (0..runs.len()).fold(0, |b, i| if runs[i].score > runs[b].score { i } else { b });
    let init_log_likelihoods: Vec<f64> = runs.iter().map(|r| r.score).collect();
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
    fn run(mut self, tol: f64, max_iter: usize) -> Result<Run> {
        let mut prev = f64::NEG_INFINITY;
        let mut history = Vec::new();
        let mut converged = false;
        let mut last_change = f64::INFINITY;
        for _ in 0..max_iter {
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
        Ok(Run { model: self.model, score, n_iter: self.iteration, converged, history, last_change })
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
