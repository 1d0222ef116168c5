//! Choosing the input process: candidates scored by their held-out log score across
//! trials (k-fold over trials), the winner refitted on every trial.

use super::factor_em::fit_factors;
use super::fit::{FactorFit, Knots, PrincipalStart, Residuals};
use super::lookahead::{independent_lookahead_score, lookahead_count, lookahead_log_score};
use super::prior::{FactorPrior, prior_components};
use super::remainder::{Remainder, RemainderFit, RemainderKind};
use super::score::{PriorComponent, independent_integral_score, integral_log_score, trial_rows};
use super::trials::Trials;
use super::variants::{FoldPick, Norms, kept_best, variant_candidates, variant_scores, variants};
use super::{InputProcess, LatentProcess, LatentProcessParts, ScaleClass};
use crate::condition::Conditioner;
use crate::error::GmrError;
use gmm_core::{Gaussian, Mixture};

/// The settings of the process fit (see [`ProcessParams::check`]). [`Default`] is what
/// `hilcps fit` uses.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessParams {
    /// Candidate numbers of trial-level factors (0: no factor, the remainder alone).
    pub factors: Vec<usize>,
    /// Candidate priors of the factors ([`FactorPrior`]).
    pub priors: Vec<FactorPrior>,
    /// Candidate remainders (at least one).
    pub remainders: Vec<RemainderKind>,
    /// Folds of the cross-validation over trials (every trial its own fold when there
    /// are fewer trials).
    pub folds: usize,
    /// At most this many knots of the loadings over the data's time range.
    pub max_knots: usize,
    /// EM iterations of each factor fit.
    pub em_iterations: usize,
    /// At most this many components in a kernel prior (`None`: one per training
    /// trial). The kernels are merged by Runnalls' method down to it, and the candidate
    /// is scored with the merged prior it will predict with. A prediction carries every
    /// prior component beside each state component, exactly (they never multiply), and
    /// everything downstream (box probabilities, HDRs, figures) evaluates each: 16, the
    /// paper's cap, keeps a prediction from a known start at 16 components. On the
    /// training fixture the merged prior also scores higher than the full one.
    pub prior_components: Option<usize>,
    /// Spreads `d` of the trial scale's two classes (scales `1 - d` and `1 + d`,
    /// equally likely: [`ScaleClass::pair`]) tried on the best candidate, with and
    /// without the condition intervals, each in `(0, 1)`; one wins only by a held-out
    /// gain of more than one standard error ([`Candidate::cv_gain_se`]). Empty: no
    /// classes.
    pub scale_spreads: Vec<f64>,
    /// Condition intervals tried on the best candidate, with and without the scale
    /// classes, each given as the number of rows a trial keeps: the interval is the
    /// median trial's duration over it ([`LatentProcess::conditions_on`]). Each must be
    /// at least 1; one wins only by a held-out gain of more than one standard error.
    /// Empty: every row.
    pub condition_rows: Vec<usize>,
}

impl Default for ProcessParams {
    fn default() -> Self {
        ProcessParams {
            factors: vec![0, 1, 2, 4, 6, 8, 12],
            priors: vec![
                FactorPrior::Gaussian,
                FactorPrior::Kernel(0.0),
                FactorPrior::Kernel(0.25),
                FactorPrior::Kernel(0.5),
                FactorPrior::Clusters(2),
                FactorPrior::Clusters(4),
                FactorPrior::Clusters(8),
            ],
            remainders: vec![RemainderKind::White, RemainderKind::Ar1, RemainderKind::Increments],
            folds: 5,
            max_knots: 40,
            em_iterations: 20,
            prior_components: Some(16),
            scale_spreads: vec![0.4, 0.7, 0.9],
            condition_rows: vec![64, 16],
        }
    }
}

/// Checked [`ProcessParams`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValidProcessParams(ProcessParams);

