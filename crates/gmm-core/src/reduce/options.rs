//! What a reduction takes and returns, whatever the method.

use crate::error::{GmmError, Result};
use crate::gaussian::Gaussian;
use crate::mixture::{Mixture, check_components};

/// Options of a reduction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReduceOptions {
    /// Reduce to at most this many components (at least 1).
    pub max_components: usize,
    /// Optional early stop: merging ends as soon as the cheapest merge would cost more
    /// than this, even if more than `max_components` components remain.
    pub threshold: Option<f64>,
}

impl ReduceOptions {
    /// Reduce to `max_components`, no threshold.
    pub fn new(max_components: usize) -> Self {
        ReduceOptions { max_components, threshold: None }
    }

    /// Also stop as soon as the cheapest merge would cost more than `threshold`
    /// (the result may then keep more than `max_components` components).
    pub fn with_threshold(mut self, threshold: f64) -> Self {
        self.threshold = Some(threshold);
        self
    }

    pub(super) fn validate(&self) -> Result<()> {
        if self.max_components == 0 {
            return Err(GmmError::InvalidArgument("max_components must be at least 1".into()));
        }
        if let Some(t) = self.threshold
            && t.is_nan()
        {
            return Err(GmmError::InvalidArgument("threshold is NaN".into()));
        }
        Ok(())
    }
}

/// One merge of a reduction: labels `i < j` merged into `i` at `cost`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Merge {
    /// The surviving label.
    pub i: usize,
    /// The label merged away.
    pub j: usize,
    /// The method's cost of this merge: Runnalls' `B(i, j)` (as evaluated, see
    /// [`Reducer`](crate::Reducer)), or the cost of the [`Method`](crate::Method) used.
    pub cost: f64,
}

/// The result of a reduction.
#[derive(Debug, Clone, PartialEq)]
pub struct Reduction {
    /// Weights of the survivors (same total as the input, but for
    /// [`gm_phd_reduce`](crate::gm_phd_reduce), which drops the pruned and capped mass).
    pub weights: Vec<f64>,
    /// The survivors, in ascending label order.
    pub components: Vec<Gaussian>,
    /// The label (input position) of each survivor.
    pub labels: Vec<usize>,
    /// The merges in the order made.
    pub merges: Vec<Merge>,
}

impl Reduction {
    /// The survivors as a mixture (weights are kept as they are: an input mixture's
    /// weights summed to 1 and merging preserves the total). Not for a
    /// [`gm_phd_reduce`](crate::gm_phd_reduce) result, whose total may be less: rescale
    /// it with [`Mixture::normalised`].
    pub fn into_mixture(self) -> Mixture {
        Mixture::from_valid(self.weights, self.components)
    }
}

/// Validated weighted components in the reducers' flat form: weights, means, covariances.
pub(super) type Flat = (Vec<f64>, Vec<f64>, Vec<f64>);

/// Checks `weights` and `components` (and `options`) and copies them into flat form.
pub(super) fn flatten(weights: &[f64], components: &[Gaussian], options: &ReduceOptions) -> Result<Flat> {
    check_components(weights, components)?;
    options.validate()?;
    let means = components.iter().flat_map(|g| g.mean().iter().copied()).collect();
    let covs = components.iter().flat_map(|g| g.covariance().iter().copied()).collect();
    Ok((weights.to_vec(), means, covs))
}
