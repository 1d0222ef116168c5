//! The latent input state conditioned on the inputs the operator has applied: an exact
//! Kalman filter per component of the process's initial mixture.
//!
//! The process says `eps_k = C(t_k) h_k + diag(white(t_k)) w_k` with `eps_k = S(t_k)^-1
//! (u_k - m(t_k))` and `h_{k+1} = F h_k + q`. Every component `c` of the initial
//! mixture of `h_0` stays Gaussian under these linear-Gaussian observations, and its
//! weight is multiplied by the likelihood of what was seen, so the posterior of `h_k`
//! given `u_0..u_{k-1}` is a mixture of as many components, exactly:
//!
//! ```text
//! y = eps - C mu,  S = C P C^T + diag(white^2) = L L^T,  z = L^-1 y,  U = L^-1 C P
//! mu' = mu + U^T z,  P' = P - U^T U,  ln w' = ln w - |z|^2 / 2 - ln det L - m ln(2 pi) / 2
//! ```
//!
//! then `mu = F mu`, `P = F P F^T + Q` to the next step. Weights are kept in log space
//! and normalised by log-sum-exp after each observation. A component of trial scale
//! class `s` observes `eps / sqrt(s)` under the unit process, and its weight takes the
//! change of variables' `-(m / 2) ln s` too: the classes' posterior is exact as well.
//!
//! With a condition interval ([`LatentProcess::conditions_on`]) the filter conditions
//! on the rows the process takes and keeps the latest row's update aside: `post` is
//! the posterior given those rows and the latest, `aside` the one without the latest
//! (both moved on together), so the next row starts from `aside`. Either is exact
//! conditioning on a subset of the inputs.

use crate::error::PredictError;
use crate::human::{HumanModel, Moments};
use crate::predict::{Flat, FlatRef};
use gmm_core::linalg::{LN_2PI, cholesky, congruence, log_sum_exp, mat_vec, solve_lower_in_place};
use gmr::LatentProcess;

/// The filter's state and scratch (allocation-free after construction).
#[derive(Debug, Clone)]
pub(crate) struct LatentFilter {
    process: LatentProcess,
    moments: Moments,
    m: usize,
    p: usize,
    /// The process's initial mixture of `h_0` (per scale class, class-major) and each
    /// component's scale class.
    initial: Flat,
    scales: Vec<f64>,
    /// The posterior of `h_step` (weights normalised) and its log weights.
    post: Flat,
    log_w: Vec<f64>,
    /// The step `k` whose latent state `post` describes.
    pub step: usize,
    /// The time of the last row taken, and whether `post` has also seen a later row
    /// not taken (then `aside`, `aside_log_w` hold the posterior without it).
    taken: Option<f64>,
    pending: bool,
    aside: Flat,
    aside_log_w: Vec<f64>,
    /// `F` and `Q` over one step.
    f: Vec<f64>,
    q: Vec<f64>,
    /// One observation's `C` (`m x p`), white sd (`m`), `eps`, and per-component scratch.
    c: Vec<f64>,
    white: Vec<f64>,
    eps: Vec<f64>,
    y: Vec<f64>,
    cp: Vec<f64>,
    s: Vec<f64>,
    l: Vec<f64>,
    tmp: Vec<f64>,
    cov: Vec<f64>,
}

impl LatentFilter {
    pub fn new(human: &HumanModel, process: &LatentProcess, dt: f64) -> Result<Self, PredictError> {
        let (m, p) = (process.inputs(), process.latent_dim());
        let (mut f, mut q) = (vec![0.0; p * p], vec![0.0; p * p]);
        process.transition_into(dt, &mut f, &mut q);
        let (init, scales) = process.initial_classes()?;
        let initial =
            Flat { weights: init.weights().to_vec(), means: init.flat_means(), covs: init.flat_covariances() };
        let log_w: Vec<f64> = initial.weights.iter().map(|w| w.ln()).collect();
        Ok(LatentFilter {
            process: process.clone(),
            moments: Moments::new(human)?,
            m,
            p,
            post: initial.clone(),
            aside: initial.clone(),
            aside_log_w: log_w.clone(),
            initial,
            scales,
            log_w,
            step: 0,
            taken: None,
            pending: false,
            f,
            q,
            c: vec![0.0; m * p],
            white: vec![0.0; m],
            eps: vec![0.0; m],
            y: vec![0.0; m],
            cp: vec![0.0; m * p],
            s: vec![0.0; m * m],
            l: vec![0.0; m * m],
            tmp: vec![0.0; p * p],
            cov: vec![0.0; p * p],
        })
    }

    /// Back to the process's initial distribution at step 0 (a new trial).
    pub fn reset(&mut self) {
        self.post.copy_from(&self.initial);
        for (lw, w) in self.log_w.iter_mut().zip(&self.initial.weights) {
            *lw = w.ln();
        }
        self.step = 0;
        self.taken = None;
        self.pending = false;
    }

