//! What the variance M-step needs of each knot's loadings under one trial's posterior.

use super::fit::FactorFit;

/// Per knot `i` and input `d` (index `at = i m + d`), for one trial's posterior `N(mu,
/// cov)`, `cov = L^-T L^-1`: `fitted = Lambda_at^T mu`, `v = L^-1 Lambda_at`, `q_self =
/// |v_at|^2` and `q_next = v_at . v_(at + m)` (the last knot pairs with itself). A row's
/// loadings interpolate two knots', so its fitted value and spread `lam^T cov lam =
/// |L^-1 lam|^2` follow from these at a fraction of the cost of forming them row by row.
///
/// Each form is a dot product, a chain of dependent additions. The loadings and `v` are
/// kept transposed (`r x G m`), so that each step of every chain is one pass over the
/// knots: the chains run side by side, each adding the same products in the same order
/// (from `-0.0`, as `Iterator::sum` does), so the forms are the same bits as the dot
/// products written out.
pub(super) struct KnotForms {
    /// Knots times inputs.
    n: usize,
    lam_t: Vec<f64>,
    v_t: Vec<f64>,
    pub fitted: Vec<f64>,
    pub q_self: Vec<f64>,
    pub q_next: Vec<f64>,
}

impl KnotForms {
    /// The forms' buffers, with `fit`'s loadings (`g x m x r`) transposed.
    pub fn new(fit: &FactorFit, g: usize, m: usize) -> Self {
        let (n, r) = (g * m, fit.r);
        let mut lam_t = vec![0.0; r * n];
        for (at, lam) in fit.loadings.chunks_exact(r.max(1)).take(n).enumerate() {
            for (a, &l) in lam.iter().enumerate() {
                lam_t[a * n + at] = l;
            }
        }
        KnotForms { n, lam_t, v_t: vec![0.0; r * n], fitted: vec![0.0; n], q_self: vec![0.0; n], q_next: vec![0.0; n] }
    }

    /// The forms of trial `s` at the knots `range` (the others keep stale values).
    pub fn update(&mut self, fit: &FactorFit, m: usize, s: usize, range: std::ops::RangeInclusive<usize>) {
        super::simd::dispatch(Update { forms: self, fit, m, s, range });
    }

    /// The body of [`KnotForms::update`].
    #[inline(always)]
    fn update_here(&mut self, fit: &FactorFit, m: usize, s: usize, range: std::ops::RangeInclusive<usize>) {
        let (n, r) = (self.n, fit.r);
        let (mu, inv_l) = (&fit.post_mean[s], &fit.post_inv_chol[s]);
        let (lo, hi) = (range.start() * m, (range.end() + 1) * m);
        let lam_t = |a: usize| &self.lam_t[a * n + lo..a * n + hi];
        let fitted = &mut self.fitted[lo..hi];
        fitted.fill(-0.0);
        for (a, &x) in mu.iter().enumerate() {
            axpy(fitted, lam_t(a), x);
        }
        let (q_self, q_next) = (&mut self.q_self[lo..hi], &mut self.q_next[lo..hi]);
        q_self.fill(-0.0);
        q_next.fill(-0.0);
        for a in 0..r {
            let v = &mut self.v_t[a * n + lo..a * n + hi];
            v.fill(-0.0);
            for (b, &c) in inv_l[a * r..a * r + a + 1].iter().enumerate() {
                axpy_scaled_first(v, c, lam_t(b));
            }
            for (q, x) in q_self.iter_mut().zip(v.iter()) {
                *q += x * x;
            }
            // Each knot with the next; the range's last knot with itself.
            let last = v.len() - m;
            for (q, (x, y)) in q_next[..last].iter_mut().zip(v[..last].iter().zip(&v[m..])) {
                *q += x * y;
            }
            for (q, x) in q_next[last..].iter_mut().zip(&v[last..]) {
                *q += x * x;
            }
        }
    }
}

/// [`KnotForms::update`] as a dispatched kernel.
struct Update<'a> {
    forms: &'a mut KnotForms,
    fit: &'a FactorFit,
    m: usize,
    s: usize,
    range: std::ops::RangeInclusive<usize>,
}

impl pulp::WithSimd for Update<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.forms.update_here(self.fit, self.m, self.s, self.range);
    }
}

/// `out += x a`, entry by entry (each product `a * x`).
#[inline(always)]
fn axpy(out: &mut [f64], a: &[f64], x: f64) {
    for (o, v) in out.iter_mut().zip(a) {
        *o += v * x;
    }
}

/// `out += c a`, entry by entry (each product `c * a`).
#[inline(always)]
fn axpy_scaled_first(out: &mut [f64], c: f64, a: &[f64]) {
    for (o, v) in out.iter_mut().zip(a) {
        *o += c * v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The forms are the dot products written out, bit for bit, over a sub-range of
    /// the knots.
    #[test]
    fn the_forms_are_the_dot_products() {
        let (g, m, r) = (6, 2, 5);
        let wobble = |i: usize, p: usize| ((i * 7919 + p) % 97) as f64 / 31.0 - 1.4;
        let loadings: Vec<f64> = (0..g * m * r).map(|i| wobble(i, 3)).collect();
        let inv_l: Vec<f64> = (0..r * r).map(|e| if e % r <= e / r { wobble(e, 11) } else { 0.0 }).collect();
        let mu: Vec<f64> = (0..r).map(|a| wobble(a, 5)).collect();
        let fit = FactorFit {
            r,
            loadings: loadings.clone(),
            variance: vec![1.0; g * m],
            post_mean: vec![mu.clone()],
            post_cov: vec![vec![0.0; r * r]],
            post_inv_chol: vec![inv_l.clone()],
        };
        let mut forms = KnotForms::new(&fit, g, m);
        let (lo, hi) = (1, 4);
        forms.update(&fit, m, 0, lo..=hi);
        let v = |at: usize| -> Vec<f64> {
            let lam = &loadings[at * r..(at + 1) * r];
            (0..r).map(|a| inv_l[a * r..a * r + a + 1].iter().zip(lam).map(|(x, y)| x * y).sum()).collect()
        };
        let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| x * y).sum() };
        for i in lo..=hi {
            for d in 0..m {
                let at = i * m + d;
                let next = if i < hi { at + m } else { at };
                let fitted = loadings[at * r..(at + 1) * r].iter().zip(&mu).map(|(l, u)| l * u).sum::<f64>();
                assert_eq!(forms.fitted[at].to_bits(), fitted.to_bits(), "knot {i} input {d}");
                assert_eq!(forms.q_self[at].to_bits(), dot(&v(at), &v(at)).to_bits());
                assert_eq!(forms.q_next[at].to_bits(), dot(&v(at), &v(next)).to_bits());
            }
        }
        assert!(forms.fitted[..lo * m].iter().chain(&forms.fitted[(hi + 1) * m..]).all(|&f| f == 0.0));
    }
}
