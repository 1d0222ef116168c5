//! How much less conservative the prediction is than a reachable set: highest-density
//! regions (HDR) of the predicted position, the convex hull of Monte-Carlo positions,
//! and masses in regions.
//!
//! HDR thresholds use Hyndman's (1996) sampling-quantile method: for mass level `a`,
//! the density threshold `f_a` is the `(1 - a)` quantile of the density evaluated at
//! draws from the distribution itself, so `{x : f(x) >= f_a}` holds mass `a`. HDR areas
//! are counted on a grid.

use crate::error::PredictError;
use gmm_core::Mixture;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The paper's HDR mass levels.
pub const HDR_LEVELS: [f64; 4] = [0.5, 0.9, 0.95, 0.99];

/// Log-density thresholds of the HDRs at `levels` (each in `(0, 1)`), from `draws`
/// samples of `density` with a fixed `seed` (Hyndman's method; in log space, so tails
/// never underflow). Errors if a component is singular (no density).
pub fn hdr_log_thresholds(
    density: &Mixture,
    levels: &[f64],
    draws: usize,
    seed: u64,
) -> Result<Vec<f64>, PredictError> {
    if draws == 0 {
        return Err(PredictError::Config("HDR thresholds need at least one draw".into()));
    }
    if let Some(l) = levels.iter().find(|l| !(**l > 0.0 && **l < 1.0)) {
        return Err(PredictError::Config(format!("HDR level {l} is not in (0, 1)")));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let points = density.sample_n(&mut rng, draws);
    let mut logs = density.log_pdf_many(&points)?;
    logs.sort_by(f64::total_cmp);
    Ok(levels
        .iter()
        .map(|a| {
            // The (1 - a) quantile: a fraction a of the draws lies at or above it.
            let idx = (((1.0 - a) * draws as f64).floor() as usize).min(draws - 1);
            logs[idx]
        })
        .collect())
}

/// A mixture's log-density at the cell centres of a regular grid over a rectangle: the
/// one grid the HDR areas are counted on and the figures are drawn from.
///
/// **Components without a density.** A component whose 2-D covariance is singular (a
/// point mass, such as a start state known exactly, or a line) has no density, and one
/// narrower than a grid cell would fall between the grid points. Such a component
/// (smallest covariance eigenvalue below the squared smaller cell side) is widened by
/// adding `diag(dx^2, dy^2)` to its covariance, so it shows as a blob of about one cell
/// carrying its weight; its mean is listed in [`DensityGrid::widened`]. Other
/// components are evaluated exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct DensityGrid {
    /// `[x_min, x_max]` of the rectangle.
    pub x: [f64; 2],
    /// `[y_min, y_max]` of the rectangle.
    pub y: [f64; 2],
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Log-density at each cell centre, row-major by y then x.
    pub log_density: Vec<f64>,
    /// Means of the components that were widened (see above).
    pub widened: Vec<[f64; 2]>,
}

impl DensityGrid {
    /// The 2-D `density` on `nx x ny` cells (each at least 2) over its mean +- `span`
    /// standard deviations in each axis.
    pub fn around(density: &Mixture, nx: usize, ny: usize, span: f64) -> Result<Self, PredictError> {
        if density.dim() != 2 {
            return Err(PredictError::Shape(format!("a density grid needs a 2-D mixture, got {}-D", density.dim())));
        }
        let (m, c) = (density.mean(), density.covariance());
        let (sx, sy) = (c[0].sqrt(), c[3].sqrt());
        Self::over(density, [m[0] - span * sx, m[0] + span * sx], [m[1] - span * sy, m[1] + span * sy], nx, ny)
    }

    /// The marginal of `mixture` over `dims` (two of its coordinates, e.g. a scenario's
    /// `position_dims`) on the grid.
    pub fn of_marginal(
        mixture: &Mixture,
        dims: [usize; 2],
        x: [f64; 2],
        y: [f64; 2],
        nx: usize,
        ny: usize,
    ) -> Result<Self, PredictError> {
        Self::over(&mixture.marginal(&dims)?, x, y, nx, ny)
    }

