//! A latent input process: the state is carried with the process's latent state
//! `h = [f; a]`, and every step is one linear-Gaussian map of `[x; h]`,
//!
//! ```text
//! x' = A x + G_k h + B m(t_k) + W_k w,   h' = F h + q,   G_k = B S(t_k) C(t_k), W_k = B S(t_k) diag(white)
//! ```
//!
//! the same for every component. So after `k` steps a start `z_0 = [x_0; h_0]` has moved
//! to `Phi_k z_0 + c_k` plus Gaussian noise `N_k` common to all, and a component that
//! started as state component `l` beside latent component `c` (independent) is
//!
//! ```text
//! x_k ~ N(Phi_xx m_l + Phi_xh mu_c + c_x,  Phi_xx S_l Phi_xx^T + Phi_xh P_c Phi_xh^T + N_xx)
//! ```
//!
//! The map is advanced once a step (small matrices); each state component and each
//! latent component is mapped once; the `L K` pairs are sums. Nothing is merged, so
//! every step is exact: the components never multiply.
//!
//! A trial scale class `s` (`gmr::ScaleClass`) multiplies the residual, and so `G_k`
//! and `W_k`, by `sqrt(s)`: `Phi_xh` by `sqrt(s)` and `N_xx` by `s`, while `Phi_xx`,
//! `c_x` and the latent state's own motion stay. Each latent component carries its
//! class's scale, and its pairs are `x_k ~ N(Phi_xx m_l + sqrt(s) Phi_xh mu_c + c_x,
//! Phi_xx S_l Phi_xx^T + s (Phi_xh P_c Phi_xh^T + N_xx))`: the map is still advanced
//! once, for the unit scale.

use super::products::{congruence_sparse, mul, mul_sparse_left, mul_sparse_right, mul_t_sparse_right};
use super::{Flat, FlatRef};
use crate::error::PredictError;
use crate::human::{HumanModel, Moments};
use gmm_core::Mixture;
use gmm_core::linalg::{congruence, mat_vec};
use gmr::LatentProcess;
use hilcps_dynamics::LinearSystem;

/// The latent process's engine.
#[derive(Debug, Clone)]
pub(super) struct Latent {
    process: LatentProcess,
    moments: Moments,
    n: usize,
    m: usize,
    p: usize,
    /// The initial state components (`n`-dimensional) and the process's initial latent
    /// components (`p`-dimensional), independent of each other: where every
    /// [`Latent::restart`] begins.
    initial_states: Flat,
    initial_prior: Flat,
    /// Each initial latent component's scale class (1 without classes).
    initial_scales: Vec<f64>,
    /// The current run's start.
    states: Flat,
    prior: Flat,
    scales: Vec<f64>,
    /// The map so far: `Phi_xx` (`n x n`), `Phi_xh` (`n x p`), `Phi_hh` (`p x p`), `c_x`,
    /// and the noise `N_xx`, `N_xh`, `N_hh`.
    phi_xx: Vec<f64>,
    phi_xh: Vec<f64>,
    phi_hh: Vec<f64>,
    c_x: Vec<f64>,
    n_xx: Vec<f64>,
    n_xh: Vec<f64>,
    n_hh: Vec<f64>,
    /// One step's matrices: `C(t)` (`m x p`), the white sd (`m`), `F`, `Q_h`, `B S`, `G`.
    obs: Vec<f64>,
    white: Vec<f64>,
    f: Vec<f64>,
    q: Vec<f64>,
    bs: Vec<f64>,
    g: Vec<f64>,
    /// Scratch for the map's update.
    s1: Vec<f64>,
    s2: Vec<f64>,
    s3: Vec<f64>,
    /// Each state component's and each latent component's image.
    state_mean: Vec<f64>,
    state_cov: Vec<f64>,
    prior_mean: Vec<f64>,
    prior_cov: Vec<f64>,
}

fn flat(m: &Mixture) -> Flat {
    Flat { weights: m.weights().to_vec(), means: m.flat_means(), covs: m.flat_covariances() }
}

