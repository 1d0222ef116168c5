//! The input laws, ready to sample: per step, the mixture `P(u | t_k)` (the independent
//! process) or the latent process's maps.

use crate::error::PredictError;
use crate::human::{HumanModel, Moments};
use gmr::LatentProcess;
use hilcps_dynamics::TimeGrid;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

/// The input law at one step, ready to sample: cumulative weights, means and square
/// roots of the covariances of `P(u | t_k)`.
#[derive(Debug, Clone)]
pub(super) struct StepLaw {
    pub(super) cumulative: Vec<f64>,
    pub(super) means: Vec<f64>,
    pub(super) factors: Vec<f64>,
}

/// Per-step input laws for the model, computed once for all samples.
pub(super) fn model_laws(human: &HumanModel, grid: &TimeGrid, m: usize) -> Result<Vec<StepLaw>, PredictError> {
    let gmr = human.conditioner();
    let factors: Vec<f64> = gmr
        .covariances()
        .map(|s| gmm_core::Gaussian::new(vec![0.0; m], s.to_vec()).map(|g| g.factor().to_vec()))
        .collect::<Result<Vec<_>, _>>()?
        .concat();
    (0..grid.steps)
        .map(|k| {
            let c = gmr.condition_flat(&[grid.time(k)])?;
            let mut acc = 0.0;
            let cumulative = c.weights.iter().map(|w| {
                acc += w;
                acc
            });
            Ok(StepLaw { cumulative: cumulative.collect(), means: c.means, factors: factors.clone() })
        })
        .collect()
}

/// Draws `u` from one step's law into `u` (scratch `z`).
#[inline(always)]
pub(super) fn draw_input<R: Rng>(law: &StepLaw, m: usize, rng: &mut R, z: &mut [f64], u: &mut [f64]) {
    let target: f64 = rng.random::<f64>() * law.cumulative[law.cumulative.len() - 1];
    let i = law.cumulative.iter().position(|&c| target < c).unwrap_or(law.cumulative.len() - 1);
    for zj in z.iter_mut() {
        *zj = StandardNormal.sample(rng);
    }
    let f = &law.factors[i * m * m..(i + 1) * m * m];
    for r in 0..m {
        let mut acc = law.means[i * m + r];
        for c in 0..m {
            acc += f[r * m + c] * z[c];
        }
        u[r] = acc;
    }
}

/// The latent process's per-step maps for sampling: the input is
/// `u_k = mean_k + G_k h_k + W_k w_k` (`G_k = S(t_k) C(t_k)`, `W_k = S(t_k) diag(white)`)
/// and the latent state moves by `h' = F h + L xi` (`L L^T = Q`; both sparse: the
/// factors stay, each remainder block mixes at most two states).
#[derive(Debug, Clone)]
pub(super) struct LatentLaws {
    /// Inputs `m` and latent dimension `p`.
    pub m: usize,
    pub p: usize,
    /// Per step: `mean_k` (`m`), `G_k` (`m x p`), `W_k` (`m x m`).
    pub mean: Vec<f64>,
    pub gain: Vec<f64>,
    pub white: Vec<f64>,
    /// The nonzero entries of `F` and of `L` by row: `(column, value)`, each row's
    /// entries from `starts[i]` to `starts[i + 1]`.
    pub decay: Sparse,
    pub shock: Sparse,
}

/// A sparse `p x p` matrix by rows.
#[derive(Debug, Clone)]
pub(super) struct Sparse {
    starts: Vec<usize>,
    entries: Vec<(usize, f64)>,
}

impl Sparse {
    fn new(a: &[f64], p: usize) -> Self {
        let mut starts = vec![0];
        let mut entries = Vec::new();
        for i in 0..p {
            entries.extend((0..p).filter(|&j| a[i * p + j] != 0.0).map(|j| (j, a[i * p + j])));
            starts.push(entries.len());
        }
        Sparse { starts, entries }
    }

    /// Row `i`'s product with `x`, left to right.
    #[inline(always)]
    fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        self.entries[self.starts[i]..self.starts[i + 1]].iter().map(|&(j, v)| v * x[j]).sum()
    }
}

impl LatentLaws {
    pub fn new(human: &HumanModel, process: &LatentProcess, grid: &TimeGrid) -> Result<Self, PredictError> {
        let (m, p) = (human.inputs(), process.latent_dim());
        let mut moments = Moments::new(human)?;
        let (mut c, mut w) = (vec![0.0; m * p], vec![0.0; m]);
        let (mut mean, mut gain, mut white) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..grid.steps {
            let t = grid.time(k);
            moments.at(human, t)?;
            process.observation_into(t, &mut c, &mut w);
            mean.extend_from_slice(&moments.mean);
            let s = &moments.chol;
            for r in 0..m {
                for j in 0..p {
                    gain.push((0..m).map(|q| s[r * m + q] * c[q * p + j]).sum());
                }
            }
            for r in 0..m {
                for q in 0..m {
                    white.push(s[r * m + q] * w[q]);
                }
            }
        }
        let (mut f, mut q) = (vec![0.0; p * p], vec![0.0; p * p]);
        process.transition_into(grid.dt, &mut f, &mut q);
        let mut l = vec![0.0; p * p];
        gmm_core::linalg::semidefinite_cholesky(&q, p, &mut l);
        Ok(LatentLaws { m, p, mean, gain, white, decay: Sparse::new(&f, p), shock: Sparse::new(&l, p) })
    }

    /// Draws step `k`'s input into `u` from the latent state `h` (scratch `z`, `m`
    /// entries, and `xi`, `2 p`), then moves `h` on: `m` normals for the white part,
    /// then `p` for the latent shocks. `root_scale` is the square root of the trial's
    /// scale class: the deviation from the mean is multiplied by it (at 1, the sum is
    /// the unscaled one's, term for term).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn draw<R: Rng>(
        &self,
        k: usize,
        rng: &mut R,
        h: &mut [f64],
        z: &mut [f64],
        xi: &mut [f64],
        u: &mut [f64],
        root_scale: f64,
    ) {
        let (m, p) = (self.m, self.p);
        for zj in z.iter_mut() {
            *zj = StandardNormal.sample(rng);
        }
        let (mean, gain, white) = (
            &self.mean[k * m..(k + 1) * m],
            &self.gain[k * m * p..(k + 1) * m * p],
            &self.white[k * m * m..(k + 1) * m * m],
        );
        let unit = root_scale == 1.0;
        for r in 0..m {
            let mut acc = if unit { mean[r] } else { 0.0 };
            for j in 0..p {
                acc += gain[r * p + j] * h[j];
            }
            for q in 0..m {
                acc += white[r * m + q] * z[q];
            }
            u[r] = if unit { acc } else { mean[r] + root_scale * acc };
        }
        let (xi, moved) = xi.split_at_mut(p);
        for x in xi.iter_mut() {
            *x = StandardNormal.sample(rng);
        }
        for (j, out) in moved.iter_mut().enumerate() {
            *out = self.decay.row_dot(j, h) + self.shock.row_dot(j, xi);
        }
        h.copy_from_slice(moved);
    }
}
