//! The paper's process: each step convolves the `L` state components with the `M`
//! components of `P(u | t_k)` (eq. 16), `M L` of them, which the caller then reduces.

use super::Flat;
use crate::error::PredictError;
use crate::human::HumanModel;
use gmm_core::linalg::{congruence, mat_vec};
use gmr::Conditional;
use hilcps_dynamics::LinearSystem;

/// The per-step buffers.
#[derive(Debug, Clone)]
pub(super) struct Independent {
    /// The start every run begins from.
    pub start: Flat,
    /// `B S_i B^T` of each input component (constant in t: GMR covariances are).
    b_cov_b: Vec<f64>,
    cond: Conditional,
    /// `B mu_i(t_k)`.
    bu: Vec<f64>,
    /// `A mu_j` and `A S_j A^T` of the current components.
    a_mean: Vec<f64>,
    a_cov_a: Vec<f64>,
}

impl Independent {
    /// Buffers for up to `room` state components.
    pub fn new(
        sys: &LinearSystem,
        human: &HumanModel,
        start: Flat,
        start_time: f64,
        room: usize,
    ) -> Result<Self, PredictError> {
        let (n, m) = (sys.state_dim(), sys.input_dim());
        let big_m = human.conditioner().len();
        let mut b_cov_b = vec![0.0; big_m * n * n];
        let mut tmp = vec![0.0; n * n.max(m)];
        for (i, s) in human.conditioner().covariances().enumerate() {
            congruence(sys.b(), n, m, s, &mut tmp, &mut b_cov_b[i * n * n..(i + 1) * n * n]);
        }
        Ok(Independent {
            start,
            b_cov_b,
            cond: human.conditioner().condition_flat(&[start_time])?,
            bu: vec![0.0; big_m * n],
            a_mean: vec![0.0; room * n],
            a_cov_a: vec![0.0; room * n * n],
        })
    }

    /// Eq. 16 from `t_k`: component `(i, j)` at index `i L + j`, as the paper orders
    /// its double sum.
    pub fn step(
        &mut self,
        sys: &LinearSystem,
        human: &HumanModel,
        cur: &Flat,
        next: &mut Flat,
        tmp: &mut [f64],
        t: f64,
    ) -> Result<(), PredictError> {
        let (n, m) = (sys.state_dim(), sys.input_dim());
        human.conditioner().condition_into(&[t], &mut tmp[..1], &mut self.cond)?;
        let big_m = self.cond.weights.len();
        for i in 0..big_m {
            mat_vec(sys.b(), n, m, &self.cond.means[i * m..(i + 1) * m], &mut self.bu[i * n..(i + 1) * n]);
        }
        let l = cur.weights.len();
        for j in 0..l {
            let (mu, s) = (&cur.means[j * n..(j + 1) * n], &cur.covs[j * n * n..(j + 1) * n * n]);
            mat_vec(sys.a(), n, n, mu, &mut self.a_mean[j * n..(j + 1) * n]);
            congruence(sys.a(), n, n, s, tmp, &mut self.a_cov_a[j * n * n..(j + 1) * n * n]);
        }
        next.weights.clear();
        next.means.clear();
        next.covs.clear();
        // Whole rows at a time (`extend` of a zip checks the capacity once).
        for i in 0..big_m {
            let (bu, bsb) = (&self.bu[i * n..(i + 1) * n], &self.b_cov_b[i * n * n..(i + 1) * n * n]);
            for j in 0..l {
                next.weights.push(self.cond.weights[i] * cur.weights[j]);
                let (am, asa) = (&self.a_mean[j * n..(j + 1) * n], &self.a_cov_a[j * n * n..(j + 1) * n * n]);
                next.means.extend(am.iter().zip(bu).map(|(a, b)| a + b));
                next.covs.extend(asa.iter().zip(bsb).map(|(a, b)| a + b));
            }
        }
        Ok(())
    }
}
