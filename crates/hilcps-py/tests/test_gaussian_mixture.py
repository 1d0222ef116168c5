"""hilcps.GaussianMixture against scikit-learn's GaussianMixture."""

import warnings

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.mixture import GaussianMixture as SkGM
from sklearn.model_selection import GridSearchCV

import hilcps
from conftest import fixture, read_json


def parity_data():
    return np.loadtxt(fixture("em", "parity_data.csv"), delimiter=",", skiprows=1)


def init_params(cov_key):
    """weights_init, means_init, precisions_init of the stored reference's start."""
    init = read_json("em", "em_reference.json")[cov_key]["init"]
    covs = np.array(init["covariances"])
    if cov_key == "diag":
        precisions = np.array([1.0 / np.diag(c) for c in covs])
    elif cov_key == "spherical":
        precisions = np.array([1.0 / c[0, 0] for c in covs])
    elif cov_key == "tied":
        precisions = np.linalg.inv(covs[0])
    else:
        precisions = np.linalg.inv(covs)
    return {"weights_init": np.array(init["weights"]), "means_init": np.array(init["means"]),
            "precisions_init": precisions}


def max_diff(a, b):
    return max(np.max(np.abs(a.weights_ - b.weights_)), np.max(np.abs(a.means_ - b.means_)),
               np.max(np.abs(a.covariances_ - b.covariances_)))


@pytest.mark.parametrize("cov", ["full", "diag", "spherical", "tied"])
def test_iterates_match_sklearn_from_the_same_start(cov):
    # gmm-em's parity tolerances (crates/gmm-em/tests/sklearn_parity.rs): 1e-10 on the
    # parameters, 1e-12 on the lower bounds, scikit-learn run live here.
    X = parity_data()
    start = init_params(cov)
    for n in range(1, 6):
        kw = dict(covariance_type=cov, max_iter=n, tol=0.0, **start)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sk = SkGM(3, **kw).fit(X)
            ours = hilcps.GaussianMixture(3, **kw).fit(X)
        assert ours.n_iter_ == sk.n_iter_ == n
        assert max_diff(ours, sk) < 1e-10, (cov, n, max_diff(ours, sk))
        np.testing.assert_allclose(ours.lower_bounds_, sk.lower_bounds_, rtol=0, atol=1e-12)
        assert abs(ours.lower_bound_ - sk.lower_bound_) < 1e-12
        assert ours.covariances_.shape == sk.covariances_.shape


@pytest.mark.parametrize("cov", ["full", "diag", "spherical", "tied"])
def test_converged_fit_matches_sklearn(cov):
    X = parity_data()
    kw = dict(covariance_type=cov, **init_params(cov))
    sk = SkGM(3, **kw).fit(X)
    ours = hilcps.GaussianMixture(3, **kw).fit(X)
    assert ours.converged_ and sk.converged_ and ours.n_iter_ == sk.n_iter_
    assert max_diff(ours, sk) < 1e-10
    assert abs(ours.score(X) - sk.score(X)) < 1e-12
    assert abs(ours.bic(X) - sk.bic(X)) < 1e-12 * abs(sk.bic(X))
    assert abs(ours.aic(X) - sk.aic(X)) < 1e-12 * abs(sk.aic(X))
    np.testing.assert_allclose(ours.score_samples(X), sk.score_samples(X), rtol=1e-12)
    np.testing.assert_allclose(ours.predict_proba(X), sk.predict_proba(X), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ours.predict(X), sk.predict(X))
    np.testing.assert_allclose(ours.precisions_, sk.precisions_, rtol=1e-9)
    np.testing.assert_allclose(ours.precisions_cholesky_, sk.precisions_cholesky_, rtol=1e-9, atol=1e-12)
    assert ours._n_parameters() == sk._n_parameters() == read_json("em", "em_reference.json")[cov]["final"]["n_parameters"]
    # The stored reference agrees too.
    final = read_json("em", "em_reference.json")[cov]["final"]
    assert ours.n_iter_ == final["n_iter"] and abs(ours.score(X) - final["score"]) < 1e-12


def test_default_fit_is_a_good_fit_and_reproducible():
    X = parity_data()
    a = hilcps.GaussianMixture(3, random_state=0).fit(X)
    b = hilcps.GaussianMixture(3, random_state=0).fit(X)
    assert a.means_.tobytes() == b.means_.tobytes() and a.covariances_.tobytes() == b.covariances_.tobytes()
    sk = SkGM(3, random_state=0).fit(X)
    # Not the same random draws as scikit-learn, but an optimum at least as good.
    assert a.score(X) >= sk.score(X) - 1e-6
    assert a.weights_.sum() == pytest.approx(1.0, abs=1e-12)
    s, labels = a.sample(500)
    assert s.shape == (500, 3) and labels.shape == (500,)
    assert a.sample(5)[0].tobytes() == a.sample(5)[0].tobytes()  # int random_state: same draws


