"""``hilcps.GaussianMixture``: scikit-learn's ``GaussianMixture`` API on gmm-em's EM.

A plain Python class (no scikit-learn import is needed to use it) that keeps its
constructor arguments exactly as given, as scikit-learn's estimator contract asks, so that
``sklearn.base.clone``, ``GridSearchCV`` and pipelines work with it.
"""

import math
import secrets
import warnings

import numpy as np

from . import _native

_DEFAULTS = {
    "n_components": 1,
    "covariance_type": "full",
    "tol": 1e-3,
    "reg_covar": 1e-6,
    "max_iter": 100,
    "n_init": 1,
    "init_params": "kmeans",
    "weights_init": None,
    "means_init": None,
    "precisions_init": None,
    "random_state": None,
    "standardize": False,
}

try:  # scikit-learn's own classes when it is installed, so that its tools recognise them
    from sklearn.exceptions import ConvergenceWarning, NotFittedError
except ImportError:  # pragma: no cover - exercised only without scikit-learn

    class ConvergenceWarning(UserWarning):
        """EM stopped at max_iter before its log-likelihood changed by less than tol."""

    class NotFittedError(ValueError, AttributeError):
        """The estimator is used before fit."""


def _seed(random_state):
    """A 64-bit seed for gmm-em's ChaCha8 generator from scikit-learn's random_state."""
    if random_state is None:
        return secrets.randbits(64)
    if isinstance(random_state, (bool, np.bool_)):
        raise ValueError(f"random_state must be None, an int or a numpy generator, got {random_state!r}")
    if isinstance(random_state, (int, np.integer)):
        if not 0 <= int(random_state) < 2**64:
            raise ValueError(f"random_state must be in [0, 2**64), got {random_state}")
        return int(random_state)
    if isinstance(random_state, np.random.RandomState):
        return int(random_state.randint(0, 2**63 - 1, dtype=np.int64))
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**63 - 1))
    raise ValueError(f"random_state must be None, an int or a numpy generator, got {random_state!r}")


def _data(X, n_features=None):
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must be a 2-D array (n_samples, n_features), found shape {X.shape}")
    if n_features is not None and X.shape[1] != n_features:
        raise ValueError(f"X has {X.shape[1]} features, but the model was fitted with {n_features}")
    return X