    /// The 2-D `density` on `nx x ny` cells (each at least 2) over the rectangle.
    pub fn over(density: &Mixture, x: [f64; 2], y: [f64; 2], nx: usize, ny: usize) -> Result<Self, PredictError> {
        if density.dim() != 2 {
            return Err(PredictError::Shape(format!("a density grid needs a 2-D mixture, got {}-D", density.dim())));
        }
        let mut grid = Self::from_fn(x, y, nx, ny, |_, _| 0.0)?;
        let [dx, dy] = grid.cell();
        let floor = dx.min(dy).powi(2);
        let (weights, comps) = density.clone().into_parts();
        let mut out = Vec::with_capacity(comps.len());
        for g in comps {
            let c = g.covariance();
            let (a, b, d) = (c[0], c[1], c[3]);
            let min_eig = 0.5 * (a + d) - (0.25 * (a - d).powi(2) + b * b).sqrt();
            if g.is_singular() || !(min_eig >= floor) {
                grid.widened.push([g.mean()[0], g.mean()[1]]);
                out.push(gmm_core::Gaussian::new(g.mean().to_vec(), vec![a + dx * dx, b, b, d + dy * dy])?);
            } else {
                out.push(g);
            }
        }
        let m = Mixture::new(weights, out)?;
        let mut points = Vec::with_capacity(2 * nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                points.push(grid.centre_x(i));
                points.push(grid.centre_y(j));
            }
        }
        grid.log_density = m.log_pdf_many(&points)?;
        Ok(grid)
    }

    /// A grid of any function's values (the log-density, for a density) at the cell
    /// centres.
    pub fn from_fn(
        x: [f64; 2],
        y: [f64; 2],
        nx: usize,
        ny: usize,
        mut f: impl FnMut(f64, f64) -> f64,
    ) -> Result<Self, PredictError> {
        if nx < 2
            || ny < 2
            || !(x[1] > x[0])
            || !(y[1] > y[0])
            || !(x[1] - x[0]).is_finite()
            || !(y[1] - y[0]).is_finite()
        {
            return Err(PredictError::Config(format!(
                "a density grid needs a finite rectangle and at least 2 x 2 cells: x {x:?}, y {y:?}, {nx} x {ny} cells"
            )));
        }
        let mut grid = DensityGrid { x, y, nx, ny, log_density: Vec::with_capacity(nx * ny), widened: Vec::new() };
        for j in 0..ny {
            for i in 0..nx {
                let v = f(grid.centre_x(i), grid.centre_y(j));
                grid.log_density.push(v);
            }
        }
        Ok(grid)
    }

    /// The width and height of a cell.
    pub fn cell(&self) -> [f64; 2] {
        [(self.x[1] - self.x[0]) / self.nx as f64, (self.y[1] - self.y[0]) / self.ny as f64]
    }

    /// Area of one cell.
    pub fn cell_area(&self) -> f64 {
        let [dx, dy] = self.cell();
        dx * dy
    }

    /// The x of column `i`'s centres.
    pub fn centre_x(&self, i: usize) -> f64 {
        self.x[0] + (i as f64 + 0.5) * self.cell()[0]
    }

    /// The y of row `j`'s centres.
    pub fn centre_y(&self, j: usize) -> f64 {
        self.y[0] + (j as f64 + 0.5) * self.cell()[1]
    }

    /// The log-density at column `i`, row `j`.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.log_density[j * self.nx + i]
    }

    /// The density at column `i`, row `j`.
    pub fn density(&self, i: usize, j: usize) -> f64 {
        self.at(i, j).exp()
    }

    /// The largest density on the grid (0 when there is none).
    pub fn max_density(&self) -> f64 {
        self.log_density.iter().copied().filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, f64::max).exp()
    }

    /// The grid's Riemann sum: the mass inside the rectangle.
    pub fn mass(&self) -> f64 {
        self.log_density.iter().map(|v| v.exp()).filter(|v| v.is_finite()).sum::<f64>() * self.cell_area()
    }

    /// Area of `{x : ln f(x) >= log_threshold}` counted on the grid.
    pub fn area_above(&self, log_threshold: f64) -> f64 {
        self.log_density.iter().filter(|&&v| v >= log_threshold).count() as f64 * self.cell_area()
    }
}

