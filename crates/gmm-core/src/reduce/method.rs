//! The reduction methods by name ([`Method`]) and the one entry point that runs any
//! of them ([`reduce_by`]).

use super::options::{ReduceOptions, Reduction, flatten};
use super::work::Work;
use super::{brute, cowa, gmphd, gmrc, greedy, min_ise, salmond, west, williams};
use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;

/// A mixture-reduction method. All but [`Method::Cowa`] and [`Method::GmPhd`] merge
/// the clusters of a partition of the input moment-preservingly, so the reduced
/// mixture keeps the input's total weight, mean and covariance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[non_exhaustive]
pub enum Method {
    /// Runnalls (2007): greedy on the KL-divergence bound `B(i, j)` ([`Reducer`](crate::Reducer)).
    #[default]
    Runnalls,
    /// West (1993): the lightest component merged with its nearest neighbour under
    /// `w_i w_j / (w_i + w_j) (mu_i - mu_j)^T S_i^-1 (mu_i - mu_j)`.
    West,
    /// Salmond (1990): greedy on `w_i w_j / (w_i + w_j) (mu_i - mu_j)^T P^-1 (mu_i - mu_j)`,
    /// `P` the mixture's total covariance.
    Salmond,
    /// Williams and Maybeck (2003): greedy on the ISE between the pair and its merge.
    Williams,
    /// Greedy on the exact increase of the ISE between the input and the reduced mixture.
    MinIse,
    /// Chen, Chang and Smith (2010), COWA: MIN-ISE's merges, each followed by the
    /// weights that minimise the ISE (non-negative, same total).
    Cowa,
    /// Schieferdecker and Huber (2009), GMRC: Runnalls' reduction, then k-means under
    /// the KL divergence.
    Gmrc,
    /// The partition into at most `max_components` clusters whose merge has the least
    /// ISE, by enumeration (at most [`BRUTE_FORCE_MAX`](crate::BRUTE_FORCE_MAX) components).
    BruteForce,
    /// Vo and Ma (2006): the GM-PHD filter's pruning and merging, then the cap, with the
    /// default thresholds of [`GmPhdOptions`](crate::GmPhdOptions) (see [`gm_phd_reduce`](crate::gm_phd_reduce)).
    #[cfg_attr(feature = "serde", serde(rename = "gmphd"))]
    GmPhd,
}

impl Method {
    /// Every method, in the order of [`Method::name`]'s documentation.
    pub const ALL: [Method; 9] = [
        Method::Runnalls,
        Method::West,
        Method::Salmond,
        Method::Williams,
        Method::MinIse,
        Method::Cowa,
        Method::Gmrc,
        Method::BruteForce,
        Method::GmPhd,
    ];

