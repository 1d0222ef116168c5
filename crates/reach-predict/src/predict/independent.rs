//! The paper's process: each step convolves the `L` state components with the `M`
//! components of `P(u | t_k)` (eq. 16), `M L` of them (less those of negligible weight
//! when Runnalls' reduction follows), which the caller then reduces.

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
    /// The cap of the Runnalls reduction that follows a step of more products; `None`
    /// when another method reduces (see "Negligible products" below).
    runnalls_cap: Option<usize>,
}

impl Independent {
    /// Buffers for up to `room` state components, for steps reduced by Runnalls' method
    /// to `runnalls_cap` components (`None`: by another method).
    pub fn new(
        sys: &LinearSystem,
        human: &HumanModel,
        start: Flat,
        start_time: f64,
        room: usize,
        runnalls_cap: Option<usize>,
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
            runnalls_cap,
        })
    }

    /// Eq. 16 from `t_k`: component `(i, j)` at index `i L + j`, as the paper orders
    /// its double sum, for the caller to reduce when there are more than its cap.
    ///
    /// # Negligible products
    /// When there are more than `runnalls_cap` products (the reduction is Runnalls', the
    /// default; other methods see every product), those whose weight `w` leaves the
    /// heaviest product's weight unchanged when added to it (`w + w_max == w_max`, `w`
    /// below half an ulp of `w_max`) are left out. Once the pilot model no longer
    /// expects an input component, its `L` products weigh `1e-19` to `1e-148` of the
    /// heaviest (a third of each step's products in the paper's prediction from step 37
    /// on). Runnalls' reduction absorbs each at a cost of about its weight, and nearly
    /// always without changing a bit of the component that absorbs it. Leaving them
    /// out moves the paper's prediction by NISE 1e-15 and its collision probability
    /// by 2e-15 relative. The mass dropped is below `2^-53 w_max` a product. See
    /// `docs/decisions.md`, "Negligible products".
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
        // When Runnalls' reduction follows (more than its cap of products), a product whose
        // weight is below half an ulp of the heaviest's is left out: the reduction would
        // absorb it (see "Negligible products" above).
        let heaviest = |w: &[f64]| w.iter().fold(0.0f64, |m, &v| m.max(v));
        // The heaviest product: rounding is monotone, so it is the product of the maxima.
        let w_max = heaviest(&self.cond.weights) * heaviest(&cur.weights);
        let prune = self.runnalls_cap.is_some_and(|cap| big_m * l > cap) && w_max > 0.0;
        // Whole rows at a time (`extend` of a zip checks the capacity once).
        for i in 0..big_m {
            let (bu, bsb) = (&self.bu[i * n..(i + 1) * n], &self.b_cov_b[i * n * n..(i + 1) * n * n]);
            for j in 0..l {
                let w = self.cond.weights[i] * cur.weights[j];
                if prune && w + w_max == w_max {
                    continue;
                }
                next.weights.push(w);
                let (am, asa) = (&self.a_mean[j * n..(j + 1) * n], &self.a_cov_a[j * n * n..(j + 1) * n * n]);
                next.means.extend(am.iter().zip(bu).map(|(a, b)| a + b));
                next.covs.extend(asa.iter().zip(bsb).map(|(a, b)| a + b));
            }
        }
        Ok(())
    }
}
