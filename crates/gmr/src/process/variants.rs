//! The variants of the best candidate: the trial scale's classes and the condition
//! intervals, scored on the same folds' fits and kept only by the one-standard-error
//! rule (`docs/decisions.md`).

use super::ScaleClass;
use super::fit::{FactorFit, Knots, Residuals};
use super::lookahead::lookahead_log_score;
use super::remainder::Remainder;
use super::score::{PriorComponent, integral_log_score, trial_rows};
use super::select::{Candidate, ProcessParams};

/// The best candidate's fit in one fold.
pub(super) struct FoldPick<'a> {
    pub factors: &'a FactorFit,
    pub remainder: &'a Remainder,
    pub prior: &'a Vec<PriorComponent>,
}

/// The variants of the best candidate tried after it: each spread of the scale
/// classes (0: one class) with each condition interval (0: every row; the others the
/// median trial `duration` over each of `condition_rows`, those longer than the data's
/// `step` and once each: a shorter one takes every row too), the plain candidate left
/// out.
pub(super) fn variants(p: &ProcessParams, duration: f64, step: f64) -> Vec<(f64, f64)> {
    let spreads = once_each(std::iter::once(0.0).chain(p.scale_spreads.iter().copied()));
    let intervals = once_each(
        std::iter::once(0.0).chain(p.condition_rows.iter().map(|&n| duration / n as f64).filter(|&d| d > step)),
    );
    let all = spreads.iter().flat_map(|&s| intervals.iter().map(move |&i| (s, i)));
    all.filter(|&(s, i)| s > 0.0 || i > 0.0).collect()
}

/// The values in order, each only at its first appearance.
fn once_each(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for v in values {
        if !out.contains(&v) {
            out.push(v);
        }
    }
    out
}

/// The held-out scores of a variant: the totals (from the start, mid-trial) and each
/// held-out trial's, in the order of the folds.
pub(super) struct VariantScore {
    total: (f64, f64),
    trials: Vec<(f64, f64)>,
}

/// The standard error of a sum of `n` independent terms of which `x` are draws: `sqrt(n)`
/// times their sample standard deviation (0 for fewer than 2).
fn sum_standard_error(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    if x.len() < 2 {
        return 0.0;
    }
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (n * var).sqrt()
}

