"""hilcps: Gaussian mixtures, EM, Gaussian mixture regression, Runnalls' mixture reduction
and human-in-the-loop state prediction, from the hilcps Rust crates.

numpy float64 arrays in and out (C-contiguous float64 input is read in place; anything
else is converted once); the GIL is released during long computations; invalid input
raises ValueError with the Rust crates' messages.

- Mixture: densities, sampling, marginals, Runnalls' reduction (reduce), box
  probabilities, ISE/NISE, JSON in and out (the Rust crates' and the CLI's format).
- GaussianMixture: scikit-learn's GaussianMixture API on gmm-em's EM
  (from_sklearn/to_sklearn convert both ways).
- condition / Conditioner / Conditionals: Gaussian mixture regression batched over
  values; GMM: the gmr library's GMM interface (condition, predict).
- Scenario, Model, predict, simulate: the paper's prediction (hilcps predict) and
  Monte-Carlo (hilcps simulate).
- OnlinePredictor: the online loop (hilcps watch): update(t, state, covariance, input)
  conditions the operator's latent state on the input just applied and predicts the
  collision risk over the horizon.

Each has a docstring: help(hilcps.Mixture), help(hilcps.predict), ...
"""

from ._native import (
    Conditionals,
    Conditioner,
    Mixture,
    Model,
    OnlinePredictor,
    Samples,
    Scenario,
    Step,
    __version__,
    condition,
    ise,
    nise,
    predict,
    simulate,
)
from ._gaussian_mixture import ConvergenceWarning, GaussianMixture, NotFittedError
from ._gmr import GMM

__all__ = [
    "Conditionals",
    "Conditioner",
    "ConvergenceWarning",
    "GMM",
    "GaussianMixture",
    "Mixture",
    "Model",
    "NotFittedError",
    "OnlinePredictor",
    "Samples",
    "Scenario",
    "Step",
    "__version__",
    "condition",
    "ise",
    "nise",
    "predict",
    "simulate",
]