    /// The method's name: `runnalls`, `west`, `salmond`, `williams`, `min-ise`, `cowa`,
    /// `gmrc`, `brute-force` or `gmphd` (what [`Method::from_name`] reads).
    pub fn name(self) -> &'static str {
        match self {
            Method::Runnalls => "runnalls",
            Method::West => "west",
            Method::Salmond => "salmond",
            Method::Williams => "williams",
            Method::MinIse => "min-ise",
            Method::Cowa => "cowa",
            Method::Gmrc => "gmrc",
            Method::BruteForce => "brute-force",
            Method::GmPhd => "gmphd",
        }
    }

    /// The method of a name (see [`Method::name`]); an unknown name is an
    /// [`GmmError::InvalidArgument`] that lists the known ones.
    pub fn from_name(name: &str) -> Result<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name).ok_or_else(|| {
            let known: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
            GmmError::InvalidArgument(format!("unknown reduction method {name:?} (known: {})", known.join(", ")))
        })
    }

    /// Whether the method merges the clusters of a partition moment-preservingly (so
    /// the reduction keeps the total weight, mean and covariance).
    pub fn merges_partition(self) -> bool {
        !matches!(self, Method::Cowa | Method::GmPhd)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Method {
    type Err = GmmError;
    fn from_str(s: &str) -> Result<Method> {
        Method::from_name(s)
    }
}

/// Reduces weighted components (any positive total) to at most
/// `options.max_components` with `method`. `options.threshold` stops the greedy
/// methods (Runnalls, West, Salmond, Williams, MIN-ISE, COWA) early, once the cheapest
/// merge would cost more, in the method's own cost; the others reject it.
/// [`Method::Runnalls`] is exactly [`reduce()`](crate::reduce()).
pub fn reduce_by(
    method: Method,
    weights: &[f64],
    components: &[Gaussian],
    options: &ReduceOptions,
) -> Result<Reduction> {
    if options.threshold.is_some() && matches!(method, Method::Gmrc | Method::BruteForce | Method::GmPhd) {
        return Err(GmmError::InvalidArgument(format!("threshold: the {method} method takes no merge-cost threshold")));
    }
    let work = || -> Result<Work> {
        let (w, m, s) = flatten(weights, components, options)?;
        Ok(Work::new(components[0].dim(), w, m, s))
    };
    match method {
        Method::Runnalls => greedy::reduce(weights, components, options),
        Method::West => west::reduce(work()?, options),
        Method::Salmond => salmond::reduce(work()?, options),
        Method::Williams => williams::reduce(work()?, options),
        Method::MinIse => min_ise::reduce(work()?, options),
        Method::Cowa => cowa::reduce(work()?, options),
        Method::Gmrc => gmrc::reduce(weights, components, work()?, options),
        Method::BruteForce => brute::reduce(work()?, options),
        Method::GmPhd => {
            let r = gmphd::gm_phd_reduce(weights, components, &gmphd::GmPhdOptions::new(options.max_components))?;
            if r.weights.is_empty() {
                return Err(GmmError::InvalidArgument(
                    "gmphd: every weight is at most the truncation threshold (1e-5); nothing is left".into(),
                ));
            }
            Ok(r)
        }
    }
}

/// [`reduce_by`] on components stored flat, in place, as
/// [`Reducer::reduce_flat`](crate::Reducer::reduce_flat) (which [`Method::Runnalls`]
/// should use directly: it allocates nothing after its first use). The caller
/// guarantees valid input (finite, symmetric, semi-definite, weights `>= 0` with
/// positive total). The total weight is kept: the mass [`Method::GmPhd`] prunes is
/// given back by rescaling, since a caller with flat buffers holds a probability
/// mixture (a filter's intensity calls [`gm_phd_reduce`](crate::gm_phd_reduce)).
pub fn reduce_flat_by(
    method: Method,
    d: usize,
    weights: &mut Vec<f64>,
    means: &mut Vec<f64>,
    covs: &mut Vec<f64>,
    options: &ReduceOptions,
) -> Result<()> {
    let n = weights.len();
    if means.len() != n * d || covs.len() != n * d * d {
        return Err(GmmError::DimensionMismatch {
            what: "flat means and covariances (one of each per weight)".into(),
            expected: n * d * (d + 1),
            found: means.len() + covs.len(),
        });
    }
    let components: Vec<Gaussian> = (0..n)
        .map(|k| Gaussian::from_valid(means[k * d..(k + 1) * d].to_vec(), covs[k * d * d..(k + 1) * d * d].to_vec()))
        .collect();
    let total: f64 = weights.iter().sum();
    let r = reduce_by(method, weights, &components, options)?;
    let kept: f64 = r.weights.iter().sum();
    let scale = if method == Method::GmPhd { total / kept } else { 1.0 };
    weights.clear();
    weights.extend(r.weights.iter().map(|w| w * scale));
    means.clear();
    covs.clear();
    for g in &r.components {
        means.extend_from_slice(g.mean());
        covs.extend_from_slice(g.covariance());
    }
    Ok(())
}
