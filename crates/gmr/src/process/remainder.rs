//! The remainder's correlation in time: what is left of the residual once the trial's
//! factors are taken out, per input.
//!
//! Two correlated kinds, each a stationary unit-variance Gaussian process `y(t)`
//! carried as a small linear state ([`RemainderBlock`]):
//! - **AR(1)** (rate `a`): `corr(tau) = exp(-a tau)`. One state.
//! - **Increments** (rates `a` and `b`): `y = ds/dt` for `ds = (-a s + v) dt`,
//!   `dv = -b v dt + sigma dW`, so `corr(tau) = (a exp(-a tau) - b exp(-b tau)) / (a -
//!   b)`. Two states. Its correlation integrates to zero: the integral of `y` over any
//!   stretch is `s(end) - s(start)`, whose variance is bounded however long the
//!   stretch. Short lags are persistent as in an AR(1), and a slow negative lobe takes
//!   back the long-run variance. This is what the residual looks like once the trial's
//!   factors have taken its slow part out; an AR(1) fitted to its first lags carries
//!   `(1 + rho) / (1 - rho)` times a white remainder's variance into every long
//!   integral (see `docs/decisions.md`). As `b -> 0` it becomes the AR(1).
//!
//! Both are fitted to the standardised remainder's autocorrelations over its first
//! lags by least squares ([`RemainderFit`]).

use super::fit::{FactorFit, Knots, Residuals};

/// Which remainder a candidate process has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum RemainderKind {
    /// Independent over rows.
    White,
    /// An AR(1) per input.
    Ar1,
    /// The increments of a stationary two-rate process per input (see the module docs
    /// of `gmr::process`).
    Increments,
}

impl RemainderKind {
    /// `"white"`, `"ar(1)"` or `"increments"`: the name reports use.
    pub fn name(&self) -> &'static str {
        match self {
            RemainderKind::White => "white",
            RemainderKind::Ar1 => "ar(1)",
            RemainderKind::Increments => "increments",
        }
    }
}

/// One input's correlated remainder as a linear state `h` (1 or 2 entries): `y = c^T h`,
/// `h' = F h + q` with `q ~ N(0, Q)`, stationary covariance `P`. `slow == 0` is the
/// AR(1) of rate `rate`; `slow > 0` the increments of rates `rate` and `slow`. 2 x 2
/// matrices are row-major `[f64; 4]` (a 1-state block uses entry 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RemainderBlock {
    pub rate: f64,
    pub slow: f64,
}

/// `expm1(x) / x`, 1 at 0.
fn expm1_ratio(x: f64) -> f64 {
    if x == 0.0 { 1.0 } else { x.exp_m1() / x }
}

impl RemainderBlock {
    /// The number of states.
    pub fn dim(&self) -> usize {
        if self.slow > 0.0 { 2 } else { 1 }
    }

    /// `c`, with `y = c^T h`.
    pub fn observation(&self) -> [f64; 2] {
        if self.slow > 0.0 { [-self.rate, 1.0] } else { [1.0, 0.0] }
    }

    /// The stationary covariance `P`, scaled so that `c^T P c = 1`: with `sigma^2 = 2
    /// (a + b)`, `var v = (a + b) / b`, `cov(s, v) = 1 / b`, `var s = 1 / (a b)`.
    pub fn stationary(&self) -> [f64; 4] {
        let (a, b) = (self.rate, self.slow);
        if b > 0.0 { [1.0 / (a * b), 1.0 / b, 1.0 / b, (a + b) / b] } else { [1.0, 0.0, 0.0, 0.0] }
    }