    /// The posterior of the latent state at [`LatentFilter::step`].
    pub fn posterior(&self) -> FlatRef<'_> {
        self.post.as_ref()
    }

    /// Each posterior component's scale class.
    pub fn scales(&self) -> &[f64] {
        &self.scales
    }

    /// Conditions on the input `u` applied at step [`LatentFilter::step`] (time `t`):
    /// for good if the process takes the row, else until the next row arrives. On an
    /// error the filter is unchanged.
    pub fn observe(&mut self, human: &HumanModel, t: f64, u: &[f64]) -> Result<(), PredictError> {
        let take = self.process.conditions_on(t, self.taken);
        // The previous row was not taken: start from the posterior without it.
        if self.pending {
            self.swap_aside();
        }
        if let Err(e) = self.prepare(human, t, u) {
            if self.pending {
                self.swap_aside();
            }
            return Err(e);
        }
        if take {
            self.taken = Some(t);
            self.pending = false;
        } else {
            self.aside.copy_from(&self.post);
            self.aside_log_w.clone_from(&self.log_w);
            self.pending = true;
        }
        self.apply();
        Ok(())
    }

    fn swap_aside(&mut self) {
        std::mem::swap(&mut self.post, &mut self.aside);
        std::mem::swap(&mut self.log_w, &mut self.aside_log_w);
    }

    /// The observation's `eps`, `C` and white sd, and a check that every component's
    /// innovation covariance is positive definite (nothing else changes).
    fn prepare(&mut self, human: &HumanModel, t: f64, u: &[f64]) -> Result<(), PredictError> {
        let m = self.m;
        self.moments.at(human, t)?;
        for ((e, &x), &mean) in self.eps.iter_mut().zip(u).zip(&self.moments.mean) {
            *e = x - mean;
        }
        solve_lower_in_place(&self.moments.chol, m, &mut self.eps);
        self.process.observation_into(t, &mut self.c, &mut self.white);
        // Check every component first, so that a degenerate one leaves nothing half-done.
        for j in 0..self.log_w.len() {
            self.innovation(j);
            if !cholesky(&self.s, m, &mut self.l) {
                return Err(PredictError::NonFinite(format!(
                    "the input at t = {t}: its predicted covariance under latent component {j} is singular"
                )));
            }
        }
        Ok(())
    }

    /// The update of every component by the prepared observation.
    fn apply(&mut self) {
        let (m, p) = (self.m, self.p);
        for j in 0..self.log_w.len() {
            self.innovation(j);
            let _ = cholesky(&self.s, m, &mut self.l);
            // z = L^-1 y, U = L^-1 C P (row by row: forward substitution on the rows of C P).
            solve_lower_in_place(&self.l, m, &mut self.y);
            for i in 0..m {
                for k in 0..i {
                    let lik = self.l[i * m + k];
                    for x in 0..p {
                        self.cp[i * p + x] -= lik * self.cp[k * p + x];
                    }
                }
                let d = self.l[i * m + i];
                for x in 0..p {
                    self.cp[i * p + x] /= d;
                }
            }
            let log_det: f64 = (0..m).map(|i| self.l[i * m + i].ln()).sum();
            let quad: f64 = self.y.iter().map(|z| z * z).sum();
            // A class's change of variables, `-(m / 2) ln s`: exactly 0 at scale 1.
            self.log_w[j] += -0.5 * quad - log_det - 0.5 * m as f64 * LN_2PI - 0.5 * m as f64 * self.scales[j].ln();
            let (mean, cov) =
                (&mut self.post.means[j * p..(j + 1) * p], &mut self.post.covs[j * p * p..(j + 1) * p * p]);
            for (a, mu) in mean.iter_mut().enumerate() {
                *mu += (0..m).map(|i| self.cp[i * p + a] * self.y[i]).sum::<f64>();
            }
            for a in 0..p {
                for b in 0..=a {
                    let v = cov[a * p + b] - (0..m).map(|i| self.cp[i * p + a] * self.cp[i * p + b]).sum::<f64>();
                    cov[a * p + b] = v;
                    cov[b * p + a] = v;
                }
            }
        }
        let total = log_sum_exp(&self.log_w);
        for (lw, w) in self.log_w.iter_mut().zip(self.post.weights.iter_mut()) {
            *lw -= total;
            *w = lw.exp();
        }
    }

    /// `y = eps / sqrt(s) - C mu`, `C P` and `S = C P C^T + diag(white^2)` of component
    /// `j` (of scale class `s`).
    fn innovation(&mut self, j: usize) {
        let (m, p) = (self.m, self.p);
        let (mean, cov) = (&self.post.means[j * p..(j + 1) * p], &self.post.covs[j * p * p..(j + 1) * p * p]);
        mat_vec(&self.c, m, p, mean, &mut self.y);
        // Dividing by the root of scale 1 is exact.
        let root = self.scales[j].sqrt();
        for (y, e) in self.y.iter_mut().zip(&self.eps) {
            *y = e / root - *y;
        }
        for i in 0..m {
            for x in 0..p {
                self.cp[i * p + x] = (0..p).map(|k| self.c[i * p + k] * cov[k * p + x]).sum();
            }
        }
        for i in 0..m {
            for k in 0..=i {
                let v: f64 = (0..p).map(|x| self.cp[i * p + x] * self.c[k * p + x]).sum();
                self.s[i * m + k] = v;
                self.s[k * m + i] = v;
            }
            self.s[i * m + i] += self.white[i] * self.white[i];
        }
    }

    /// One step ahead without an observation: `h' = F h + q` (the posterior aside too).
    pub fn advance(&mut self) {
        let p = self.p;
        for flat in [Some(&mut self.post), self.pending.then_some(&mut self.aside)].into_iter().flatten() {
            for j in 0..flat.weights.len() {
                let mean = &mut flat.means[j * p..(j + 1) * p];
                self.tmp[..p].copy_from_slice(mean);
                mat_vec(&self.f, p, p, &self.tmp[..p], mean);
                let cov = &mut flat.covs[j * p * p..(j + 1) * p * p];
                congruence(&self.f, p, p, cov, &mut self.tmp, &mut self.cov);
                for (c, (x, q)) in cov.iter_mut().zip(self.cov.iter().zip(&self.q)) {
                    *c = x + q;
                }
            }
        }
        self.step += 1;
    }
}