/// A density's highest-density regions on one grid: the levels, their log-density
/// thresholds (Hyndman) and the grid the areas and contours come from.
#[derive(Debug, Clone, PartialEq)]
pub struct HdrRegions {
    /// The mass levels, each in `(0, 1)`.
    pub levels: Vec<f64>,
    /// `ln f_a` for each level.
    pub log_thresholds: Vec<f64>,
    /// The grid.
    pub grid: DensityGrid,
}

impl HdrRegions {
    /// The HDRs of the marginal of `mixture` over `dims`: thresholds from `draws`
    /// samples (`seed`), the grid over the rectangle.
    pub fn of_marginal(
        mixture: &Mixture,
        dims: [usize; 2],
        levels: &[f64],
        draws: usize,
        seed: u64,
        window: ([f64; 2], [f64; 2], usize, usize),
    ) -> Result<Self, PredictError> {
        let marginal = mixture.marginal(&dims)?;
        let log_thresholds = hdr_log_thresholds(&marginal, levels, draws, seed)?;
        let (x, y, nx, ny) = window;
        let grid = DensityGrid::over(&marginal, x, y, nx, ny)?;
        Ok(HdrRegions { levels: levels.to_vec(), log_thresholds, grid })
    }

    /// The area of the HDR of level `levels[i]` on the grid.
    pub fn area(&self, i: usize) -> f64 {
        self.grid.area_above(self.log_thresholds[i])
    }
}

/// Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise, without
/// repeating the first vertex; collinear points are dropped.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.iter().copied().filter(|q| q[0].is_finite() && q[1].is_finite()).collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop(); // the last point starts the other chain
    }
    hull
}

/// Area of a simple polygon (shoelace formula), vertices in order.
pub fn polygon_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return 0.0;
    }
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    0.5 * twice.abs()
}

/// The positions `(x[dims[0]], x[dims[1]])` of states stored `samples x n`.
pub fn positions(states: &[f64], n: usize, dims: [usize; 2]) -> Vec<[f64; 2]> {
    states.chunks_exact(n).map(|x| [x[dims[0]], x[dims[1]]]).collect()
}

/// Fraction of states (`samples x n`) inside `region`.
pub fn fraction_inside(states: &[f64], n: usize, region: &gmm_core::BoxRegion) -> f64 {
    let total = states.len() / n;
    if total == 0 {
        return 0.0;
    }
    states.chunks_exact(n).filter(|x| region.contains(x)).count() as f64 / total as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use gmm_core::Gaussian;

    #[test]
    fn hull_of_a_square_with_inner_points() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5], [0.2, 0.8], [0.5, 0.0]];
        let hull = convex_hull(&pts);
        assert_eq!(hull.len(), 4);
        assert!((polygon_area(&hull) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn gaussian_hdr_matches_the_closed_form() {
        // For N(0, I) in 2-D the a-HDR is the disc of radius sqrt(-2 ln(1 - a)):
        // area -2 pi ln(1 - a).
        let g = Mixture::single(Gaussian::new(vec![1.0, -2.0], vec![1.0, 0.0, 0.0, 1.0]).unwrap());
        let thresholds = hdr_log_thresholds(&g, &HDR_LEVELS, 200_000, 1).unwrap();
        let grid = DensityGrid::around(&g, 512, 512, 6.0).unwrap();
        for (a, t) in HDR_LEVELS.iter().zip(&thresholds) {
            let want = -2.0 * std::f64::consts::PI * (1.0 - a).ln();
            let got = grid.area_above(*t);
            assert!((got / want - 1.0).abs() < 0.02, "level {a}: {got} vs {want}");
        }
    }
}