    /// `F = exp(A dt)` and `Q = P - F P F^T` over a step `dt`, `A = [[-a, 1], [0,
    /// -b]]`.
    pub fn transition(&self, dt: f64) -> ([f64; 4], [f64; 4]) {
        let (a, b) = (self.rate, self.slow);
        if b <= 0.0 {
            let rho = (-a * dt).exp();
            return ([rho, 0.0, 0.0, 0.0], [-(-2.0 * a * dt).exp_m1(), 0.0, 0.0, 0.0]);
        }
        let (ea, eb) = ((-a * dt).exp(), (-b * dt).exp());
        // (e^-b dt - e^-a dt) / (a - b), without the cancellation when a ~ b.
        let f12 = ea * dt * expm1_ratio((a - b) * dt);
        let f = [ea, f12, 0.0, eb];
        let p = self.stationary();
        // F P F^T for upper-triangular F.
        let fp = [f[0] * p[0] + f[1] * p[2], f[0] * p[1] + f[1] * p[3], f[3] * p[2], f[3] * p[3]];
        let q11 = p[0] - (fp[0] * f[0] + fp[1] * f[1]);
        let q12 = p[1] - fp[1] * f[3];
        let q22 = p[3] - fp[3] * f[3];
        (f, [q11, q12, q12, q22])
    }

    /// The correlation of `y` at lag `tau >= 0` (closed form; the tests' reference).
    #[cfg(test)]
    pub fn correlation(&self, tau: f64) -> f64 {
        let (a, b) = (self.rate, self.slow);
        if b <= 0.0 {
            return (-a * tau).exp();
        }
        // (a e^-a tau - b e^-b tau) / (a - b) = e^-a tau (1 - b tau expm1(x) / x),
        // x = (a - b) tau: stable when a ~ b.
        (-a * tau).exp() * (1.0 - b * tau * expm1_ratio((a - b) * tau))
    }
}

/// The remainder per input: its share `c` of the remainder's variance (0: white) and
/// its block.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Remainder {
    pub share: Vec<f64>,
    pub blocks: Vec<RemainderBlock>,
}

impl Remainder {
    /// A white remainder for `m` inputs.
    pub fn white(m: usize) -> Self {
        Remainder { share: vec![0.0; m], blocks: vec![RemainderBlock { rate: 1.0, slow: 0.0 }; m] }
    }
}

/// The longest lag fitted, in rows.
const MAX_LAG: usize = 50;

/// The standardised remainder's autocorrelations `r_1 .. r_H` per input, pooled over the
/// trials in `subset` (rows taken as evenly spaced): `H` is a quarter of the median
/// trial's rows, between 2 and [`MAX_LAG`].
fn autocorrelations(res: &Residuals, subset: &[usize], knots: &Knots, fit: &FactorFit) -> Vec<Vec<f64>> {
    let (m, r) = (res.m, fit.r);
    let mut lens: Vec<usize> = subset.iter().map(|&j| res.trials[j].times.len()).collect();
    lens.sort_unstable();
    let lags = (lens[lens.len() / 2] / 4).clamp(2, MAX_LAG);
    let (mut lam, mut psi) = (vec![0.0; m * r], vec![0.0; m]);
    let mut sums = vec![vec![0.0; lags + 1]; m];
    let mut counts = vec![0.0; lags + 1];
    let (mut z, mut zd, mut partial) = (Vec::new(), Vec::new(), Vec::new());
    for (s, &j) in subset.iter().enumerate() {
        let trial = &res.trials[j];
        let len = trial.times.len();
        z.clear();
        for (k, &t) in trial.times.iter().enumerate() {
            fit.at(knots, m, t, &mut lam, &mut psi);
            for d in 0..m {
                let fitted: f64 = (0..r).map(|a| lam[d * r + a] * fit.post_mean[s][a]).sum();
                z.push((trial.eps[k * m + d] - fitted) / psi[d].sqrt());
            }
        }
        let top = lags.min(len - 1);
        for h in 0..=top {
            counts[h] += (len - h) as f64;
        }
        // Each lag's sum over this trial, all lags side by side (each from -0.0 in
        // increasing k, as the plain sum), then added to the total.
        for (d, sum) in sums.iter_mut().enumerate() {
            zd.clear();
            zd.extend((0..len).map(|k| z[k * m + d]));
            partial.clear();
            partial.resize(top + 1, -0.0);
            for (k, &zk) in zd.iter().enumerate() {
                for (p, &zl) in partial.iter_mut().zip(zd[..=k].iter().rev()) {
                    *p += zk * zl;
                }
            }
            for (total, p) in sum.iter_mut().zip(&partial) {
                *total += p;
            }
        }
    }
    sums.iter()
        .map(|sum| {
            let v = sum[0] / counts[0];
            (1..=lags).map(|h| if counts[h] > 0.0 { sum[h] / counts[h] / v } else { 0.0 }).collect()
        })
        .collect()
}

