//! Hyper-parameters: [`GmmParams`] (as given) and [`ValidGmmParams`] (checked).

use crate::data::Dataset;
use crate::error::{EmError, Result};
use crate::fit::{FittedGmm, fit};
use gmm_core::Mixture;

/// Initialisations by default per component: `n_init` is `8 K` unless set (see
/// [`GmmParams`]).
pub const DEFAULT_STARTS_PER_COMPONENT: usize = 8;

/// The shape of the component covariances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum CovarianceType {
    /// A full symmetric positive-definite matrix per component.
    Full,
    /// A diagonal matrix per component (the fitted mixture stores it as a full matrix
    /// with zero off-diagonal entries).
    Diagonal,
    /// One variance per component, `s_k^2 I` (stored as a full matrix). Standardising
    /// then uses one scale for all columns (the root mean variance) so that a spherical
    /// covariance in the working coordinates is spherical in the data's too.
    Spherical,
    /// One full matrix shared by all components (stored once per component).
    Tied,
}

impl CovarianceType {
    /// scikit-learn's name: `full`, `diag`, `spherical` or `tied`.
    pub fn name(self) -> &'static str {
        match self {
            CovarianceType::Full => "full",
            CovarianceType::Diagonal => "diag",
            CovarianceType::Spherical => "spherical",
            CovarianceType::Tied => "tied",
        }
    }

    /// The type named `name` (scikit-learn's names; `diagonal` also accepted).
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "full" => CovarianceType::Full,
            "diag" | "diagonal" => CovarianceType::Diagonal,
            "spherical" => CovarianceType::Spherical,
            "tied" => CovarianceType::Tied,
            _ => return None,
        })
    }
}

/// How the initial parameters are found.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Init {
    /// The default: `n_init` starts of four kinds in turn, k-means++ seeds or Lloyd's
    /// k-means, each in the standardised coordinates (where a long axis such as time
    /// does not decide the clusters alone) and in the data's own (where the directions
    /// of large variance carry the clusters, as after a PCA); the clusters found give
    /// the starting parameters. Successive halving then spends the EM iterations: every
    /// start runs 5 iterations, the better half by log-likelihood twice as many, and so
    /// on until one is left, which runs to convergence. The likelihood compares starts
    /// from either metric fairly: EM itself does not depend on the coordinates (the
    /// relative `reg_covar` scales with each column). With `n_init(1)` this is one
    /// k-means++ start, as [`Init::KMeansPlusPlus`].
    Auto,
    /// Greedy k-means++ seeds, each sample assigned to its nearest seed, then the
    /// clusters' weights, means and covariances.
    KMeansPlusPlus,
    /// k-means++ seeds refined by Lloyd's algorithm (until no label changes, at most 100
    /// iterations), then the clusters' parameters. With [`Scaling::None`] this is
    /// scikit-learn's default (`init_params="kmeans"`).
    KMeans,
    /// `K` distinct samples drawn uniformly as seeds, then as for k-means++.
    RandomFromData,
    /// Start from these parameters (a warm start); `n_init` is then ignored since every
    /// restart would be identical.
    Params(Mixture),
}

/// The coordinates EM works in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Scaling {
    /// Each column centred and divided by its standard deviation (a constant column is
    /// only centred). The default: it keeps a column with a large spread (time, say)
    /// from deciding the initial clusters alone, the "scale trap". The returned
    /// parameters and log-likelihoods are always in the original coordinates.
    Standardise,
    /// The data as given (scikit-learn's behaviour; use it for parity).
    None,
}

/// The regularisation added to every covariance diagonal at every M-step.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum RegCovar {
    /// `r x var_j` on diagonal entry `j`, `var_j` the variance of column `j` of the whole
    /// data set: the same relative regularisation whatever the units. For a constant
    /// column (variance 0) `r` itself is used, in the column's units. The default is
    /// `Relative(1e-6)`, which on standardised data is scikit-learn's `1e-6`.
    Relative(f64),
    /// `x` on every diagonal entry, in the data's units (scikit-learn's `reg_covar`).
    Absolute(f64),
}

/// The default convergence tolerance (see [`GmmParams`] for why it is below scikit-learn's).
pub const DEFAULT_TOL: f64 = 1e-4;
/// The default iteration cap per initialisation.
pub const DEFAULT_MAX_ITER: usize = 300;

/// EM settings as given, before checking. Defaults: full covariances, `tol = 1e-4`,
/// `max_iter = 300`, `n_init = 8 K`, [`Init::Auto`], `RegCovar::Relative(1e-6)`,
/// [`Scaling::Standardise`], seed 0.
///
/// Why `8 K` starts of four kinds: standardising removes the scale trap, but data made
/// of regimes that recur over time (hover, evade, hover, ...) still has several local
/// optima, and more components have more. On the training fixture one k-means++ start
/// reaches the best optimum about half the time; on the digits data (PCA to 10 or 20
/// dimensions, `K` = 5 to 15) the best optimum needed starts in the data's own
/// coordinates and `8 K` of them to reach scikit-learn's best of 20. Successive halving
/// keeps the cost near that of a few full runs. See `docs/decisions.md`;
/// `n_init(1)` is the fast choice for large, simple data.
///
/// Why `tol = 1e-4` (scikit-learn: `1e-3`): EM crosses plateaus where the mean
/// log-likelihood gains less than `1e-3` an iteration before it climbs again. On the
/// training fixture every start stopped at 1.983 nats/sample with `1e-3` and reached
/// the good optimum, 2.214, with `1e-4` (49 iterations instead of 34).
///
/// ```
/// use gmm_em::{GmmParams, Init};
/// let params = GmmParams::new(3).n_init(4).init(Init::KMeans).seed(7);
/// assert!(params.check().is_ok());
/// assert!(matches!(GmmParams::new(0).check(), Err(gmm_em::EmError::ZeroComponents)));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct GmmParams {
    pub(crate) n_components: usize,
    pub(crate) covariance_type: CovarianceType,
    pub(crate) tol: f64,
    pub(crate) max_iter: usize,
    pub(crate) n_init: Option<usize>,
    pub(crate) init: Init,
    pub(crate) reg_covar: RegCovar,
    pub(crate) scaling: Scaling,
    pub(crate) seed: u64,
}