def test_standardize_escapes_the_scale_trap():
    X = np.loadtxt(fixture("em", "trap_data.csv"), delimiter=",", skiprows=1)
    trap = read_json("em", "em_reference.json")["trap"]
    ours = hilcps.GaussianMixture(3, n_init=8, init_params="k-means++", tol=1e-4, max_iter=300,
                                  standardize=True, random_state=0).fit(X)
    # scikit-learn's default fits stop near 2.385 nats/sample (5 seeds); the best of 20
    # k-means++ fits on standardised data reaches 2.867.
    assert max(trap["sklearn_default_scores"]) < 2.39
    assert ours.score(X) >= trap["best_of_20_kmeanspp_standardised"] - 1e-6


def test_sklearn_clone_and_grid_search():
    X = parity_data()
    gm = hilcps.GaussianMixture(2, tol=1e-4, random_state=3)
    c = clone(gm)
    assert c is not gm and c.get_params() == gm.get_params()
    grid = GridSearchCV(hilcps.GaussianMixture(random_state=0), {"n_components": [1, 2, 3, 4]}, cv=3).fit(X)
    assert grid.best_params_["n_components"] >= 3
    assert isinstance(grid.best_estimator_, hilcps.GaussianMixture)
    assert gm.set_params(n_components=5) is gm and gm.n_components == 5
    with pytest.raises(ValueError, match="invalid parameter 'bogus'"):
        gm.set_params(bogus=1)
    assert repr(hilcps.GaussianMixture(3, tol=1e-4)) == "GaussianMixture(n_components=3, tol=0.0001)"


def test_from_and_to_sklearn():
    X = parity_data()
    sk = SkGM(3, random_state=0).fit(X)
    ours = hilcps.GaussianMixture.from_sklearn(sk)
    assert ours.get_params()["random_state"] == 0 and ours.n_iter_ == sk.n_iter_
    np.testing.assert_allclose(ours.score_samples(X), sk.score_samples(X), rtol=1e-12)
    back = ours.to_sklearn()
    np.testing.assert_allclose(back.score_samples(X), sk.score_samples(X), rtol=1e-12)
    np.testing.assert_array_equal(back.predict(X), sk.predict(X))
    # A hilcps fit in scikit-learn's hands gives the same densities.
    fit = hilcps.GaussianMixture(3, covariance_type="diag", random_state=1).fit(X)
    np.testing.assert_allclose(fit.to_sklearn().score_samples(X), fit.score_samples(X), rtol=1e-12)
    unfitted = hilcps.GaussianMixture.from_sklearn(SkGM(4, tol=1e-5))
    assert unfitted.n_components == 4 and unfitted.tol == 1e-5 and not hasattr(unfitted, "means_")


def test_non_convergence_warns():
    X = parity_data()
    with pytest.warns(hilcps.ConvergenceWarning, match="did not converge"):
        gm = hilcps.GaussianMixture(3, max_iter=2, random_state=0).fit(X)
    assert not gm.converged_ and gm.n_iter_ == 2


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"covariance_type": "banana"},
         "covariance_type 'banana' is not supported: gmm-em fits 'full', 'diag', 'spherical', 'tied'"),
        ({"init_params": "random"}, "random responsibilities"),
        ({"init_params": "nope"}, "init_params \"nope\" is not supported"),
        ({"n_components": 0}, "n_components must be at least 1"),
        ({"tol": -1.0}, "tol must be finite and >= 0"),
        ({"max_iter": 0}, "max_iter must be at least 1"),
        ({"reg_covar": float("nan")}, "reg_covar must be finite"),
        ({"weights_init": [0.5, 0.5]}, "give weights_init, means_init and precisions_init together"),
        ({"random_state": -1}, "random_state must be in"),
        ({"n_components": 5000}, "samples are fewer than the 5000 components"),
    ],
)
def test_bad_settings_raise_value_error(kwargs, message):
    X = parity_data()
    with pytest.raises(ValueError) as e:
        hilcps.GaussianMixture(**{"n_components": 2, **kwargs}).fit(X)
    assert message in str(e.value)


def test_bad_data_raises_value_error():
    gm = hilcps.GaussianMixture(2)
    with pytest.raises(ValueError, match="non-finite value NaN in row 1, column 0"):
        gm.fit([[0.0, 1.0], [np.nan, 2.0], [3.0, 4.0]])
    with pytest.raises(ValueError, match="2-D array"):
        gm.fit(np.zeros(10))
    with pytest.raises(ValueError, match="at least one row"):
        gm.fit(np.zeros((0, 2)))
    with pytest.raises(hilcps.NotFittedError):
        gm.predict(np.zeros((2, 2)))
    fit = hilcps.GaussianMixture(1).fit(parity_data())
    with pytest.raises(ValueError, match="X has 2 features, but the model was fitted with 3"):
        fit.score_samples(np.zeros((4, 2)))