/// The least-squares share `c in [0, 1]` of correlations `rho` in `r`, and the squared
/// error left.
fn share_and_error(rho: &[f64], r: &[f64]) -> (f64, f64) {
    let (rr, rc) = (rho.iter().map(|x| x * x).sum::<f64>(), rho.iter().zip(r).map(|(x, y)| x * y).sum::<f64>());
    let c = if rr > 0.0 { (rc / rr).clamp(0.0, 1.0) } else { 0.0 };
    (c, rho.iter().zip(r).map(|(x, y)| (y - c * x).powi(2)).sum())
}

/// Rates `x / step` for `x` on a geometric grid over `[1e-3, 3]` (a lag-1 correlation
/// from 0.999 down to 0.05).
fn rate_grid(step: f64, points: usize) -> Vec<f64> {
    let (lo, hi) = (1e-3f64.ln(), 3f64.ln());
    (0..points).map(|i| (lo + (hi - lo) * i as f64 / (points - 1) as f64).exp() / step).collect()
}

/// Points of the rate grid.
const GRID: usize = 64;

/// The correlated remainders' fit to the standardised remainder `(eps - Lambda mu) /
/// sqrt(psi)` of some trials: the rates by a grid search over least squares on the
/// autocorrelations at lags `1 .. H` (see [`autocorrelations`]), the share in closed
/// form for each. A remainder with no positive fit is white (share 0).
pub(crate) struct RemainderFit {
    corr: Vec<Vec<f64>>,
    step: f64,
}

impl RemainderFit {
    pub fn new(res: &Residuals, subset: &[usize], knots: &Knots, fit: &FactorFit, step: f64) -> Self {
        RemainderFit { corr: autocorrelations(res, subset, knots, fit), step }
    }