class GaussianMixture:
    """A Gaussian mixture fitted by EM (gmm-em), with scikit-learn's ``GaussianMixture`` API.

    Parameters (scikit-learn's names and defaults)
    ----------------------------------------------
    n_components : int, default 1
    covariance_type : {"full", "diag", "spherical", "tied"}, default "full"
        scikit-learn's four types; covariances_ and the precisions have its shapes.
    tol : float, default 1e-3
        Stop when the mean log-likelihood per sample changes by less than tol.
    reg_covar : float, default 1e-6
        Added to every covariance diagonal at every M-step (absolute, as scikit-learn;
        relative to each column's variance with standardize=True).
    max_iter : int, default 100
    n_init : int, default 1
        Initialisations; the one with the best final log-likelihood of its returned
        parameters is kept (scikit-learn keeps the best lower bound, that of the
        parameters before the last M-step; the two agree unless runs tie closely).
    init_params : {"kmeans", "k-means++", "random_from_data"}, default "kmeans"
        gmm-em's seeds (k-means++ seeds, refined by Lloyd's algorithm for "kmeans"). The
        algorithm is scikit-learn's, the random draws are not: a fit from the same
        random_state is reproducible bit for bit but differs from scikit-learn's. "random"
        (random responsibilities) has no equivalent and raises ValueError.
    weights_init, means_init, precisions_init : arrays, default None
        Initial parameters (precisions: inverse covariances, (K, d, d) for "full", (K, d)
        for "diag", (K,) for "spherical", (d, d) for "tied"). gmm-em starts from a whole mixture: give all three or none. From
        the same initial parameters the iterates are scikit-learn's to rounding.
    random_state : None, int, numpy RandomState or Generator, default None
        The seed of gmm-em's ChaCha8 generator. None draws a fresh seed from the
        operating system at every fit (as scikit-learn's global state gives a new one).
    standardize : bool, default False
        hilcps only: fit in standardised coordinates with reg_covar relative to each
        column's variance (gmm-em's default, which avoids the scale trap of data whose
        columns have very different spreads). Parameters are returned in the data's units.

    Not supported: warm_start, verbose, verbose_interval.

    Attributes after fit
    --------------------
    weights_ (K,), means_ (K, d), covariances_ (scikit-learn's shapes: (K, d, d) full,
    (K, d) diag, (K,) spherical, (d, d) tied),
    precisions_, precisions_cholesky_, converged_, n_iter_, lower_bound_ (the mean
    log-likelihood entering the last M-step), lower_bounds_, n_features_in_, and
    mixture_ (the fit as a hilcps.Mixture).
    """

    def __init__(
        self,
        n_components=1,
        *,
        covariance_type="full",
        tol=1e-3,
        reg_covar=1e-6,
        max_iter=100,
        n_init=1,
        init_params="kmeans",
        weights_init=None,
        means_init=None,
        precisions_init=None,
        random_state=None,
        standardize=False,
    ):
        self.n_components = n_components
        self.covariance_type = covariance_type
        self.tol = tol
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.n_init = n_init
        self.init_params = init_params
        self.weights_init = weights_init
        self.means_init = means_init
        self.precisions_init = precisions_init
        self.random_state = random_state
        self.standardize = standardize

    # -- scikit-learn's estimator contract ------------------------------------------------

    def get_params(self, deep=True):
        """The constructor's parameters, as given (deep has no effect: nothing is nested)."""
        return {name: getattr(self, name) for name in _DEFAULTS}

    def set_params(self, **params):
        """Sets constructor parameters; an unknown name raises ValueError. Returns self."""
        for name, value in params.items():
            if name not in _DEFAULTS:
                raise ValueError(
                    f"invalid parameter {name!r} for GaussianMixture; valid parameters: {', '.join(_DEFAULTS)}"
                )
            setattr(self, name, value)
        return self

    def __sklearn_tags__(self):
        from sklearn.utils import Tags, TargetTags

        return Tags(
            estimator_type="density_estimator",
            target_tags=TargetTags(required=False),
            transformer_tags=None,
            regressor_tags=None,
            classifier_tags=None,
        )

    def __repr__(self):
        changed = []
        for name, default in _DEFAULTS.items():
            value = getattr(self, name)
            if value is default or (isinstance(value, (int, float, str, bool)) and value == default):
                continue
            changed.append(f"{name}={value!r}")
        return f"GaussianMixture({', '.join(changed)})"

    # -- fitting ---------------------------------------------------------------------------

    def _init_mixture(self, n_features):
        given = [v is not None for v in (self.weights_init, self.means_init, self.precisions_init)]
        if not any(given):
            return None
        if not all(given):
            raise ValueError(
                "gmm-em starts from a whole mixture: give weights_init, means_init and precisions_init "
                "together (or none of them)"
            )
        weights = np.asarray(self.weights_init, dtype=np.float64)
        means = np.asarray(self.means_init, dtype=np.float64)
        precisions = np.asarray(self.precisions_init, dtype=np.float64)
        k = self.n_components
        if weights.shape != (k,) or means.shape != (k, n_features):
            raise ValueError(
                f"weights_init must have shape ({k},) and means_init ({k}, {n_features}), "
                f"found {weights.shape} and {means.shape}"
            )
        if self.covariance_type == "full" and precisions.shape == (k, n_features, n_features):
            covariances = np.linalg.inv(precisions)
            covariances = 0.5 * (covariances + np.transpose(covariances, (0, 2, 1)))
        elif self.covariance_type == "diag" and precisions.shape == (k, n_features):
            if not np.all(precisions > 0):
                raise ValueError("precisions_init must be positive")
            covariances = np.stack([np.diag(1.0 / p) for p in precisions])
        elif self.covariance_type == "spherical" and precisions.shape == (k,):
            if not np.all(precisions > 0):
                raise ValueError("precisions_init must be positive")
            covariances = np.stack([np.eye(n_features) / p for p in precisions])
        elif self.covariance_type == "tied" and precisions.shape == (n_features, n_features):
            c = np.linalg.inv(precisions)
            covariances = np.broadcast_to(0.5 * (c + c.T), (k, n_features, n_features)).copy()
        else:
            raise ValueError(
                f"precisions_init has shape {precisions.shape}, which does not fit covariance_type "
                f"{self.covariance_type!r} with {k} components in {n_features} dimensions"
            )
        return _native.Mixture(weights, means, covariances)

    def fit(self, X, y=None):
        """Fits the mixture to X (n_samples, n_features) by EM; the GIL is released. Returns self."""
        X = _data(X)
        if self.covariance_type not in _native.COVARIANCE_TYPES:
            raise ValueError(
                f"covariance_type {self.covariance_type!r} is not supported: gmm-em fits "
                f"{', '.join(repr(t) for t in _native.COVARIANCE_TYPES)} covariances"
            )
        result = _native._fit_gmm(
            X,
            self.n_components,
            covariance_type=self.covariance_type,
            tol=float(self.tol),
            max_iter=self.max_iter,
            n_init=self.n_init,
            init_params=self.init_params,
            reg_covar=float(self.reg_covar),
            standardize=bool(self.standardize),
            random_state=_seed(self.random_state),
            init_mixture=self._init_mixture(X.shape[1]),
        )
        self._set_fitted(result["mixture"], X.shape[1])
        self.converged_ = result["converged"]
        self.n_iter_ = result["n_iter"]
        self.lower_bound_ = result["lower_bound"]
        self.lower_bounds_ = list(result["lower_bounds"])
        for message in result["warnings"]:
            warnings.warn(message, ConvergenceWarning, stacklevel=2)
        return self

    def _set_fitted(self, mixture, n_features):
        self.mixture_ = mixture
        self.n_features_in_ = n_features
        self.weights_ = mixture.weights
        self.means_ = mixture.means
        full = mixture.covariances
        chol = np.linalg.cholesky(full)
        eye = np.eye(n_features)
        prec_chol = np.transpose(np.linalg.solve(chol, np.broadcast_to(eye, full.shape)), (0, 2, 1))
        if self.covariance_type == "diag":
            self.covariances_ = np.stack([np.diag(c) for c in full])
            self.precisions_cholesky_ = 1.0 / np.sqrt(self.covariances_)
            self.precisions_ = 1.0 / self.covariances_
        elif self.covariance_type == "spherical":
            self.covariances_ = np.array([c[0, 0] for c in full])
            self.precisions_cholesky_ = 1.0 / np.sqrt(self.covariances_)
            self.precisions_ = 1.0 / self.covariances_
        elif self.covariance_type == "tied":
            self.covariances_ = full[0]
            self.precisions_cholesky_ = prec_chol[0]
            self.precisions_ = prec_chol[0] @ prec_chol[0].T
        else:
            self.covariances_ = full
            self.precisions_cholesky_ = prec_chol
            self.precisions_ = prec_chol @ np.transpose(prec_chol, (0, 2, 1))

    def fit_predict(self, X, y=None):
        """Fits, then returns the most probable component of each sample."""
        return self.fit(X).predict(X)

    def _fitted(self):
        if not hasattr(self, "mixture_"):
            raise NotFittedError("this GaussianMixture is not fitted yet; call fit first")
        return self.mixture_

    # -- using the fit ----------------------------------------------------------------------

    def score_samples(self, X):
        """The log-density of each sample, (n_samples,)."""
        m = self._fitted()
        return np.atleast_1d(m.logpdf(_data(X, self.n_features_in_)))

    def score(self, X, y=None):
        """The mean log-likelihood per sample of X."""
        return float(np.mean(self.score_samples(X)))

    def predict_proba(self, X):
        """The posterior probability of each component, (n_samples, n_components)."""
        return self._fitted().responsibilities(_data(X, self.n_features_in_))

    def predict(self, X):
        """The most probable component of each sample, (n_samples,)."""
        return np.argmax(self.predict_proba(X), axis=1)

    def _n_parameters(self):
        return _native._n_parameters(self.n_components, self.n_features_in_, self.covariance_type)

    def bic(self, X):
        """Bayesian information criterion, -2 n score(X) + p ln n."""
        X = _data(X, getattr(self, "n_features_in_", None))
        n = X.shape[0]
        return -2.0 * self.score(X) * n + self._n_parameters() * math.log(n)

    def aic(self, X):
        """Akaike information criterion, -2 n score(X) + 2 p."""
        X = _data(X, getattr(self, "n_features_in_", None))
        return -2.0 * self.score(X) * X.shape[0] + 2.0 * self._n_parameters()

    def sample(self, n_samples=1):
        """Draws n_samples from the fit: (X (n_samples, d), labels (n_samples,)).

        The draws are in draw order (scikit-learn groups them by component); the seed
        comes from random_state as for fit, so an int random_state gives the same draws
        at every call, as scikit-learn's does.
        """
        if int(n_samples) < 1:
            raise ValueError(f"n_samples must be at least 1, found {n_samples}")
        return self._fitted().sample(int(n_samples), _seed(self.random_state), return_labels=True)

    # -- scikit-learn models both ways ----------------------------------------------------

    @classmethod
    def from_sklearn(cls, gm):
        """A hilcps GaussianMixture with a scikit-learn GaussianMixture's parameters, and its
        fitted state when it is fitted (covariance types "full" and "diag")."""
        params = gm.get_params()
        ours = cls(**{k: params[k] for k in _DEFAULTS if k in params})
        if hasattr(gm, "means_"):
            covs = np.asarray(gm.covariances_, dtype=np.float64)
            if ours.covariance_type == "diag":
                covs = np.stack([np.diag(c) for c in covs])
            elif ours.covariance_type != "full":
                raise ValueError(
                    f"covariance_type {ours.covariance_type!r} is not supported: gmm-em fits "
                    f"{', '.join(repr(t) for t in _native.COVARIANCE_TYPES)} covariances"
                )
            mixture = _native.Mixture(np.asarray(gm.weights_, dtype=np.float64), gm.means_, covs)
            ours._set_fitted(mixture, mixture.dim)
            ours.converged_ = bool(gm.converged_)
            ours.n_iter_ = int(gm.n_iter_)
            ours.lower_bound_ = float(gm.lower_bound_)
            ours.lower_bounds_ = list(getattr(gm, "lower_bounds_", [gm.lower_bound_]))
        return ours

    def to_sklearn(self):
        """A scikit-learn GaussianMixture with these parameters (standardize dropped: it has
        no equivalent there), and the fitted state when fitted."""
        from sklearn.mixture import GaussianMixture as SkGaussianMixture

        params = {k: v for k, v in self.get_params().items() if k != "standardize"}
        gm = SkGaussianMixture(**params)
        if hasattr(self, "mixture_"):
            gm.weights_ = self.weights_.copy()
            gm.means_ = self.means_.copy()
            gm.covariances_ = self.covariances_.copy()
            gm.precisions_cholesky_ = self.precisions_cholesky_.copy()
            gm.precisions_ = self.precisions_.copy()
            gm.converged_ = self.converged_
            gm.n_iter_ = self.n_iter_
            gm.lower_bound_ = self.lower_bound_
            gm.lower_bounds_ = list(self.lower_bounds_)
            gm.n_features_in_ = self.n_features_in_
        return gm
