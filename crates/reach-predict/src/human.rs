//! The human model: the regression `P(u | t)` and the input process over time.

use crate::error::PredictError;
use gmm_core::Mixture;
use gmm_core::linalg::cholesky;
use gmr::{Conditional, Conditioner, InputProcess};

/// The human input model: a joint mixture over `[t, u]` conditioned on time, and how a
/// trial's inputs are correlated in time ([`InputProcess`]).
///
/// With [`InputProcess::Independent`] (the paper's model) every step's input is drawn
/// from `P(u | t_k)` on its own. With a latent process the input is
/// `u_k = m(t_k) + S(t_k) eps_k`, `m` and `S S^T` the mean and covariance of
/// `P(u | t_k)`, and `eps_k` linear in a latent state carried beside the system's.
#[derive(Debug, Clone)]
pub struct HumanModel {
    gmr: Conditioner,
    process: InputProcess,
}

impl HumanModel {
    /// The paper's model from a joint mixture whose dimension `time_dim` is time and
    /// whose other dimensions, in order, are the system's `inputs` inputs.
    pub fn new(joint: &Mixture, time_dim: usize, inputs: usize) -> Result<Self, PredictError> {
        if joint.dim() != inputs + 1 {
            return Err(PredictError::Shape(format!(
                "the human model has {} dimensions but the system has {inputs} inputs (+1 for time expected)",
                joint.dim()
            )));
        }
        let gmr = Conditioner::new(joint, &[time_dim])?;
        Ok(HumanModel { gmr, process: InputProcess::Independent })
    }

    /// The same regression with `process` (whose inputs must be the regression's).
    pub fn with_process(self, process: InputProcess) -> Result<Self, PredictError> {
        if let Some(p) = process.latent()
            && p.inputs() != self.inputs()
        {
            return Err(PredictError::Shape(format!(
                "the input process has {} inputs, the regression {}",
                p.inputs(),
                self.inputs()
            )));
        }
        Ok(HumanModel { process, ..self })
    }

    /// A model around a given conditioner (for example, one with clamping).
    pub fn with_conditioner(gmr: Conditioner) -> Self {
        HumanModel { gmr, process: InputProcess::Independent }
    }

    /// The conditioner.
    pub fn conditioner(&self) -> &Conditioner {
        &self.gmr
    }

    /// The input process.
    pub fn process(&self) -> &InputProcess {
        &self.process
    }

    /// The number of inputs.
    pub fn inputs(&self) -> usize {
        self.gmr.output().len()
    }

    /// The dimension of the latent state carried beside the system's (0 for the paper's
    /// model).
    pub fn latent_dim(&self) -> usize {
        self.process.latent().map_or(0, |p| p.latent_dim())
    }
}

/// Scratch for the moments of `P(u | t)` without allocation.
#[derive(Debug, Clone)]
pub(crate) struct Moments {
    cond: Conditional,
    scratch: Vec<f64>,
    /// The mean `m(t)`.
    pub mean: Vec<f64>,
    cov: Vec<f64>,
    /// The lower Cholesky factor `S(t)` of the covariance.
    pub chol: Vec<f64>,
}

impl Moments {
    pub fn new(human: &HumanModel) -> Result<Self, PredictError> {
        let m = human.inputs();
        Ok(Moments {
            cond: human.gmr.condition_flat(&[0.0])?,
            scratch: vec![0.0; 1],
            mean: vec![0.0; m],
            cov: vec![0.0; m * m],
            chol: vec![0.0; m * m],
        })
    }

    /// `m(t)` and `S(t)`.
    pub fn at(&mut self, human: &HumanModel, t: f64) -> Result<(), PredictError> {
        human.gmr.condition_into(&[t], &mut self.scratch, &mut self.cond)?;
        human.gmr.moments_into(&self.cond, &mut self.mean, &mut self.cov);
        let m = self.mean.len();
        if !cholesky(&self.cov, m, &mut self.chol) {
            return Err(PredictError::Shape(format!("the regression's covariance at t = {t} is singular")));
        }
        Ok(())
    }
}
