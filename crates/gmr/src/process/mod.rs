//! The human's input process: how the inputs of one trial deviate from the regression's
//! mean over time.
//!
//! GMR gives `P(u | t)` at each time on its own. Drawing every step's input
//! independently from it (the paper's model, [`InputProcess::Independent`]) makes the
//! deviations of a trial average out, while a real operator's deviations persist: one
//! who swerves left keeps swerving left. [`LatentProcess`] models what GMR leaves over,
//! the standardised residual
//!
//! ```text
//! eps_k = S(t_k)^-1 (u_k - m(t_k)),   m, S S^T: the mean and covariance of P(u | t_k),
//! ```
//!
//! as a linear-Gaussian process with a latent state `h`:
//!
//! ```text
//! eps_k   = Lambda(t_k) f + sd(t_k) (sqrt(c) y(t_k) + sqrt(1 - c) w_k)
//! f       ~ a Gaussian mixture (the trial's factors: constant over the trial)
//! y       a unit-variance stationary process per input, white w_k
//! ```
//!
//! `Lambda(t)` (the factor loadings) and `sd(t)^2` (the remainder's variance) are
//! piecewise linear between knots. `y` is an AR(1) (`corr(tau) = exp(-a tau)`, one
//! state) or the increments of a stationary two-rate process (`corr(tau) = (a e^(-a
//! tau) - b e^(-b tau)) / (a - b)`, two states, no long-run variance); an input with `c
//! = 0` has a white remainder and no state (see `remainder`). The latent state is `h =
//! [f; remainder states]`: given it, `eps_k` and so `u_k = m(t_k) + S(t_k) eps_k` are
//! linear-Gaussian, so a state mixture pushed through `x' = A x + B u` with `h`
//! carried beside `x` stays an exact Gaussian mixture
//! ([`LatentProcess::observation_into`], [`LatentProcess::transition_into`] give the
//! matrices).
//!
//! [`ProcessParams`] fits the process to trials ([`Trials`]) and chooses among candidate
//! processes (the independent model, factor counts, factor priors, white, AR(1) or
//! increments remainder) by their held-out log score across trials
//! ([`ProcessReport`]).

mod blocks;
mod estep;
mod factor_em;
mod fit;
#[cfg(feature = "serde")]
mod json;
mod knot_forms;
mod lookahead;
mod posterior;
mod prior;
mod remainder;
mod score;
mod select;
mod simd;
mod trials;
mod variants;

pub use prior::FactorPrior;
pub use remainder::RemainderKind;
pub use select::{Candidate, FittedProcess, ProcessParams, ProcessReport, ValidProcessParams};
pub use trials::{MIN_TRIAL_ROWS, Trial, TrialRow, Trials};

use crate::error::GmrError;
use gmm_core::{Gaussian, Mixture};
use remainder::RemainderBlock;

/// How the inputs of a trial are correlated in time.
#[derive(Debug, Clone, PartialEq)]
pub enum InputProcess {
    /// The paper's model: each step's input drawn independently from `P(u | t_k)`.
    Independent,
    /// A latent linear-Gaussian process on the standardised residual.
    Latent(Box<LatentProcess>),
}

impl InputProcess {
    /// `"independent"` or `"latent"`: the name files and reports use.
    pub fn kind(&self) -> &'static str {
        match self {
            InputProcess::Independent => "independent",
            InputProcess::Latent(_) => "latent",
        }
    }

    /// The latent process, if any.
    pub fn latent(&self) -> Option<&LatentProcess> {
        match self {
            InputProcess::Independent => None,
            InputProcess::Latent(p) => Some(p),
        }
    }
}

