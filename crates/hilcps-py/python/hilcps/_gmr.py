"""``hilcps.GMM``: the ``gmr`` library's ``GMM`` shapes on the crate ``gmr``'s conditioner."""

import numpy as np

from . import _native
from ._gaussian_mixture import GaussianMixture, _seed


class GMM:
    """A Gaussian mixture with the gmr library's ``GMM`` interface (gmr 2.0).

    GMM(n_components, priors=None, means=None, covariances=None, verbose=0,
        random_state=None)

    priors (K,), means (K, d), covariances (K, d, d): the mixture (priors must sum to 1).
    condition(indices, x) returns the conditional GMM at one value, predict(indices, X)
    the conditional means at many values in one batched call (hilcps.Conditioner).
    from_samples fits by hilcps's EM (gmm-em with k-means++ seeds on standardised data,
    not gmr's own EM); to_probability_density, to_responsibilities and sample are as in
    gmr. verbose is accepted and ignored. gmr's MVN-based methods (to_mvn, extract_mvn,
    to_ellipses, confidence regions) are not provided.
    """

    def __init__(self, n_components, priors=None, means=None, covariances=None, verbose=0, random_state=None):
        self.n_components = n_components
        self.priors = None if priors is None else np.asarray(priors, dtype=np.float64)
        self.means = None if means is None else np.asarray(means, dtype=np.float64)
        self.covariances = None if covariances is None else np.asarray(covariances, dtype=np.float64)
        self.verbose = verbose
        # As gmr: an int seeds one generator that successive draws advance.
        if isinstance(random_state, (int, np.integer)) and not isinstance(random_state, bool):
            random_state = np.random.RandomState(int(random_state))
        self.random_state = random_state
        self._cache = None

    def _mixture(self):
        if self.priors is None or self.means is None or self.covariances is None:
            raise ValueError("priors, means and covariances must be initialized (or call from_samples)")
        key = (id(self.priors), id(self.means), id(self.covariances))
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, _native.Mixture(self.priors, self.means, self.covariances))
        return self._cache[1]

    @classmethod
    def from_mixture(cls, mixture, random_state=None):
        """A GMM holding a hilcps.Mixture's parameters."""
        return cls(mixture.n_components, mixture.weights, mixture.means, mixture.covariances,
                   random_state=random_state)

    def to_mixture(self):
        """The parameters as a hilcps.Mixture."""
        return self._mixture()

    def from_samples(self, X, R_diff=1e-4, n_iter=100, init_params="k-means++", oracle_approximating_shrinkage=False):
        """Fits priors, means and covariances to X (n_samples, n_features) by EM.

        R_diff is the tolerance on the mean log-likelihood per sample (gmr's is on the
        responsibilities), n_iter the iteration cap. init_params: "k-means++" (default)
        or "random" (k-means++ seeds either way: gmr's random responsibilities have no
        equivalent). oracle_approximating_shrinkage is not supported. Returns self.
        """
        if oracle_approximating_shrinkage:
            raise ValueError("oracle_approximating_shrinkage is not supported by hilcps")
        if init_params not in ("k-means++", "random"):
            raise ValueError(f"init_params must be 'k-means++' or 'random', got {init_params!r}")
        gm = GaussianMixture(self.n_components, tol=R_diff, max_iter=n_iter, init_params="k-means++",
                             random_state=_seed(self.random_state), standardize=True).fit(X)
        self.priors, self.means, self.covariances = gm.weights_, gm.means_, gm.covariances_
        return self

    def condition(self, indices, x):
        """The conditional distribution p(Y | X=x) over the other dimensions, as a GMM.

        indices (p,): the conditioning dimensions; x (p,): one value.
        """
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 1 or x.shape[0] != len(indices):
            raise ValueError(f"x must have shape ({len(indices)},), found {x.shape}")
        c = _native.condition(self._mixture(), list(indices), x)
        return GMM(self.n_components, c.weights[0], c.means[0], c.covariances, random_state=self.random_state)

    def predict(self, indices, X):
        """The means of the conditionals p(Y | X=x) for each row x of X: (n_samples, q)."""
        X = np.asarray(X, dtype=np.float64)
        p = len(indices)
        if X.ndim == 1 and p == 1:
            X = X[:, np.newaxis]
        if X.ndim != 2 or X.shape[1] != p:
            raise ValueError(f"X must have shape (n_samples, {p}), found {X.shape}")
        return _native.Conditioner(self._mixture(), list(indices)).condition(X).mean

    def to_probability_density(self, X):
        """The density at each row of X, (n_samples,)."""
        return np.atleast_1d(self._mixture().pdf(np.atleast_2d(np.asarray(X, dtype=np.float64))))

    def to_responsibilities(self, X):
        """The posterior probability of each component at each row of X, (n_samples, K)."""
        return self._mixture().responsibilities(np.atleast_2d(np.asarray(X, dtype=np.float64)))

    def sample(self, n_samples):
        """n_samples draws, (n_samples, d)."""
        return self._mixture().sample(int(n_samples), _seed(self.random_state))