    /// The best remainder of `kind` per input.
    pub fn remainder(&self, kind: RemainderKind) -> Remainder {
        let m = self.corr.len();
        let mut out = Remainder::white(m);
        if kind == RemainderKind::White {
            return out;
        }
        let grid = rate_grid(self.step, GRID);
        let lags = self.corr.first().map_or(0, Vec::len);
        // exp(-rate h step) per grid rate and lag: the increments' correlation is a
        // combination of two rows.
        let decay: Vec<Vec<f64>> =
            grid.iter().map(|a| (1..=lags).map(|h| (-a * h as f64 * self.step).exp()).collect()).collect();
        let mut rho = vec![0.0; lags];
        for (d, r) in self.corr.iter().enumerate() {
            let mut best = (f64::INFINITY, 0.0, out.blocks[d]);
            for (i, &a) in grid.iter().enumerate() {
                let slows: &[f64] = if kind == RemainderKind::Increments { &grid[..=i] } else { &[] };
                let candidates = std::iter::once((usize::MAX, 0.0)).chain(slows.iter().copied().enumerate());
                for (j, b) in candidates {
                    for h in 0..lags {
                        rho[h] = match j {
                            usize::MAX => decay[i][h],
                            j if j == i => (1.0 - a * (h + 1) as f64 * self.step) * decay[i][h],
                            j => (a * decay[i][h] - b * decay[j][h]) / (a - b),
                        };
                    }
                    let (c, e) = share_and_error(&rho, r);
                    if e < best.0 {
                        best = (e, c, RemainderBlock { rate: a, slow: b });
                    }
                }
            }
            out.share[d] = best.1;
            out.blocks[d] = if best.1 > 0.0 { best.2 } else { out.blocks[d] };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The block's matrices against its closed-form correlation: `c^T F^k P c` at lag
    /// `k dt`, `P = F P F^T + Q`, `Q` positive semi-definite, unit variance.
    #[test]
    fn the_blocks_match_their_correlation_functions() {
        for block in [
            RemainderBlock { rate: 5.0, slow: 0.0 },
            RemainderBlock { rate: 9.0, slow: 0.7 },
            RemainderBlock { rate: 3.0, slow: 3.0 },
            RemainderBlock { rate: 3.0, slow: 3.0 + 1e-9 },
        ] {
            let dt = 0.04;
            let (f, q) = block.transition(dt);
            let (p, c) = (block.stationary(), block.observation());
            let n = block.dim();
            let at = |a: &[f64; 4], i: usize, j: usize| a[i * 2 + j];
            let var: f64 = (0..n).map(|i| (0..n).map(|j| c[i] * at(&p, i, j) * c[j]).sum::<f64>()).sum();
            assert!((var - 1.0).abs() < 1e-12, "{block:?}: variance {var}");
            // x = P c, then x <- F x: cov(y_k, y_0) = c^T x.
            let mut x: Vec<f64> = (0..n).map(|i| (0..n).map(|j| at(&p, i, j) * c[j]).sum()).collect();
            for k in 1..40 {
                x = (0..n).map(|i| (0..n).map(|j| at(&f, i, j) * x[j]).sum()).collect();
                let got: f64 = (0..n).map(|i| c[i] * x[i]).sum();
                let want = block.correlation(k as f64 * dt);
                assert!((got - want).abs() < 1e-10, "{block:?} lag {k}: {got} vs {want}");
            }
            assert!(at(&q, 0, 0) >= 0.0 && (n == 1 || at(&q, 0, 0) * at(&q, 1, 1) >= at(&q, 0, 1).powi(2)));
        }
        let inc = RemainderBlock { rate: 9.0, slow: 0.7 };
        // The closed form written out, away from a ~ b.
        let tau: f64 = 0.3;
        let want = (9.0 * (-9.0 * tau).exp() - 0.7 * (-0.7 * tau).exp()) / (9.0 - 0.7);
        assert!((inc.correlation(tau) - want).abs() < 1e-15);
    }

    /// The increments' correlation integrates to zero; the AR(1)'s to `1 / rate`.
    #[test]
    fn the_increments_have_no_long_run_variance() {
        let inc = RemainderBlock { rate: 9.0, slow: 0.7 };
        let h = 1e-4;
        let integral: f64 = (0..200_000).map(|i| inc.correlation((i as f64 + 0.5) * h) * h).sum();
        assert!(integral.abs() < 1e-6, "{integral}");
        let ar = RemainderBlock { rate: 9.0, slow: 0.0 };
        let integral: f64 = (0..200_000).map(|i| ar.correlation((i as f64 + 0.5) * h) * h).sum();
        assert!((integral - 1.0 / 9.0).abs() < 1e-6, "{integral}");
    }

    /// The fit recovers the rates and share of correlations drawn from a known block,
    /// and the AR(1) fit of an AR(1).
    #[test]
    fn the_least_squares_fit_recovers_a_known_block() {
        let step = 0.04;
        for (truth, kind) in [
            (RemainderBlock { rate: 8.0, slow: 1.0 }, RemainderKind::Increments),
            (RemainderBlock { rate: 8.0, slow: 0.0 }, RemainderKind::Ar1),
        ] {
            let r: Vec<f64> = (1..=28).map(|h| 0.8 * truth.correlation(h as f64 * step)).collect();
            let fit = RemainderFit { corr: vec![r.clone()], step };
            let got = fit.remainder(kind);
            let b = got.blocks[0];
            assert!((b.rate / truth.rate - 1.0).abs() < 0.15, "{got:?}");
            assert!(truth.slow == b.slow || (b.slow / truth.slow - 1.0).abs() < 0.3, "{got:?}");
            assert!((got.share[0] - 0.8).abs() < 0.05, "{got:?}");
            assert_eq!(fit.remainder(RemainderKind::White), Remainder::white(1));
        }
        // Negative correlations only: no AR(1) fits, so white (an increments block
        // with no short-lag persistence can have a negative lobe at every lag).
        let fit = RemainderFit { corr: vec![vec![-0.2; 10]], step };
        assert_eq!(fit.remainder(RemainderKind::Ar1).share, vec![0.0]);
    }
}