/// The parts of a [`LatentProcess`], checked by [`LatentProcess::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct LatentProcessParts {
    /// Knot times, strictly increasing (at least one).
    pub knots: Vec<f64>,
    /// The factor loadings `Lambda` at each knot: `knots x inputs x factors`, row-major.
    pub loadings: Vec<f64>,
    /// The number of factors `r` (may be 0: no trial-level factor).
    pub factors: usize,
    /// The remainder's variance `sd^2` at each knot: `knots x inputs`.
    pub remainder_variance: Vec<f64>,
    /// Per input, the correlated remainder's (fast) rate `a` (1/s, positive).
    pub ar_rate: Vec<f64>,
    /// Per input, the correlated remainder's share `c` of the remainder's variance, in
    /// `[0, 1]` (0: white).
    pub ar_share: Vec<f64>,
    /// Per input, the slow rate `b` (1/s, `>= 0`) of the increments remainder; 0 is the
    /// AR(1) of rate `a`.
    pub ar_slow_rate: Vec<f64>,
    /// The factors' distribution (dimension `factors`; `None` when there are none).
    pub prior: Option<Mixture>,
    /// The trial scale's classes ([`ScaleClass`]): a trial's whole residual is `sqrt(s)`
    /// times the process above, `s` drawn once per trial. Empty: one class of scale 1.
    pub scale_classes: Vec<ScaleClass>,
    /// Which of the inputs seen so far the latent state is conditioned on online
    /// ([`LatentProcess::conditions_on`]): the first row in each interval of this length
    /// on the process's time axis, and the latest row. 0: every row.
    pub condition_interval: f64,
}

/// One class of a trial's residual scale: with probability `weight` a trial's residual
/// `eps` is `sqrt(scale)` times the unit process, the factors' part and the remainder
/// alike (some operators deviate more than others, over the whole trial). Given the
/// class, everything stays linear-Gaussian: a class is one more latent component whose
/// images' means are `sqrt(scale)` and covariances `scale` times the unit ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleClass {
    /// The class's probability.
    pub weight: f64,
    /// The variance scale `s > 0`.
    pub scale: f64,
}

impl ScaleClass {
    /// The unit class: probability 1, scale 1.
    pub const ONE: ScaleClass = ScaleClass { weight: 1.0, scale: 1.0 };

    /// Two equally likely classes of scale `1 - spread` and `1 + spread` (`spread` in
    /// `[0, 1)`): the same mean scale as one class, a kurtosis `1 + spread^2` times a
    /// Gaussian's.
    pub fn pair(spread: f64) -> Vec<ScaleClass> {
        if spread == 0.0 {
            return vec![ScaleClass::ONE];
        }
        vec![ScaleClass { weight: 0.5, scale: 1.0 - spread }, ScaleClass { weight: 0.5, scale: 1.0 + spread }]
    }
}

/// The hat-function weights of `t` on increasing `knots`: `(i, w)` with `t` weighted
/// `1 - w` on knot `i` and `w` on knot `i + 1` (clamped to the end knots outside them).
/// The one rule of the fit and of the fitted process.
pub(crate) fn hat(knots: &[f64], t: f64) -> (usize, f64) {
    let g = knots.len();
    if g == 1 || !(t > knots[0]) {
        return (0, 0.0);
    }
    if t >= knots[g - 1] {
        return (g - 2, 1.0);
    }
    let i = knots.partition_point(|&x| x <= t) - 1;
    (i, (t - knots[i]) / (knots[i + 1] - knots[i]))
}

/// [`LatentProcess::conditions_on`] with condition interval `d`: the one rule of the
/// fit's scores and of the online filter.
pub(crate) fn conditioned_row(d: f64, t: f64, last: Option<f64>) -> bool {
    match last {
        Some(last) if d > 0.0 => match (interval_index(t, d), interval_index(last, d)) {
            (Some(now), Some(before)) => now > before,
            // An interval too small for the times' range: every row.
            _ => true,
        },
        _ => true,
    }
}

/// The interval `j` with `t` in `[j d, (j + 1) d)`, a quotient within `1e-9` of a whole
/// number counting as on its boundary: a log's times and the online grid's `start + k
/// dt` round differently, and a row on a boundary must fall on the same side of it in
/// both. `None` when the quotient is not finite.
fn interval_index(t: f64, d: f64) -> Option<f64> {
    let q = t / d;
    let whole = q.round();
    q.is_finite().then(|| if (q - whole).abs() <= 1e-9 * whole.abs().max(1.0) { whole } else { q.floor() })
}

/// The remainder's standard deviation of input `d` between knots `i` and `j` at hat
/// weight `w`.
fn sd_at(p: &LatentProcess, d: usize, i: usize, j: usize, w: f64) -> f64 {
    let (m, var) = (p.inputs, &p.parts.remainder_variance);
    ((1.0 - w) * var[i * m + d] + w * var[j * m + d]).max(0.0).sqrt()
}