impl ProcessParams {
    /// Checks the settings: at least one factor count and bandwidth, bandwidths finite
    /// and `>= 0`, at least 2 folds and 1 knot.
    pub fn check(&self) -> Result<ValidProcessParams, GmrError> {
        let bad = |s: String| Err(GmrError::InvalidParams(s));
        if self.factors.is_empty() {
            return bad("no candidate factor count".into());
        }
        if self.priors.is_empty() {
            return bad("no candidate prior".into());
        }
        if self.remainders.is_empty() {
            return bad("no candidate remainder".into());
        }
        if let Some(e) = self.priors.iter().find_map(|p| p.check().err()) {
            return bad(e);
        }
        if self.folds < 2 {
            return bad(format!("at least 2 folds are needed, got {}", self.folds));
        }
        if self.max_knots == 0 {
            return bad("at least 1 knot is needed".into());
        }
        if self.prior_components == Some(0) {
            return bad("a prior needs at least 1 component".into());
        }
        if let Some(d) = self.scale_spreads.iter().find(|d| !(**d > 0.0 && **d < 1.0)) {
            return bad(format!("scale spread {d} is not a number in (0, 1)"));
        }
        if self.condition_rows.contains(&0) {
            return bad("a trial keeps at least 1 row (condition_rows has a 0)".into());
        }
        Ok(ValidProcessParams(self.clone()))
    }
}

/// One candidate process and its held-out score.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// A readable name, e.g. `factors 4, prior kde(0.25), remainder ar(1)`.
    pub name: String,
    /// Trial-level factors (`None` for the independent model).
    pub factors: Option<usize>,
    /// The factors' prior (`None` without factors).
    pub prior: Option<FactorPrior>,
    /// The remainder's kind (white for the independent model).
    pub remainder: RemainderKind,
    /// The spread of the trial scale's classes ([`ScaleClass::pair`]; 0: one class).
    pub scale_spread: f64,
    /// The condition interval in seconds ([`LatentProcess::conditions_on`]; 0: every
    /// row).
    pub condition_interval: f64,
    /// The held-out log score of the inputs' running integrals (what the fit chooses
    /// by): the log density of each input's integrals of order 1, 2 and 3 at a
    /// quarter, half, three quarters and the end of each held-out trial, each on its
    /// own, under the candidate fitted without the trial; summed and divided by the
    /// number of such integrals (nats per integral).
    pub cv_integral_score: f64,
    /// The held-out log score of predictions issued mid-trial: at a quarter and half
    /// of each held-out trial, given its inputs so far (the latent state conditioned
    /// on them exactly), the log density of each input's integrals of order 1 and 2
    /// over the next quarter of the trial, at its half and end (nats per integral).
    pub cv_lookahead_score: f64,
    /// What the fit chooses by: the mean of the two scores, predictions from the start
    /// and mid-trial weighing the same.
    pub cv_score: f64,
    /// For a variant of the best candidate (scale classes, a condition interval): its
    /// gain in `cv_score` over that candidate, summed over the held-out trials' shares.
    /// 0 for the others.
    pub cv_gain: f64,
    /// The gain's standard error: `sqrt(trials)` times the per-trial gains' standard
    /// deviation. A variant is kept only when its gain is larger (the one-standard-error
    /// rule). 0 for the others.
    pub cv_gain_se: f64,
}

/// What the fit chose and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessReport {
    /// Every candidate, in the order tried; the chosen one has the highest `cv_score`.
    pub candidates: Vec<Candidate>,
    /// The index of the chosen candidate.
    pub chosen: usize,
    /// Folds of the cross-validation.
    pub folds: usize,
    /// Trials and rows used.
    pub trials: usize,
    /// Rows over all trials.
    pub rows: usize,
    /// Knots of the loadings.
    pub knots: usize,
}

/// A fitted process and its report.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedProcess {
    /// The chosen process, refitted on every trial.
    pub process: InputProcess,
    /// The candidates' scores.
    pub report: ProcessReport,
}

/// One task's held-out totals per candidate: from the start, and mid-trial.
type FoldScores = (Vec<f64>, Vec<f64>);

/// A task's totals and what its fold fitted (kept for the scale classes' scores).
type FoldResult = Result<(FoldScores, FoldFit), GmrError>;

/// One fold's fit at one factor count: the factors, each remainder kind's remainder
/// (in the order of the candidate kinds) and each prior's components (in the order
/// of the candidate priors; one empty prior without factors).
struct FoldFit {
    factors: FactorFit,
    remainders: Vec<Remainder>,
    priors: Vec<Vec<PriorComponent>>,
}

/// A latent candidate's structure.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Spec {
    factors: usize,
    prior: FactorPrior,
    remainder: RemainderKind,
}

impl Spec {
    fn name(&self) -> String {
        let rem = self.remainder.name();
        if self.factors == 0 {
            return format!("factors 0, remainder {rem}");
        }
        format!("factors {}, prior {}, remainder {rem}", self.factors, self.prior.name())
    }
}

