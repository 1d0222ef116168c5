//! Conditioning a joint mixture on some of its dimensions.

use crate::error::GmrError;
use gmm_core::linalg::{LN_2PI, cholesky, log_det_from_cholesky, solve_lower_in_place, solve_lower_transpose_in_place};
use gmm_core::{Gaussian, Mixture};

/// Batches at least this large are conditioned in parallel (with the `rayon` feature).
#[cfg(feature = "rayon")]
const PARALLEL_MIN: usize = 2048;

/// A joint mixture prepared for conditioning on fixed dimensions: each component's
/// affine map `x -> b_k + A_k x`, conditional covariance and marginal log-density
/// constants are computed once.
#[derive(Debug, Clone)]
pub struct Conditioner {
    given: Vec<usize>,
    out: Vec<usize>,
    /// `ln pi_k - (ln det S_xx,k + p ln 2 pi) / 2`.
    log_norm: Vec<f64>,
    /// `mu_x,k`, `K x p`.
    mu_given: Vec<f64>,
    /// Cholesky factors of `S_xx,k`, `K x p x p`.
    chol_given: Vec<f64>,
    /// Regression matrices `A_k`, `K x q x p`.
    a: Vec<f64>,
    /// Offsets `b_k = mu_y,k - A_k mu_x,k`, `K x q`.
    b: Vec<f64>,
    /// The conditional components (means are placeholders; covariances are final).
    cond: Vec<Gaussian>,
    clamp: Option<(Vec<f64>, Vec<f64>)>,
}

/// One conditional distribution in flat form: weights (sum 1) and means (`K x q`);
/// the covariances are the conditioner's [`Conditioner::covariances`].
#[derive(Debug, Clone, PartialEq)]
pub struct Conditional {
    /// Component weights, summing to 1.
    pub weights: Vec<f64>,
    /// Component means, row-major `K x q`.
    pub means: Vec<f64>,
}

impl Conditioner {
    /// Prepares `joint` for conditioning on the dimensions `given` (in that order); the
    /// output dimensions are the others, in increasing order.
    pub fn new(joint: &Mixture, given: &[usize]) -> Result<Self, GmrError> {
        let d = joint.dim();
        let out = output_dims(given, d)?;
        let (p, q, k) = (given.len(), out.len(), joint.len());
        let mut c = Conditioner {
            given: given.to_vec(),
            out,
            log_norm: Vec::with_capacity(k),
            mu_given: Vec::with_capacity(k * p),
            chol_given: vec![0.0; k * p * p],
            a: vec![0.0; k * q * p],
            b: vec![0.0; k * q],
            cond: Vec::with_capacity(k),
            clamp: None,
        };
        for (idx, (w, g)) in joint.weights().iter().zip(joint.components()).enumerate() {
            c.prepare_component(idx, *w, g)?;
        }
        Ok(c)
    }

    /// Blocks of component `idx`: `L L^T = S_xx`, `W = L^-1 S_xy`, then
    /// `A = (L^-T W)^T` and `S_y|x = S_yy - W^T W` (symmetric by construction).
    fn prepare_component(&mut self, idx: usize, w: f64, g: &Gaussian) -> Result<(), GmrError> {
        let (p, q) = (self.given.len(), self.out.len());
        let s = |i: usize, j: usize| g.cov_entry(i, j);
        let sxx: Vec<f64> = self.given.iter().flat_map(|&i| self.given.iter().map(move |&j| s(i, j))).collect();
        let l = &mut self.chol_given[idx * p * p..(idx + 1) * p * p];
        if !cholesky(&sxx, p, l) {
            return Err(GmrError::SingularGiven { component: idx });
        }
        let log_det = log_det_from_cholesky(l, p);
        self.log_norm.push(w.ln() - 0.5 * (log_det + p as f64 * LN_2PI));
        let mu_x: Vec<f64> = self.given.iter().map(|&i| g.mean()[i]).collect();
        // W (p x q), column by column.
        let mut wmat = vec![0.0; p * q];
        let mut col = vec![0.0; p];
        for (jo, &o) in self.out.iter().enumerate() {
            for (ig, &gi) in self.given.iter().enumerate() {
                col[ig] = s(gi, o);
            }
            solve_lower_in_place(l, p, &mut col);
            for ig in 0..p {
                wmat[ig * q + jo] = col[ig];
            }
        }
        // A^T = L^-T W, column by column (back substitution).
        for jo in 0..q {
            for ig in 0..p {
                col[ig] = wmat[ig * q + jo];
            }
            solve_lower_transpose_in_place(l, p, &mut col);
            for ig in 0..p {
                self.a[idx * q * p + jo * p + ig] = col[ig];
            }
        }
        let mut cov = vec![0.0; q * q];
        for (r, &or) in self.out.iter().enumerate() {
            for (cc, &oc) in self.out.iter().enumerate().take(r + 1) {
                let ww: f64 = (0..p).map(|ig| wmat[ig * q + r] * wmat[ig * q + cc]).sum();
                let v = s(or, oc) - ww;
                cov[r * q + cc] = v;
                cov[cc * q + r] = v;
            }
        }
        for (jo, &o) in self.out.iter().enumerate() {
            let ax: f64 = (0..p).map(|ig| self.a[idx * q * p + jo * p + ig] * mu_x[ig]).sum();
            self.b[idx * q + jo] = g.mean()[o] - ax;
        }
        self.mu_given.extend_from_slice(&mu_x);
        let cond = Gaussian::new(self.b[idx * q..(idx + 1) * q].to_vec(), cov).map_err(GmrError::Mixture)?;
        self.cond.push(cond);
        Ok(())
    }