impl Latent {
    pub fn new(
        sys: &LinearSystem,
        human: &HumanModel,
        process: &LatentProcess,
        initial: &Mixture,
        dt: f64,
    ) -> Result<Self, PredictError> {
        let (n, m, p) = (sys.state_dim(), sys.input_dim(), process.latent_dim());
        let (mut f, mut q) = (vec![0.0; p * p], vec![0.0; p * p]);
        process.transition_into(dt, &mut f, &mut q);
        let (prior, scales) = process.initial_classes()?;
        let big = n.max(p);
        let (l, k) = (initial.len(), prior.len());
        Ok(Latent {
            process: process.clone(),
            moments: Moments::new(human)?,
            n,
            m,
            p,
            initial_states: flat(initial),
            initial_prior: flat(&prior),
            initial_scales: scales.clone(),
            states: flat(initial),
            prior: flat(&prior),
            scales,
            phi_xx: vec![0.0; n * n],
            phi_xh: vec![0.0; n * p],
            phi_hh: vec![0.0; p * p],
            c_x: vec![0.0; n],
            n_xx: vec![0.0; n * n],
            n_xh: vec![0.0; n * p],
            n_hh: vec![0.0; p * p],
            obs: vec![0.0; m * p],
            white: vec![0.0; m],
            f,
            q,
            bs: vec![0.0; n * m],
            g: vec![0.0; n * p],
            s1: vec![0.0; big * big],
            s2: vec![0.0; big * big],
            s3: vec![0.0; big * big],
            state_mean: vec![0.0; l * n],
            state_cov: vec![0.0; l * n * n],
            prior_mean: vec![0.0; k * n],
            prior_cov: vec![0.0; k * n * n],
        })
    }

    /// The number of components: state components times latent components.
    pub fn len(&self) -> usize {
        self.states.weights.len() * self.prior.weights.len()
    }

    /// Back to the start: the identity map, and the start's state mixture in `cur`.
    pub fn restart(&mut self, cur: &mut Flat) {
        self.states.copy_from(&self.initial_states);
        self.prior.copy_from(&self.initial_prior);
        self.scales.clone_from(&self.initial_scales);
        self.reset_map();
        self.images(cur);
    }