/// Writes a row-major 2 x 2 `block` (its leading `n x n`) at `(at, at)` of a `p x p`
/// matrix.
fn place(block: &[f64; 4], n: usize, at: usize, p: usize, out: &mut [f64]) {
    for a in 0..n {
        for b in 0..n {
            out[(at + a) * p + at + b] = block[a * 2 + b];
        }
    }
}

/// A fitted latent input process (see the module docs of `gmr::process`).
#[derive(Debug, Clone, PartialEq)]
pub struct LatentProcess {
    parts: LatentProcessParts,
    inputs: usize,
    /// The inputs with a correlated remainder, in order: input, block, first state.
    blocks: Vec<(usize, RemainderBlock, usize)>,
    /// The scale classes, [`ScaleClass::ONE`] alone when the parts list none.
    classes: Vec<ScaleClass>,
}

impl LatentProcess {
    /// Checks the parts: finite values, increasing knots, matching sizes, variances
    /// `>= 0`, rates `> 0`, shares in `[0, 1]`, a prior of dimension `factors`, scale
    /// classes of positive scales whose weights are positive and sum to 1. Errors name
    /// the field.
    pub fn new(parts: LatentProcessParts) -> Result<Self, GmrError> {
        let bad = |field: &str, reason: String| Err(GmrError::InvalidProcess { field: field.into(), reason });
        let g = parts.knots.len();
        if g == 0 {
            return bad("knots", "at least one knot is needed".into());
        }
        if let Some(i) = parts.knots.iter().position(|t| !t.is_finite()) {
            return bad("knots", format!("entry {i} is not finite"));
        }
        if let Some(i) = (1..g).find(|&i| !(parts.knots[i] > parts.knots[i - 1])) {
            return bad("knots", format!("not strictly increasing at entry {i}"));
        }
        let m = parts.ar_rate.len();
        if m == 0 {
            return bad("ar_rate", "one entry per input is needed".into());
        }
        if parts.ar_share.len() != m {
            return bad("ar_share", format!("{} entries for {m} inputs", parts.ar_share.len()));
        }
        if parts.ar_slow_rate.len() != m {
            return bad("ar_slow_rate", format!("{} entries for {m} inputs", parts.ar_slow_rate.len()));
        }
        if parts.remainder_variance.len() != g * m {
            return bad(
                "remainder_variance",
                format!("{} entries, expected {g} x {m}", parts.remainder_variance.len()),
            );
        }
        if parts.loadings.len() != g * m * parts.factors {
            return bad(
                "loadings",
                format!("{} entries, expected {g} x {m} x {}", parts.loadings.len(), parts.factors),
            );
        }
        if let Some(i) = parts.loadings.iter().position(|v| !v.is_finite()) {
            return bad("loadings", format!("entry {i} is not finite"));
        }
        if let Some(i) = parts.remainder_variance.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad("remainder_variance", format!("entry {i} is not a finite variance >= 0"));
        }
        if let Some(i) = parts.ar_rate.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return bad("ar_rate", format!("entry {i} is not a finite rate > 0"));
        }
        if let Some(i) = parts.ar_share.iter().position(|v| !(*v >= 0.0 && *v <= 1.0)) {
            return bad("ar_share", format!("entry {i} is not in [0, 1]"));
        }
        if let Some(i) = parts.ar_slow_rate.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad("ar_slow_rate", format!("entry {i} is not a finite rate >= 0"));
        }
        match (&parts.prior, parts.factors) {
            (None, 0) => {}
            (Some(p), r) if p.dim() == r && r > 0 => {}
            (Some(p), r) => return bad("prior", format!("dimension {} for {r} factors", p.dim())),
            (None, r) => return bad("prior", format!("missing for {r} factors")),
        }
        if let Some(i) = parts.scale_classes.iter().position(|c| !(c.scale.is_finite() && c.scale > 0.0)) {
            return bad("scale_classes", format!("class {i}'s scale is not a finite number > 0"));
        }
        if let Some(i) = parts.scale_classes.iter().position(|c| !(c.weight.is_finite() && c.weight > 0.0)) {
            return bad("scale_classes", format!("class {i}'s weight is not a finite number > 0"));
        }
        let total: f64 = parts.scale_classes.iter().map(|c| c.weight).sum();
        if !parts.scale_classes.is_empty() && (total - 1.0).abs() > 1e-9 {
            return bad("scale_classes", format!("the weights sum to {total}, not 1"));
        }
        if !(parts.condition_interval.is_finite() && parts.condition_interval >= 0.0) {
            return bad("condition_interval", format!("{} is not a finite time >= 0", parts.condition_interval));
        }
        let classes = if parts.scale_classes.is_empty() { vec![ScaleClass::ONE] } else { parts.scale_classes.clone() };
        let mut next = parts.factors;
        let blocks = (0..m)
            .filter(|&d| parts.ar_share[d] > 0.0)
            .map(|d| {
                let block = RemainderBlock { rate: parts.ar_rate[d], slow: parts.ar_slow_rate[d] };
                next += block.dim();
                (d, block, next - block.dim())
            })
            .collect();
        Ok(LatentProcess { inputs: m, blocks, parts, classes })
    }

    /// The parts.
    pub fn parts(&self) -> &LatentProcessParts {
        &self.parts
    }

    /// The trial scale's classes (at least one).
    pub fn scale_classes(&self) -> &[ScaleClass] {
        &self.classes
    }

    /// Whether the latent state is conditioned on the input of a row at time `t`, the
    /// last row it was conditioned on being at `last` (`None`: none yet in this trial).
    /// With a condition interval `d > 0` it takes the first row of each interval
    /// `[j d, (j + 1) d)`: a row at `t` is taken when `floor(t / d)` is past `last`'s (a
    /// quotient within `1e-9` of a whole number counts as that number, so that a row on
    /// a boundary falls on the same side whether its time came from a log or a grid).
    /// The rows in between are not observed, except the latest, which a prediction is
    /// always conditioned on too (the filter keeps it aside until the next row arrives).
    ///
    /// Why leave rows out: the remainder is a low-order process, rougher or smoother at
    /// the sampling step than real inputs, and each row's innovation carries its
    /// misfit. Over hundreds of rows that evidence swamps the posterior of what is
    /// slow (the factors, the trial scale's class), which then predicts the next
    /// seconds worse. Conditioning on fewer rows is still exact conditioning, on less.
    pub fn conditions_on(&self, t: f64, last: Option<f64>) -> bool {
        conditioned_row(self.parts.condition_interval, t, last)
    }

    /// The number of inputs `m`.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// The number of factors `r`.
    pub fn factors(&self) -> usize {
        self.parts.factors
    }

    /// The dimension `p` of the latent state `h`: the factors, then per input with a
    /// correlated remainder its states (one for an AR(1), two for the increments).
    pub fn latent_dim(&self) -> usize {
        self.parts.factors + self.blocks.iter().map(|b| b.1.dim()).sum::<usize>()
    }

    /// The hat-function weights of `t` on the knots ([`hat`]).
    fn hat(&self, t: f64) -> (usize, f64) {
        hat(&self.parts.knots, t)
    }

    /// The observation at time `t`: `eps = C h + diag(white) w`, `w ~ N(0, I)`. Writes
    /// `C` (`m x p`, row-major) and the white part's standard deviations (`m`).
    pub fn observation_into(&self, t: f64, c: &mut [f64], white: &mut [f64]) {
        let (m, r, p) = (self.inputs, self.parts.factors, self.latent_dim());
        let (i, w) = self.hat(t);
        let j = (i + 1).min(self.parts.knots.len() - 1);
        let lam = &self.parts.loadings;
        c[..m * p].fill(0.0);
        for d in 0..m {
            for f in 0..r {
                c[d * p + f] = (1.0 - w) * lam[(i * m + d) * r + f] + w * lam[(j * m + d) * r + f];
            }
            let sd = sd_at(self, d, i, j, w);
            let share = self.parts.ar_share[d];
            white[d] = sd * (1.0 - share).sqrt();
        }
        for &(d, block, at) in &self.blocks {
            let gamma = sd_at(self, d, i, j, w) * self.parts.ar_share[d].sqrt();
            for (s, o) in block.observation()[..block.dim()].iter().enumerate() {
                c[d * p + at + s] = gamma * o;
            }
        }
    }

    /// The latent transition over a step `dt`: `h' = F h + q`, `q ~ N(0, Q)`. Writes `F`
    /// and `Q` (`p x p`, row-major; block-diagonal: the identity and zero on the
    /// factors, then each remainder's block of one or two states).
    pub fn transition_into(&self, dt: f64, f: &mut [f64], q: &mut [f64]) {
        let (r, p) = (self.parts.factors, self.latent_dim());
        f[..p * p].fill(0.0);
        q[..p * p].fill(0.0);
        for i in 0..r {
            f[i * p + i] = 1.0;
        }
        for &(_, block, at) in &self.blocks {
            let (bf, bq) = block.transition(dt);
            place(&bf, block.dim(), at, p, f);
            place(&bq, block.dim(), at, p, q);
        }
    }

    /// The latent state's distribution at the start of a trial: the factors' prior
    /// beside each remainder's stationary distribution.
    pub fn initial(&self) -> Result<Mixture, GmrError> {
        let (r, p) = (self.parts.factors, self.latent_dim());
        let stationary = |mean: &[f64], cov: &[f64]| -> Result<Gaussian, GmrError> {
            let mut m = vec![0.0; p];
            let mut s = vec![0.0; p * p];
            m[..r].copy_from_slice(mean);
            for a in 0..r {
                s[a * p..a * p + r].copy_from_slice(&cov[a * r..(a + 1) * r]);
            }
            for &(_, block, at) in &self.blocks {
                place(&block.stationary(), block.dim(), at, p, &mut s);
            }
            Ok(Gaussian::new(m, s)?)
        };
        match &self.parts.prior {
            None => Ok(Mixture::single(stationary(&[], &[])?)),
            Some(prior) => {
                let comps = prior
                    .components()
                    .iter()
                    .map(|g| stationary(g.mean(), g.covariance()))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(Mixture::new(prior.weights().to_vec(), comps)?)
            }
        }
    }

    /// The latent state's components at the start of a trial with their scale classes:
    /// [`LatentProcess::initial`]'s components once per class, class-major, weighted by
    /// the class's probability, and each component's variance scale. With one class of
    /// scale 1 (the default) it is `initial()`'s mixture and scales of 1.
    pub fn initial_classes(&self) -> Result<(Mixture, Vec<f64>), GmrError> {
        let unit = self.initial()?;
        if self.classes.len() == 1 && self.classes[0] == ScaleClass::ONE {
            let scales = vec![1.0; unit.len()];
            return Ok((unit, scales));
        }
        let (mut weights, mut comps, mut scales) = (Vec::new(), Vec::new(), Vec::new());
        for class in &self.classes {
            for (w, g) in unit.weights().iter().zip(unit.components()) {
                weights.push(class.weight * w);
                comps.push(g.clone());
                scales.push(class.scale);
            }
        }
        Ok((Mixture::normalised(weights, comps)?, scales))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_input_process() -> LatentProcess {
        LatentProcess::new(LatentProcessParts {
            knots: vec![0.0, 1.0, 3.0],
            // knots x inputs x factors (1 factor)
            loadings: vec![1.0, 0.0, 0.5, 2.0, 0.0, 4.0],
            factors: 1,
            remainder_variance: vec![0.25, 1.0, 0.25, 1.0, 1.0, 4.0],
            ar_rate: vec![2.0, 1.0],
            ar_share: vec![0.0, 0.5],
            ar_slow_rate: vec![0.0, 0.0],
            prior: Some(Mixture::single(Gaussian::new(vec![0.5], vec![2.0]).unwrap())),
            scale_classes: vec![],
            condition_interval: 0.0,
        })
        .unwrap()
    }

    #[test]
    fn the_observation_interpolates_between_knots_and_clamps_outside() {
        let p = two_input_process();
        assert_eq!(p.latent_dim(), 2, "one factor and one AR(1) state (input 1)");
        let (mut c, mut w) = (vec![0.0; 4], vec![0.0; 2]);
        p.observation_into(0.5, &mut c, &mut w);
        // Input 0: loading halfway from 1 to 0.5, white sd 0.5 (no AR share).
        assert_eq!(c[0], 0.75);
        assert_eq!(c[1], 0.0);
        assert_eq!(w[0], 0.5);
        // Input 1: loading 1.0, sd 1 split evenly between AR state and white noise.
        assert_eq!(c[2], 1.0);
        assert!((c[3] - 0.5f64.sqrt()).abs() < 1e-15 && (w[1] - 0.5f64.sqrt()).abs() < 1e-15);
        p.observation_into(10.0, &mut c, &mut w);
        assert_eq!((c[0], c[2]), (0.0, 4.0), "the last knot's loadings beyond it");
        p.observation_into(-1.0, &mut c, &mut w);
        assert_eq!((c[0], c[2]), (1.0, 0.0), "the first knot's loadings before it");
    }

    #[test]
    fn the_ar_state_keeps_unit_variance() {
        let p = two_input_process();
        let (mut f, mut q) = (vec![0.0; 4], vec![0.0; 4]);
        p.transition_into(0.04, &mut f, &mut q);
        assert_eq!(f[0], 1.0, "the factor is constant");
        assert_eq!(q[0], 0.0);
        assert!((f[3] * f[3] + q[3] - 1.0).abs() < 1e-15);
        let init = p.initial().unwrap();
        assert_eq!(init.dim(), 2);
        assert_eq!(init.components()[0].covariance(), &[2.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn a_condition_interval_takes_the_first_row_of_each_interval() {
        let every = two_input_process();
        assert!([0.0, 0.01, 0.02].iter().all(|&t| every.conditions_on(t, Some(t - 0.01))));
        let mut parts = every.parts().clone();
        parts.condition_interval = 0.25;
        let p = LatentProcess::new(parts).unwrap();
        let mut last = None;
        let mut taken = Vec::new();
        for k in 0..12 {
            let t = 0.1 * k as f64;
            if p.conditions_on(t, last) {
                taken.push(k);
                last = Some(t);
            }
        }
        assert_eq!(taken, [0, 3, 5, 8, 10]);
        // Rows missing at an interval's start: the first one seen in it is taken.
        assert!(p.conditions_on(0.6, Some(0.2)) && !p.conditions_on(0.7, Some(0.6)));
        // A row on a boundary opens its interval however its time was rounded: 0.84 /
        // 0.07 is 11.999999999999998 and 0.12 + 39 * 0.04 is 1.6800000000000002.
        let mut parts = p.parts().clone();
        parts.condition_interval = 0.07;
        let p = LatentProcess::new(parts).unwrap();
        assert!(p.conditions_on(0.84, Some(0.8)) && !p.conditions_on(0.88, Some(0.84)));
        assert!(p.conditions_on(1.68, Some(1.64)) && p.conditions_on(0.12 + 39.0 * 0.04, Some(1.64)));
        // An interval too small for the times: every row.
        let mut parts = p.parts().clone();
        parts.condition_interval = 1e-320;
        let p = LatentProcess::new(parts).unwrap();
        assert!(p.conditions_on(2.0, Some(1.0)) && p.conditions_on(2.0, Some(1.99)));
        let mut parts = p.parts().clone();
        parts.condition_interval = -1.0;
        let e = LatentProcess::new(parts).unwrap_err();
        assert!(matches!(&e, GmrError::InvalidProcess { field, .. } if field == "condition_interval"), "{e}");
    }

    #[test]
    fn bad_parts_name_their_field() {
        let mut parts = two_input_process().parts().clone();
        parts.knots = vec![0.0, 2.0, 1.0];
        let e = LatentProcess::new(parts).unwrap_err();
        assert!(matches!(&e, GmrError::InvalidProcess { field, .. } if field == "knots"), "{e}");
        let mut parts = two_input_process().parts().clone();
        parts.ar_share[1] = 1.5;
        let e = LatentProcess::new(parts).unwrap_err();
        assert!(matches!(&e, GmrError::InvalidProcess { field, .. } if field == "ar_share"), "{e}");
        let mut parts = two_input_process().parts().clone();
        parts.prior = None;
        let e = LatentProcess::new(parts).unwrap_err();
        assert_eq!(e.to_string(), "input process, field `prior`: missing for 1 factors");
    }
}