    /// Clamps conditioning values to `[min, max]` before conditioning. The bounds have
    /// one entry per dimension of the joint model (the `data_range` of a fitted model
    /// file); only the conditioning dimensions' entries are used.
    pub fn with_clamp(mut self, min: &[f64], max: &[f64]) -> Result<Self, GmrError> {
        let d = self.given.len() + self.out.len();
        if min.len() != d || max.len() != d {
            return Err(GmrError::InvalidClamp(format!(
                "expected {d} entries per bound, got {} and {}",
                min.len(),
                max.len()
            )));
        }
        let lo: Vec<f64> = self.given.iter().map(|&i| min[i]).collect();
        let hi: Vec<f64> = self.given.iter().map(|&i| max[i]).collect();
        for (i, (l, h)) in lo.iter().zip(&hi).enumerate() {
            if !(l <= h) || !l.is_finite() || !h.is_finite() {
                return Err(GmrError::InvalidClamp(format!("dimension {}: [{l}, {h}]", self.given[i])));
            }
        }
        self.clamp = Some((lo, hi));
        Ok(self)
    }

    /// The conditioning dimensions.
    pub fn given(&self) -> &[usize] {
        &self.given
    }

    /// The output dimensions (the joint's other dimensions, increasing).
    pub fn output(&self) -> &[usize] {
        &self.out
    }

    /// Number of components.
    pub fn len(&self) -> usize {
        self.cond.len()
    }

    /// Always `false` (a conditioner has at least one component).
    pub fn is_empty(&self) -> bool {
        self.cond.is_empty()
    }

    /// The conditional covariance of each component (`q x q`), constant in `x`.
    pub fn covariances(&self) -> impl Iterator<Item = &[f64]> {
        self.cond.iter().map(Gaussian::covariance)
    }

    /// The regression matrix `A_k` (`q x p`, row-major) and offset `b_k` of component
    /// `k`: its conditional mean is `b_k + A_k x`.
    pub fn affine_map(&self, k: usize) -> (&[f64], &[f64]) {
        let (p, q) = (self.given.len(), self.out.len());
        (&self.a[k * q * p..(k + 1) * q * p], &self.b[k * q..(k + 1) * q])
    }

    /// `P(y | x)` as a mixture over the output dimensions.
    pub fn condition(&self, x: &[f64]) -> Result<Mixture, GmrError> {
        let c = self.condition_flat(x)?;
        self.to_mixture(&c)
    }