impl GmmParams {
    /// The defaults for `n_components` components.
    pub fn new(n_components: usize) -> Self {
        GmmParams {
            n_components,
            covariance_type: CovarianceType::Full,
            tol: DEFAULT_TOL,
            max_iter: DEFAULT_MAX_ITER,
            n_init: None,
            init: Init::Auto,
            reg_covar: RegCovar::Relative(1e-6),
            scaling: Scaling::Standardise,
            seed: 0,
        }
    }

    /// scikit-learn's `GaussianMixture` conventions: no standardisation, absolute
    /// `reg_covar = 1e-6`, one k-means initialisation. From the same initial parameters
    /// ([`Init::Params`]) this gives scikit-learn's iterates to rounding.
    pub fn sklearn_like(n_components: usize) -> Self {
        GmmParams::new(n_components)
            .tol(1e-3)
            .max_iter(100)
            .scaling(Scaling::None)
            .reg_covar(RegCovar::Absolute(1e-6))
            .init(Init::KMeans)
            .n_init(1)
    }

    /// Number of components `K`.
    pub fn n_components(mut self, k: usize) -> Self {
        self.n_components = k;
        self
    }

    /// The shape of the covariances (full, diagonal, spherical or tied).
    pub fn covariance_type(mut self, t: CovarianceType) -> Self {
        self.covariance_type = t;
        self
    }

    /// Stop when the mean log-likelihood per sample changes by less than `tol`
    /// between iterations.
    pub fn tol(mut self, tol: f64) -> Self {
        self.tol = tol;
        self
    }

    /// At most this many EM iterations per initialisation.
    pub fn max_iter(mut self, n: usize) -> Self {
        self.max_iter = n;
        self
    }

    /// Number of initialisations (default `8 K`); the fit with the best final
    /// log-likelihood is kept.
    pub fn n_init(mut self, n: usize) -> Self {
        self.n_init = Some(n);
        self
    }

    /// The number of initialisations for `k` components: as set, else `8 k`.
    pub fn n_init_for(&self, k: usize) -> usize {
        self.n_init.unwrap_or(DEFAULT_STARTS_PER_COMPONENT * k)
    }

    /// The initialisation method.
    pub fn init(mut self, init: Init) -> Self {
        self.init = init;
        self
    }

    /// The covariance regularisation.
    pub fn reg_covar(mut self, reg: RegCovar) -> Self {
        self.reg_covar = reg;
        self
    }

    /// Standardise internally, or not.
    pub fn scaling(mut self, scaling: Scaling) -> Self {
        self.scaling = scaling;
        self
    }

    /// Seed of the random generator (ChaCha8) used by the initialisations.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Checks the settings that do not depend on the data.
    pub fn check(&self) -> Result<ValidGmmParams> {
        if self.n_components == 0 {
            return Err(EmError::ZeroComponents);
        }
        if !(self.tol >= 0.0) || !self.tol.is_finite() {
            return Err(EmError::InvalidParam(format!("tol must be finite and >= 0, got {}", self.tol)));
        }
        if self.max_iter == 0 {
            return Err(EmError::InvalidParam("max_iter must be at least 1".into()));
        }
        if self.n_init == Some(0) {
            return Err(EmError::InvalidParam("n_init must be at least 1".into()));
        }
        let (RegCovar::Relative(r) | RegCovar::Absolute(r)) = self.reg_covar;
        if !(r >= 0.0) || !r.is_finite() {
            return Err(EmError::InvalidParam(format!("reg_covar must be finite and >= 0, got {r}")));
        }
        if let Init::Params(m) = &self.init
            && m.len() != self.n_components
        {
            return Err(EmError::InvalidInit(format!(
                "{} initial components given, {} asked for",
                m.len(),
                self.n_components
            )));
        }
        Ok(ValidGmmParams(self.clone()))
    }

    /// Checks the settings and fits `data`.
    pub fn fit(&self, data: &Dataset) -> Result<FittedGmm> {
        self.check()?.fit(data)
    }
}

/// Checked settings, ready to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidGmmParams(GmmParams);

impl ValidGmmParams {
    /// The settings.
    pub fn params(&self) -> &GmmParams {
        &self.0
    }

    /// Fits `data` by EM (see the crate documentation).
    ///
    /// Errors: fewer samples or distinct rows than components, a constant column with
    /// full or tied covariances, initial parameters that do not match the data, a
    /// covariance that regularisation cannot make positive definite.
    pub fn fit(&self, data: &Dataset) -> Result<FittedGmm> {
        fit(self, data)
    }
}
