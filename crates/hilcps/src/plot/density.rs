//! A mixture's 2-D position density on a regular grid.

use super::scene::Extent;
use anyhow::{Context, Result, bail};
use gmm_core::{Gaussian, Mixture};

/// Values of a function on a regular grid of cell centres: `values[j * nx + i]` is
/// the value at `(x[i], y[j])`.
#[derive(Debug, Clone, PartialEq)]
pub struct DensityGrid {
    /// The window the grid tiles (cell centres are half a cell inside it).
    pub extent: Extent,
    /// Cell-centre horizontal coordinates, increasing (`nx` of them).
    pub x: Vec<f64>,
    /// Cell-centre vertical coordinates, increasing (`ny` of them).
    pub y: Vec<f64>,
    /// Row-major values, `ny` rows of `nx`; a density in 1/m² for [`position_density`].
    pub values: Vec<f64>,
    /// Means of the components that had no density, or one narrower than a grid
    /// cell, and were widened (see [`position_density`]); figures mark them.
    pub widened: Vec<[f64; 2]>,
}

impl DensityGrid {
    /// `f(x, y)` at the centres of an `nx x ny` grid over `extent` (each at least 2).
    pub fn from_fn(extent: Extent, nx: usize, ny: usize, mut f: impl FnMut(f64, f64) -> f64) -> Result<DensityGrid> {
        let (x, y) = centres(&extent, nx, ny)?;
        let mut values = Vec::with_capacity(nx * ny);
        for &yj in &y {
            for &xi in &x {
                values.push(f(xi, yj));
            }
        }
        Ok(DensityGrid { extent, x, y, values, widened: Vec::new() })
    }

    /// Columns.
    pub fn nx(&self) -> usize {
        self.x.len()
    }

    /// Rows.
    pub fn ny(&self) -> usize {
        self.y.len()
    }

    /// Cell width and height.
    pub fn cell(&self) -> [f64; 2] {
        let s = self.extent.span();
        [s[0] / self.nx() as f64, s[1] / self.ny() as f64]
    }

    /// The value at column `i`, row `j`.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.values[j * self.nx() + i]
    }

    /// The largest finite value (0 when there is none).
    pub fn max(&self) -> f64 {
        self.values.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max)
    }

    /// The grid's Riemann sum: the mass inside the window, for a density.
    pub fn mass(&self) -> f64 {
        let c = self.cell();
        self.values.iter().filter(|v| v.is_finite()).sum::<f64>() * c[0] * c[1]
    }
}

fn centres(e: &Extent, nx: usize, ny: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    if nx < 2 || ny < 2 {
        bail!("a density grid needs at least 2 x 2 cells, got {nx} x {ny}");
    }
    let s = e.span();
    let (dx, dy) = (s[0] / nx as f64, s[1] / ny as f64);
    let x = (0..nx).map(|i| e.x[0] + (i as f64 + 0.5) * dx).collect();
    let y = (0..ny).map(|j| e.y[0] + (j as f64 + 0.5) * dy).collect();
    Ok((x, y))
}

/// The density of the marginal of `mixture` over `dims` (two state coordinates,
/// e.g. a scenario's `position_dims`) at the centres of an `nx x ny` grid over
/// `extent`, through [`Mixture::log_pdf_many`].
///
/// **Components without a density.** A component whose 2-D marginal is singular (a
/// point mass, such as a start state known exactly, or a line) has no density, and one
/// narrower than a grid cell would fall between the grid points. Such a component
/// (smallest covariance eigenvalue below the squared smaller cell side) is widened by
/// adding `diag(dx², dy²)` to its covariance, so it shows as a blob of about one cell
/// carrying its weight; its mean is listed in [`DensityGrid::widened`] and the figures
/// draw a marker there. Other components are evaluated exactly.
pub fn position_density(
    mixture: &Mixture,
    dims: [usize; 2],
    extent: Extent,
    nx: usize,
    ny: usize,
) -> Result<DensityGrid> {
    let (x, y) = centres(&extent, nx, ny)?;
    let marginal = mixture.marginal(&dims).context("position marginal")?;
    let s = extent.span();
    let (dx, dy) = (s[0] / nx as f64, s[1] / ny as f64);
    let floor = dx.min(dy).powi(2);
    let mut widened = Vec::new();
    let (weights, comps) = marginal.into_parts();
    let mut out = Vec::with_capacity(comps.len());
    for g in comps {
        let c = g.covariance();
        let (a, b, d) = (c[0], c[1], c[3]);
        let min_eig = 0.5 * (a + d) - (0.25 * (a - d).powi(2) + b * b).sqrt();
        if g.is_singular() || !(min_eig >= floor) {
            widened.push([g.mean()[0], g.mean()[1]]);
            let cov = vec![a + dx * dx, b, b, d + dy * dy];
            out.push(Gaussian::new(g.mean().to_vec(), cov).context("widening a narrow component")?);
        } else {
            out.push(g);
        }
    }
    let m = Mixture::new(weights, out).context("widened position marginal")?;
    let mut points = Vec::with_capacity(2 * nx * ny);
    for &yj in &y {
        for &xi in &x {
            points.push(xi);
            points.push(yj);
        }
    }
    let values =
        m.log_pdf_many(&points).context("evaluating the position density")?.into_iter().map(f64::exp).collect();
    Ok(DensityGrid { extent, x, y, values, widened })
}