    /// A start of its own: the state components `state` (`n`-dimensional) beside the
    /// latent components `latent` (`p`-dimensional, with each one's scale class;
    /// `None`: the process's initial ones), independent; the identity map, and the
    /// start's state mixture in `cur`. Allocates only when a start has more components
    /// than any before it.
    pub fn start_from(&mut self, cur: &mut Flat, state: FlatRef<'_>, latent: Option<(FlatRef<'_>, &[f64])>) {
        let (n, p) = (self.n, self.p);
        debug_assert_eq!(state.means.len(), state.weights.len() * n);
        state.copy_into(&mut self.states);
        match latent {
            Some((latent, scales)) => {
                debug_assert_eq!(latent.means.len(), latent.weights.len() * p);
                debug_assert_eq!(scales.len(), latent.weights.len());
                latent.copy_into(&mut self.prior);
                self.scales.clear();
                self.scales.extend_from_slice(scales);
            }
            None => {
                self.prior.copy_from(&self.initial_prior);
                self.scales.clone_from(&self.initial_scales);
            }
        }
        let (l, k) = (self.states.weights.len(), self.prior.weights.len());
        self.state_mean.resize(l * n, 0.0);
        self.state_cov.resize(l * n * n, 0.0);
        self.prior_mean.resize(k * n, 0.0);
        self.prior_cov.resize(k * n * n, 0.0);
        self.reset_map();
        self.images(cur);
    }

    /// The identity map and no noise.
    fn reset_map(&mut self) {
        let (n, p) = (self.n, self.p);
        for v in [
            &mut self.phi_xx,
            &mut self.phi_xh,
            &mut self.phi_hh,
            &mut self.c_x,
            &mut self.n_xx,
            &mut self.n_xh,
            &mut self.n_hh,
        ] {
            v.fill(0.0);
        }
        for i in 0..n {
            self.phi_xx[i * n + i] = 1.0;
        }
        for i in 0..p {
            self.phi_hh[i * p + i] = 1.0;
        }
    }

    /// One step from `t`: the map advances by the step's `T`, then the components.
    pub fn step(&mut self, sys: &LinearSystem, human: &HumanModel, cur: &mut Flat, t: f64) -> Result<(), PredictError> {
        let (n, m, p) = (self.n, self.m, self.p);
        self.moments.at(human, t)?;
        self.process.observation_into(t, &mut self.obs, &mut self.white);
        let (a, b) = (sys.a(), sys.b());
        // B S (n x m) and G = B S C (n x p). The products skip zero entries of the
        // block-diagonal F, its powers and noise, the system's A and the Cholesky
        // factor, with the dense products' bits (`products`).
        mul_sparse_right(b, &self.moments.chol, n, m, m, &mut self.bs);
        mul(&self.bs, &self.obs, n, m, p, &mut self.g);
        // N_xx' = A N_xx A^T + A N_xh G^T + G N_xh^T A^T + G N_hh G^T + W W^T.
        let (s1, s2, s3) = (&mut self.s1, &mut self.s2, &mut self.s3);
        congruence_sparse(a, n, n, &self.n_xx, s1, s2);
        mul_sparse_left(a, &self.n_xh, n, n, p, s1); // A N_xh (n x p)
        mul_sparse_right(&self.g, &self.n_hh, n, p, p, s3); // G N_hh (n x p)
        for i in 0..n {
            for j in 0..=i {
                let cross: f64 =
                    (0..p).map(|x| s1[i * p + x] * self.g[j * p + x] + s1[j * p + x] * self.g[i * p + x]).sum();
                let latent: f64 = (0..p).map(|x| s3[i * p + x] * self.g[j * p + x]).sum();
                let white: f64 =
                    (0..m).map(|x| self.bs[i * m + x] * self.white[x] * self.white[x] * self.bs[j * m + x]).sum();
                let v = s2[i * n + j] + cross + latent + white;
                self.n_xx[i * n + j] = v;
                self.n_xx[j * n + i] = v;
            }
        }
        // N_xh' = (A N_xh + G N_hh) F^T, N_hh' = F N_hh F^T + Q_h.
        for i in 0..n * p {
            s1[i] += s3[i];
        }
        mul_t_sparse_right(s1, &self.f, n, p, p, &mut self.n_xh);
        congruence_sparse(&self.f, p, p, &self.n_hh, s1, s2);
        for (v, (x, y)) in self.n_hh.iter_mut().zip(s2.iter().zip(&self.q)) {
            *v = x + y;
        }
        // Phi_xh' = A Phi_xh + G Phi_hh, Phi_xx' = A Phi_xx, Phi_hh' = F Phi_hh.
        mul_sparse_left(a, &self.phi_xh, n, n, p, s1);
        mul_sparse_right(&self.g, &self.phi_hh, n, p, p, s3);
        for i in 0..n * p {
            self.phi_xh[i] = s1[i] + s3[i];
        }
        mul_sparse_left(a, &self.phi_xx, n, n, n, s1);
        self.phi_xx.copy_from_slice(&s1[..n * n]);
        mul_sparse_left(&self.f, &self.phi_hh, p, p, p, s1);
        self.phi_hh.copy_from_slice(&s1[..p * p]);
        // c_x' = A c_x + B m.
        mat_vec(a, n, n, &self.c_x, s1);
        mat_vec(b, n, m, &self.moments.mean, s3);
        for i in 0..n {
            self.c_x[i] = s1[i] + s3[i];
        }
        self.images(cur);
        Ok(())
    }

    /// Every component's state distribution under the map so far, into `cur`.
    fn images(&mut self, cur: &mut Flat) {
        let (n, p) = (self.n, self.p);
        let (l, k) = (self.states.weights.len(), self.prior.weights.len());
        for s in 0..l {
            mat_vec(
                &self.phi_xx,
                n,
                n,
                &self.states.means[s * n..(s + 1) * n],
                &mut self.state_mean[s * n..(s + 1) * n],
            );
            congruence(
                &self.phi_xx,
                n,
                n,
                &self.states.covs[s * n * n..(s + 1) * n * n],
                &mut self.s1,
                &mut self.state_cov[s * n * n..(s + 1) * n * n],
            );
        }
        for c in 0..k {
            mat_vec(
                &self.phi_xh,
                n,
                p,
                &self.prior.means[c * p..(c + 1) * p],
                &mut self.prior_mean[c * n..(c + 1) * n],
            );
            congruence(
                &self.phi_xh,
                n,
                p,
                &self.prior.covs[c * p * p..(c + 1) * p * p],
                &mut self.s1,
                &mut self.prior_cov[c * n * n..(c + 1) * n * n],
            );
        }
        cur.weights.clear();
        cur.means.clear();
        cur.covs.clear();
        // Without classes (every scale 1) the sums of the unit process, unbranched.
        let unit = self.scales.iter().all(|&s| s == 1.0);
        for s in 0..l {
            for c in 0..k {
                cur.weights.push(self.states.weights[s] * self.prior.weights[c]);
                if unit {
                    for r in 0..n {
                        cur.means.push(self.state_mean[s * n + r] + self.prior_mean[c * n + r] + self.c_x[r]);
                    }
                    for e in 0..n * n {
                        cur.covs.push(self.state_cov[s * n * n + e] + self.prior_cov[c * n * n + e] + self.n_xx[e]);
                    }
                    continue;
                }
                let (scale, root) = (self.scales[c], self.scales[c].sqrt());
                for r in 0..n {
                    cur.means.push(self.state_mean[s * n + r] + root * self.prior_mean[c * n + r] + self.c_x[r]);
                }
                for e in 0..n * n {
                    cur.covs
                        .push(self.state_cov[s * n * n + e] + scale * (self.prior_cov[c * n * n + e] + self.n_xx[e]));
                }
            }
        }
    }
}
