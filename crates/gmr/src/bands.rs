//! Mean and standard-deviation bands of a regression over a grid (the paper's Fig. 3).

use crate::condition::Conditioner;
use crate::error::GmrError;

/// The moment-matched mean and standard deviation of each output at one input.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// The conditioning value.
    pub at: Vec<f64>,
    /// Mean of each output dimension.
    pub mean: Vec<f64>,
    /// Standard deviation of each output dimension (law of total covariance).
    pub sd: Vec<f64>,
}

impl Band {
    /// `mean - n sd` for each output.
    pub fn lower(&self, n: f64) -> Vec<f64> {
        self.mean.iter().zip(&self.sd).map(|(m, s)| m - n * s).collect()
    }

    /// `mean + n sd` for each output.
    pub fn upper(&self, n: f64) -> Vec<f64> {
        self.mean.iter().zip(&self.sd).map(|(m, s)| m + n * s).collect()
    }
}

/// Bands at each point of `grid` (row-major, one conditioning value a row).
pub fn bands(gmr: &Conditioner, grid: &[f64]) -> Result<Vec<Band>, GmrError> {
    let p = gmr.given().len();
    let q = gmr.output().len();
    let conds = gmr.condition_many(grid)?;
    Ok(grid
        .chunks_exact(p)
        .zip(conds)
        .map(|(x, c)| {
            let (mean, cov) = gmr.moments(&c);
            let sd = (0..q).map(|j| cov[j * q + j].max(0.0).sqrt()).collect();
            Band { at: x.to_vec(), mean, sd }
        })
        .collect())
}