/// The held-out scores of the best candidate itself (first) and with each variant
/// `(scale spread, condition interval)`, from each fold's fit (`fold_fits`), the totals
/// summed over the folds in order. The score from the start does not depend on the
/// interval: it is computed once per spread.
pub(super) fn variant_scores(
    res: &Residuals,
    knots: &Knots,
    step: f64,
    variants: &[(f64, f64)],
    fold_fits: &[FoldPick<'_>],
    split: &(dyn Fn(usize) -> (Vec<usize>, Vec<usize>) + Sync),
) -> Vec<VariantScore> {
    let m = res.m;
    let all: Vec<(f64, f64)> = std::iter::once((0.0, 0.0)).chain(variants.iter().copied()).collect();
    // Per fold: per variant, each held-out trial's (from the start, mid-trial).
    let per_fold = |f: usize| -> Vec<Vec<(f64, f64)>> {
        let test = split(f).1;
        let pick = &fold_fits[f];
        let (priors, rems) = (std::slice::from_ref(pick.prior), std::slice::from_ref(pick.remainder));
        let mut out = vec![Vec::with_capacity(test.len()); all.len()];
        for &j in &test {
            let rows = trial_rows(&res.trials[j], knots, pick.factors, m);
            let mut integral: Option<(f64, f64)> = None;
            for (o, &(spread, interval)) in out.iter_mut().zip(&all) {
                let classes = ScaleClass::pair(spread);
                let from_start = match integral {
                    Some((s, v)) if s == spread => v,
                    _ => integral_log_score(&res.trials[j], &rows, rems, priors, &classes, m, step)[0][0],
                };
                integral = Some((spread, from_start));
                let ahead =
                    lookahead_log_score(&res.trials[j], &rows, pick.remainder, priors, &classes, interval, m, step);
                o.push((from_start, ahead[0]));
            }
        }
        out
    };
    let folds = fold_fits.len();
    #[cfg(feature = "rayon")]
    let per: Vec<Vec<Vec<(f64, f64)>>> = {
        use rayon::prelude::*;
        (0..folds).into_par_iter().map(per_fold).collect()
    };
    #[cfg(not(feature = "rayon"))]
    let per: Vec<Vec<Vec<(f64, f64)>>> = (0..folds).map(per_fold).collect();
    (0..all.len())
        .map(|v| {
            let (mut total, mut trials) = ((0.0, 0.0), Vec::new());
            for fold in &per {
                let (mut a, mut b) = (0.0, 0.0);
                for &(x, y) in &fold[v] {
                    a += x;
                    b += y;
                }
                total.0 += a;
                total.1 += b;
                trials.extend_from_slice(&fold[v]);
            }
            VariantScore { total, trials }
        })
        .collect()
}

/// What a candidate's totals are divided by: the numbers of integrals from the start
/// and of look-ahead integrals.
#[derive(Debug, Clone, Copy)]
pub(super) struct Norms {
    pub integrals: f64,
    pub lookaheads: f64,
}

impl Norms {
    /// A trial's (or the total's) share of `cv_score`: the mean of the two scores.
    fn share(self, (t, a): (f64, f64)) -> f64 {
        0.5 * (t / self.integrals + a / self.lookaheads)
    }
}

/// The candidates of the variants `(spread, interval)` of `base` (named `name`), from
/// their scores (`scored`: `base`'s first, then the variants' in order).
pub(super) fn variant_candidates(
    base: &Candidate,
    name: &str,
    variants: &[(f64, f64)],
    scored: &[VariantScore],
    norms: Norms,
) -> Vec<Candidate> {
    variants
        .iter()
        .zip(&scored[1..])
        .map(|(&(spread, every), v)| {
            let (t, a) = v.total;
            // Each trial's share of the score, and of the variant's gain over `base`.
            let gains: Vec<f64> =
                v.trials.iter().zip(&scored[0].trials).map(|(&x, &b)| norms.share(x) - norms.share(b)).collect();
            let mut name = name.to_string();
            if spread > 0.0 {
                name += &format!(", scales pair({spread})");
            }
            if every > 0.0 {
                name += &format!(", conditioned every {every:.4} s");
            }
            Candidate {
                name,
                scale_spread: spread,
                condition_interval: every,
                cv_integral_score: t / norms.integrals,
                cv_lookahead_score: a / norms.lookaheads,
                cv_score: norms.share((t, a)),
                cv_gain: gains.iter().sum(),
                cv_gain_se: sum_standard_error(&gains),
                ..base.clone()
            }
        })
        .collect()
}

/// The variant kept, if any (its index in `variants`): a variant adds structure to the
/// best candidate, so it is kept only when its gain is more than one standard error
/// (the one-standard-error rule: a near tie is not decided by the folds' noise), and
/// of those the first best wins.
pub(super) fn kept_best(variants: &[Candidate]) -> Option<usize> {
    let kept = (0..variants.len()).filter(|&i| variants[i].cv_gain > variants[i].cv_gain_se);
    kept.reduce(|b, i| if variants[i].cv_score > variants[b].cv_score { i } else { b })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each spread with each interval, the plain candidate left out; an interval no
    /// longer than the step (it would take every row) and repeats dropped.
    #[test]
    fn the_variants_are_each_spread_with_each_distinct_interval() {
        let p = ProcessParams {
            scale_spreads: vec![0.4, 0.4],
            condition_rows: vec![10, 10, 4, 1000],
            ..Default::default()
        };
        // Duration 2 s, step 0.01 s: 0.2 s, 0.5 s; 2 / 1000 is below the step.
        let got = variants(&p, 2.0, 0.01);
        assert_eq!(got, [(0.0, 0.2), (0.0, 0.5), (0.4, 0.0), (0.4, 0.2), (0.4, 0.5)]);
        let none = ProcessParams { scale_spreads: vec![], condition_rows: vec![], ..Default::default() };
        assert!(variants(&none, 2.0, 0.01).is_empty());
    }
}