impl ValidProcessParams {
    /// The settings.
    pub fn params(&self) -> &ProcessParams {
        &self.0
    }

    /// Fits the candidates to `trials` (whose inputs are `gmr`'s outputs, in order, and
    /// whose times are `gmr`'s conditioning value), scores each on the trials it was
    /// not fitted to, and refits the best on every trial.
    pub fn fit(&self, gmr: &Conditioner, trials: &Trials) -> Result<FittedProcess, GmrError> {
        let p = &self.0;
        let n = trials.len();
        if n < 3 {
            return Err(GmrError::TooLittleData(format!(
                "{n} trials; choosing a process by held-out score needs at least 3"
            )));
        }
        let res = Residuals::new(gmr, trials)?;
        let m = res.m;
        check_variation(&res, trials)?;
        let step = res.median_step();
        let (lo, hi) = trials.time_range();
        let knots = Knots::new(lo, hi, step, p.max_knots);
        let folds = p.folds.min(n);
        let fold_of = |j: usize| j % folds;
        // The largest training set has n - ceil(n / folds) trials; more factors than
        // that cannot be told apart.
        let smallest_train = n - n.div_ceil(folds);
        let ranks: Vec<usize> = p.factors.iter().copied().filter(|&r| r < smallest_train).collect();
        if ranks.is_empty() {
            return Err(GmrError::InvalidParams(format!(
                "no candidate factor count is below {smallest_train}, the trials in the smallest training fold \
                 ({:?} asked)",
                p.factors
            )));
        }
        let mut specs = Vec::new();
        let mut kinds = p.remainders.clone();
        kinds.dedup();
        for &r in &ranks {
            for &remainder in &kinds {
                if r == 0 {
                    specs.push(Spec { factors: 0, prior: FactorPrior::Gaussian, remainder });
                } else {
                    specs.extend(p.priors.iter().map(|&prior| Spec { factors: r, prior, remainder }));
                }
            }
        }
        let split = |f: usize| -> (Vec<usize>, Vec<usize>) {
            ((0..n).filter(|&j| fold_of(j) != f).collect(), (0..n).filter(|&j| fold_of(j) == f).collect())
        };
        // One task per fold and factor count (35 on the defaults, so that 2 threads
        // share them evenly), each with its fold's principal start. Start `folds` is
        // every trial's, for the refit: computed beside the folds' (fold `folds` holds
        // no trial).
        let start_of = |f: usize| PrincipalStart::new(&res, &split(f).0, &knots);
        let tasks: Vec<(usize, usize)> = (0..folds).flat_map(|f| ranks.iter().map(move |&r| (f, r))).collect();
        let per_task = |starts: &[PrincipalStart], (f, r): (usize, usize)| -> FoldResult {
            let (train, test) = split(f);
            let mut totals = vec![0.0; specs.len()];
            let mut ahead = vec![0.0; specs.len()];
            let fit = fit_factors(&res, &train, &knots, r, p.em_iterations, &starts[f])?;
            let remainders = RemainderFit::new(&res, &train, &knots, &fit, step);
            // The priors do not depend on the remainder: built once, in the order the
            // specs of each remainder list them (one empty prior without factors).
            let priors: Vec<Vec<PriorComponent>> = if r == 0 {
                vec![Vec::new()]
            } else {
                p.priors
                    .iter()
                    .map(|&prior| prior_components(&fit, prior, p.prior_components))
                    .collect::<Result<_, _>>()?
            };
            // Each remainder's candidates, in the order of `priors`.
            let picked: Vec<Vec<usize>> = kinds
                .iter()
                .map(|&kind| {
                    (0..specs.len()).filter(|&s| specs[s].factors == r && specs[s].remainder == kind).collect()
                })
                .collect();
            debug_assert!(picked.iter().all(|p| p.len() == priors.len()));
            let rems: Vec<Remainder> = kinds.iter().map(|&kind| remainders.remainder(kind)).collect();
            for &j in &test {
                let rows = trial_rows(&res.trials[j], &knots, &fit, m);
                let integral = integral_log_score(&res.trials[j], &rows, &rems, &priors, &[ScaleClass::ONE], m, step);
                for (scores, picked) in integral.iter().zip(&picked) {
                    for (&s, v) in picked.iter().zip(scores) {
                        totals[s] += v;
                    }
                }
                for (rem, picked) in rems.iter().zip(&picked) {
                    let look =
                        lookahead_log_score(&res.trials[j], &rows, rem, &priors, &[ScaleClass::ONE], 0.0, m, step);
                    for (&s, v) in picked.iter().zip(&look) {
                        ahead[s] += v;
                    }
                }
            }
            Ok(((totals, ahead), FoldFit { factors: fit, remainders: rems, priors }))
        };
        #[cfg(feature = "rayon")]
        let (starts, task_totals) = {
            use rayon::prelude::*;
            let starts: Vec<PrincipalStart> = (0..=folds).into_par_iter().map(start_of).collect();
            let totals = largest_first(&tasks, |&(_, r)| r, |&t| per_task(&starts, t));
            (starts, totals)
        };
        #[cfg(not(feature = "rayon"))]
        let (starts, task_totals) = {
            let starts: Vec<PrincipalStart> = (0..=folds).map(start_of).collect();
            let totals: Vec<FoldResult> = tasks.iter().map(|&t| per_task(&starts, t)).collect();
            (starts, totals)
        };
        // Each candidate's totals come from its own factor count's tasks alone, summed
        // over the folds in order: the same bits whatever the thread count.
        let mut totals = vec![0.0; specs.len()];
        let mut ahead = vec![0.0; specs.len()];
        let mut fits = Vec::with_capacity(tasks.len());
        for t in task_totals {
            let ((t, a), fit) = t?;
            fits.push(fit);
            for (sum, v) in totals.iter_mut().zip(t) {
                *sum += v;
            }
            for (sum, v) in ahead.iter_mut().zip(a) {
                *sum += v;
            }
        }
        let rows = res.trials.iter().map(|t| t.times.len()).sum::<usize>();
        let integrals = (n * m * 12) as f64;
        let independent: f64 = res.trials.iter().map(|t| independent_integral_score(t, m, step)).sum();
        let lookaheads = res.trials.iter().map(|t| lookahead_count(t.times.len(), m)).sum::<usize>().max(1) as f64;
        let independent_ahead: f64 = res.trials.iter().map(|t| independent_lookahead_score(t, m, step)).sum();
        let score = |a: f64, b: f64| 0.5 * (a / integrals + b / lookaheads);
        let mut candidates = vec![Candidate {
            name: "independent".into(),
            factors: None,
            prior: None,
            remainder: RemainderKind::White,
            scale_spread: 0.0,
            condition_interval: 0.0,
            cv_gain: 0.0,
            cv_gain_se: 0.0,
            cv_integral_score: independent / integrals,
            cv_lookahead_score: independent_ahead / lookaheads,
            cv_score: score(independent, independent_ahead),
        }];
        candidates.extend(specs.iter().zip(totals.iter().zip(&ahead)).map(|(s, (t, a))| Candidate {
            name: s.name(),
            factors: Some(s.factors),
            prior: (s.factors > 0).then_some(s.prior),
            remainder: s.remainder,
            scale_spread: 0.0,
            condition_interval: 0.0,
            cv_gain: 0.0,
            cv_gain_se: 0.0,
            cv_integral_score: t / integrals,
            cv_lookahead_score: a / lookaheads,
            cv_score: score(*t, *a),
        }));
        // The first best wins: candidates are listed simplest first.
        let best =
            |c: &[Candidate]| (0..c.len()).fold(0, |best, i| if c[i].cv_score > c[best].cv_score { i } else { best });
        let mut chosen = best(&candidates);
        let chosen_spec = (chosen > 0).then(|| specs[chosen - 1]);
        let (mut classes, mut interval) = (vec![ScaleClass::ONE], 0.0);
        if let Some(spec) = chosen_spec
            && let variants = variants(p, res.median_duration(), step)
            && !variants.is_empty()
        {
            // The trial scale's classes and the condition intervals on the best
            // candidate, from the same folds' fits.
            let kind = kinds.iter().position(|&k| k == spec.remainder).expect("the spec's kind is a candidate");
            let prior = if spec.factors == 0 {
                0
            } else {
                p.priors.iter().position(|&q| q == spec.prior).expect("the spec's prior is a candidate")
            };
            let fold_fits: Vec<FoldPick<'_>> = (0..folds)
                .map(|f| {
                    let fit = &fits[tasks.iter().position(|&t| t == (f, spec.factors)).expect("a task per fold")];
                    FoldPick { factors: &fit.factors, remainder: &fit.remainders[kind], prior: &fit.priors[prior] }
                })
                .collect();
            let scored = variant_scores(&res, &knots, step, &variants, &fold_fits, &split);
            let first = candidates.len();
            let norms = Norms { integrals, lookaheads };
            let found = variant_candidates(&candidates[chosen], &spec.name(), &variants, &scored, norms);
            candidates.extend(found);
            if let Some(with) = kept_best(&candidates[first..]).map(|i| first + i) {
                classes = ScaleClass::pair(candidates[with].scale_spread);
                interval = candidates[with].condition_interval;
                chosen = with;
            }
        }
        let process = match chosen_spec {
            None => InputProcess::Independent,
            Some(spec) => {
                InputProcess::Latent(Box::new(refit(&res, &knots, step, spec, p, &starts[folds], classes, interval)?))
            }
        };
        let report = ProcessReport { candidates, chosen, folds, trials: n, rows, knots: knots.len() };
        Ok(FittedProcess { process, report })
    }
}

