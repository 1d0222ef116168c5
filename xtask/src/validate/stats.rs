//! Statistics for the validation suite: chi-square and Kolmogorov–Smirnov tails,
//! sample moments with fourth-moment standard errors, binomial intervals.

use gmm_core::region::{norm_cdf, norm_quantile};

/// `P(X > x)` for `X ~ chi^2(k)`: the regularised upper incomplete gamma `Q(k/2, x/2)`
/// (series below `a + 1`, Lentz's continued fraction above; Numerical Recipes 6.2).
pub fn chi2_sf(x: f64, k: usize) -> f64 {
    let (a, x) = (k as f64 / 2.0, x / 2.0);
    if x <= 0.0 {
        return 1.0;
    }
    let ln_prefix = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        1.0 - sum * ln_prefix.exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        ln_prefix.exp() * h
    }
}

/// `ln Gamma(a)` for `a > 0` (Lanczos, g = 7, 9 terms; ~1e-15 relative).
fn ln_gamma(a: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let a = a - 1.0;
    let t = a + 7.5;
    let s: f64 = G[0] + (1..9).map(|i| G[i] / (a + i as f64)).sum::<f64>();
    0.5 * gmm_core::linalg::LN_2PI + (a + 0.5) * t.ln() - t + s.ln()
}

/// The Kolmogorov distribution's tail `P(sqrt(n) D > lambda)` (asymptotic series).
pub fn ks_sf(lambda: f64) -> f64 {
    if lambda < 0.2 {
        return 1.0;
    }
    let s: f64 = (1..=100)
        .map(|k| {
            let k = k as f64;
            2.0 * (-1f64).powf(k - 1.0) * (-2.0 * k * k * lambda * lambda).exp()
        })
        .sum();
    s.clamp(0.0, 1.0)
}

/// The two-sided normal quantile for a test at level `alpha`: `Phi^-1(1 - alpha / 2)`.
pub fn z_two_sided(alpha: f64) -> f64 {
    norm_quantile(1.0 - alpha / 2.0)
}

/// Sample mean and covariance of `samples x n` data, and the standard error of each
/// covariance entry from the fourth moments:
/// `Var(s_ij) ~ (m4_ij - s_ij^2) / N` with `m4_ij = mean((x_i - m_i)^2 (x_j - m_j)^2)`
/// (no Gaussian assumption: the state is a mixture).
pub struct Moments {
    /// Sample mean.
    pub mean: Vec<f64>,
    /// Sample covariance (divisor N - 1), row-major.
    pub cov: Vec<f64>,
    /// Standard error of each covariance entry.
    pub cov_se: Vec<f64>,
}

/// Computes [`Moments`].
pub fn moments(x: &[f64], n: usize) -> Moments {
    let count = x.len() / n;
    let nf = count as f64;
    let mut mean = vec![0.0; n];
    for row in x.chunks_exact(n) {
        for d in 0..n {
            mean[d] += row[d];
        }
    }
    mean.iter_mut().for_each(|m| *m /= nf);
    let mut s2 = vec![0.0; n * n];
    let mut s4 = vec![0.0; n * n];
    let mut dev = vec![0.0; n];
    for row in x.chunks_exact(n) {
        for d in 0..n {
            dev[d] = row[d] - mean[d];
        }
        for i in 0..n {
            for j in 0..n {
                let p = dev[i] * dev[j];
                s2[i * n + j] += p;
                s4[i * n + j] += p * p;
            }
        }
    }
    let cov: Vec<f64> = s2.iter().map(|v| v / (nf - 1.0)).collect();
    let cov_se = s4.iter().zip(&s2).map(|(m4, m2)| ((m4 / nf - (m2 / nf).powi(2)).max(0.0) / nf).sqrt()).collect();
    Moments { mean, cov, cov_se }
}

/// Kolmogorov–Smirnov distance between the sample `x` and the 1-D mixture CDF
/// `F(v) = sum_k w_k Phi((v - mu_k) / sd_k)` (a zero `sd_k` is a step at `mu_k`).
pub fn ks_distance(x: &mut [f64], weights: &[f64], means: &[f64], sds: &[f64]) -> f64 {
    x.sort_by(f64::total_cmp);
    let nf = x.len() as f64;
    let cdf = |v: f64| -> f64 {
        weights
            .iter()
            .zip(means)
            .zip(sds)
            .map(|((w, m), s)| {
                w * if *s > 0.0 {
                    norm_cdf((v - m) / s)
                } else if v >= *m {
                    1.0
                } else {
                    0.0
                }
            })
            .sum()
    };
    let mut d: f64 = 0.0;
    for (i, &v) in x.iter().enumerate() {
        let f = cdf(v);
        d = d.max((f - i as f64 / nf).abs()).max(((i + 1) as f64 / nf - f).abs());
    }
    d
}

/// The Wilson score interval for `k` successes in `n` trials at two-sided level `alpha`.
pub fn wilson(k: usize, n: usize, alpha: f64) -> (f64, f64) {
    let (nf, p) = (n as f64, k as f64 / n as f64);
    let z = z_two_sided(alpha);
    let centre = (p + z * z / (2.0 * nf)) / (1.0 + z * z / nf);
    let half = z / (1.0 + z * z / nf) * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_tail_matches_known_values() {
        // scipy.stats.chi2.sf: (3.84146, 1) = 0.05, (12.5916, 6) = 0.05, (16.8119, 6) = 0.01.
        assert!((chi2_sf(3.841_458_820_694_124, 1) - 0.05).abs() < 1e-12);
        assert!((chi2_sf(12.591_587_243_743_977, 6) - 0.05).abs() < 1e-12);
        assert!((chi2_sf(16.811_893_829_770_93, 6) - 0.01).abs() < 1e-12);
        assert!((chi2_sf(2.0, 2) - (-1f64).exp()).abs() < 1e-14);
    }

    #[test]
    fn ks_tail_matches_known_values() {
        // The 5 % critical value of the Kolmogorov distribution is 1.3581.
        assert!((ks_sf(1.358_1) - 0.05).abs() < 1e-4);
    }

    #[test]
    fn wilson_covers_the_truth() {
        let (lo, hi) = wilson(50, 1000, 0.05);
        assert!(lo < 0.05 && hi > 0.05 && lo > 0.03 && hi < 0.07);
    }
}