    /// Turns a flat conditional into a mixture.
    pub fn to_mixture(&self, c: &Conditional) -> Result<Mixture, GmrError> {
        let q = self.out.len();
        let comps = self
            .cond
            .iter()
            .enumerate()
            .map(|(k, g)| g.with_mean(c.means[k * q..(k + 1) * q].to_vec()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Mixture::new(c.weights.clone(), comps)?)
    }

    /// `P(y | x)` in flat form (see [`Conditional`]).
    pub fn condition_flat(&self, x: &[f64]) -> Result<Conditional, GmrError> {
        let mut c = Conditional { weights: vec![0.0; self.len()], means: vec![0.0; self.len() * self.out.len()] };
        let mut scratch = vec![0.0; self.given.len()];
        self.condition_into(x, &mut scratch, &mut c)?;
        Ok(c)
    }

    /// Conditions without allocating: `scratch` has one entry per conditioning
    /// dimension, `out` is sized for this conditioner (see [`Conditioner::condition_flat`]).
    pub fn condition_into(&self, x: &[f64], scratch: &mut [f64], out: &mut Conditional) -> Result<(), GmrError> {
        let (p, q) = (self.given.len(), self.out.len());
        if x.len() != p {
            return Err(GmrError::WrongLength { expected: p, found: x.len() });
        }
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            return Err(GmrError::NonFinite { index, value: x[index] });
        }
        let xc = |i: usize| match &self.clamp {
            Some((lo, hi)) => x[i].clamp(lo[i], hi[i]),
            None => x[i],
        };
        let mut max = f64::NEG_INFINITY;
        for k in 0..self.len() {
            for i in 0..p {
                scratch[i] = xc(i) - self.mu_given[k * p + i];
            }
            solve_lower_in_place(&self.chol_given[k * p * p..(k + 1) * p * p], p, scratch);
            let maha: f64 = scratch.iter().map(|z| z * z).sum();
            let lw = self.log_norm[k] - 0.5 * maha;
            out.weights[k] = lw;
            max = max.max(lw);
            for j in 0..q {
                let row = &self.a[k * q * p + j * p..k * q * p + (j + 1) * p];
                out.means[k * q + j] = self.b[k * q + j] + (0..p).map(|i| row[i] * xc(i)).sum::<f64>();
            }
        }
        // Log-space normalisation: the largest log-weight becomes exp(0) = 1, so the sum
        // is at least 1 and nothing underflows to 0/0.
        let mut total = 0.0;
        for w in out.weights.iter_mut() {
            *w = (*w - max).exp();
            total += *w;
        }
        for w in out.weights.iter_mut() {
            *w /= total;
        }
        Ok(())
    }

    /// Conditions at many values, given row-major `n x p`; in parallel for large
    /// batches when the `rayon` feature is on (results are identical either way).
    pub fn condition_many(&self, xs: &[f64]) -> Result<Vec<Conditional>, GmrError> {
        let p = self.given.len();
        if !xs.len().is_multiple_of(p) {
            return Err(GmrError::BatchLength { given: p, found: xs.len() });
        }
        let one = |x: &[f64]| self.condition_flat(x);
        #[cfg(feature = "rayon")]
        if xs.len() / p >= PARALLEL_MIN {
            use rayon::prelude::*;
            return xs.par_chunks_exact(p).map(one).collect();
        }
        xs.chunks_exact(p).map(one).collect()
    }

    /// The moment-matched mean (`q`) and covariance (`q x q`) of `P(y | x)`, by the law
    /// of total covariance.
    pub fn moments(&self, c: &Conditional) -> (Vec<f64>, Vec<f64>) {
        let q = self.out.len();
        let (mut mean, mut cov) = (vec![0.0; q], vec![0.0; q * q]);
        self.moments_into(c, &mut mean, &mut cov);
        (mean, cov)
    }

    /// [`Conditioner::moments`] into caller-owned buffers (`q` and `q x q`).
    pub fn moments_into(&self, c: &Conditional, mean: &mut [f64], cov: &mut [f64]) {
        let q = self.out.len();
        mean[..q].fill(0.0);
        cov[..q * q].fill(0.0);
        for (k, w) in c.weights.iter().enumerate() {
            for j in 0..q {
                mean[j] += w * c.means[k * q + j];
            }
        }
        for (k, (w, g)) in c.weights.iter().zip(&self.cond).enumerate() {
            for r in 0..q {
                let dr = c.means[k * q + r] - mean[r];
                for s in 0..=r {
                    let ds = c.means[k * q + s] - mean[s];
                    cov[r * q + s] += w * (g.cov_entry(r, s) + dr * ds);
                }
            }
        }
        for r in 0..q {
            for s in 0..r {
                cov[s * q + r] = cov[r * q + s];
            }
        }
    }
}

/// The complement of `given` in `0..d`, after validating `given`.
fn output_dims(given: &[usize], d: usize) -> Result<Vec<usize>, GmrError> {
    if given.is_empty() {
        return Err(GmrError::NothingGiven);
    }
    for (k, &i) in given.iter().enumerate() {
        if i >= d {
            return Err(GmrError::DimensionOutOfRange { index: i, dim: d });
        }
        if given[..k].contains(&i) {
            return Err(GmrError::RepeatedDimension(i));
        }
    }
    let out: Vec<usize> = (0..d).filter(|i| !given.contains(i)).collect();
    if out.is_empty() {
        return Err(GmrError::NoOutput { dim: d });
    }
    Ok(out)
}