/// Every input must vary within some trial: a constant input has no residual to model.
fn check_variation(res: &Residuals, trials: &Trials) -> Result<(), GmrError> {
    let m = res.m;
    for d in 0..m {
        let varies = trials.iter().any(|t| {
            let first = t.inputs[d];
            (0..t.len()).any(|k| t.inputs[k * m + d] != first)
        });
        if !varies {
            let t = trials.trial(0);
            return Err(GmrError::BadTrial {
                trial: t.label.to_string(),
                line: t.lines[0],
                reason: format!("input {d} never changes within a trial: it has zero residual variance"),
            });
        }
    }
    Ok(())
}

/// The chosen candidate fitted on every trial (`start`: every trial's principal start),
/// with the trial scale's `classes` and the `condition_interval`.
#[allow(clippy::too_many_arguments)]
fn refit(
    res: &Residuals,
    knots: &Knots,
    step: f64,
    spec: Spec,
    p: &ProcessParams,
    start: &PrincipalStart,
    classes: Vec<ScaleClass>,
    condition_interval: f64,
) -> Result<LatentProcess, GmrError> {
    let all: Vec<usize> = (0..res.trials.len()).collect();
    let fit = fit_factors(res, &all, knots, spec.factors, p.em_iterations, start)?;
    let rem = RemainderFit::new(res, &all, knots, &fit, step).remainder(spec.remainder);
    // A white input's rate is never used; 1 / step keeps files readable.
    let ar_rate = rem.blocks.iter().zip(&rem.share).map(|(b, &c)| if c > 0.0 { b.rate } else { 1.0 / step }).collect();
    let ar_slow_rate = rem.blocks.iter().zip(&rem.share).map(|(b, &c)| if c > 0.0 { b.slow } else { 0.0 }).collect();
    let ar_share = rem.share;
    let prior = match prior_components(&fit, spec.prior, p.prior_components)? {
        comps if comps.is_empty() => None,
        comps => {
            let weights = comps.iter().map(|c| c.weight).collect();
            let gs = comps.into_iter().map(|c| Gaussian::new(c.mean, c.cov)).collect::<Result<Vec<_>, _>>()?;
            Some(Mixture::normalised(weights, gs)?)
        }
    };
    LatentProcess::new(LatentProcessParts {
        knots: knots.times.clone(),
        loadings: fit.loadings,
        factors: spec.factors,
        remainder_variance: fit.variance,
        ar_rate,
        ar_share,
        ar_slow_rate,
        prior,
        scale_classes: if classes == [ScaleClass::ONE] { Vec::new() } else { classes },
        condition_interval,
    })
}

/// `run` of every task, in the order of `tasks`, computed on the thread pool largest
/// first: each thread takes the largest task left (by `size`) when it is free, so the
/// last to finish are the smallest and the threads finish together. Each result is
/// the task's own, whatever thread ran it.
#[cfg(feature = "rayon")]
fn largest_first<T: Sync, R: Send>(tasks: &[T], size: impl Fn(&T) -> usize, run: impl Fn(&T) -> R + Sync) -> Vec<R> {
    use rayon::prelude::*;
    let mut order: Vec<usize> = (0..tasks.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(size(&tasks[i])));
    // `par_bridge` hands the tasks out one at a time, in this order.
    let mut done: Vec<(usize, R)> = order.iter().par_bridge().map(|&i| (i, run(&tasks[i]))).collect();
    done.sort_by_key(|d| d.0);
    done.into_iter().map(|d| d.1).collect()
}
