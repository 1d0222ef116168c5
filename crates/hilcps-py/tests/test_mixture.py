"""hilcps.Mixture: densities, sampling, marginals, reduction, box probabilities, ISE, JSON."""

import json
import pickle

import numpy as np
import pytest
from scipy.stats import multivariate_normal

import hilcps
from conftest import fixture, read_json


def mix2():
    return hilcps.Mixture(
        [0.3, 0.7],
        [[0.0, 1.0], [2.0, -1.0]],
        [[[1.0, 0.3], [0.3, 0.5]], [[2.0, -0.4], [-0.4, 1.0]]],
    )


def mix48():
    return hilcps.Mixture.from_json(fixture("bench", "mix48_6d.json").read_text())


def test_arrays_out_are_the_arrays_in():
    m = mix2()
    assert m.dim == 2 and m.n_components == 2 and len(m) == 2
    np.testing.assert_array_equal(m.weights, [0.3, 0.7])
    np.testing.assert_array_equal(m.means, [[0.0, 1.0], [2.0, -1.0]])
    assert m.covariances.shape == (2, 2, 2) and m.covariances.dtype == np.float64
    # Integers, lists and Fortran-ordered arrays are converted.
    covs = np.asfortranarray(np.array([np.eye(2), 2 * np.eye(2)]))
    m2 = hilcps.Mixture(np.array([1, 1]) / 2, np.array([[0, 0], [1, 1]]), covs)
    np.testing.assert_array_equal(m2.covariances, [np.eye(2), 2 * np.eye(2)])


def test_logpdf_matches_scipy():
    m = mix2()
    x = np.random.default_rng(0).normal(size=(50, 2)) * 3
    want = np.log(
        0.3 * multivariate_normal([0, 1], [[1, 0.3], [0.3, 0.5]]).pdf(x)
        + 0.7 * multivariate_normal([2, -1], [[2, -0.4], [-0.4, 1]]).pdf(x)
    )
    np.testing.assert_allclose(m.logpdf(x), want, rtol=1e-12)
    np.testing.assert_allclose(m.pdf(x), np.exp(want), rtol=1e-12)
    # One point gives a float; far in the tails the log-density stays finite.
    assert isinstance(m.logpdf([0.0, 1.0]), float)
    assert np.isfinite(m.logpdf([1e3, -1e3])) and m.pdf([1e3, -1e3]) == 0.0


def test_responsibilities_are_the_posterior():
    m = mix2()
    x = np.array([[0.0, 1.0], [2.0, -1.0], [50.0, 50.0]])
    r = m.responsibilities(x)
    assert r.shape == (3, 2)
    np.testing.assert_allclose(r.sum(axis=1), 1.0, rtol=0, atol=1e-15)
    dens = np.stack(
        [
            0.3 * multivariate_normal([0, 1], [[1, 0.3], [0.3, 0.5]]).pdf(x[:2]),
            0.7 * multivariate_normal([2, -1], [[2, -0.4], [-0.4, 1]]).pdf(x[:2]),
        ],
        axis=1,
    )
    np.testing.assert_allclose(r[:2], dens / dens.sum(axis=1, keepdims=True), rtol=1e-12)
    assert np.all(np.isfinite(r[2]))


def test_sampling_is_reproducible_and_has_the_right_moments():
    m = mix2()
    a = m.sample(20000, random_state=5)
    b = m.sample(20000, random_state=5)
    assert a.shape == (20000, 2)
    assert a.tobytes() == b.tobytes()
    assert m.sample(10, random_state=6).tobytes() != m.sample(10, random_state=5).tobytes()
    # Mean within 5 standard errors of the mixture's mean.
    se = np.sqrt(np.diag(m.covariance()) / len(a))
    assert np.all(np.abs(a.mean(axis=0) - m.mean()) < 5 * se)
    x, labels = m.sample(1000, random_state=5, return_labels=True)
    assert x.tobytes() == m.sample(1000, random_state=5).tobytes()
    assert set(np.unique(labels)) == {0, 1} and abs(np.mean(labels) - 0.7) < 0.06
    # Unseeded draws differ.
    assert m.sample(5).tobytes() != m.sample(5).tobytes()


def test_marginal_and_moments():
    m = mix2()
    mg = m.marginal([1])
    np.testing.assert_array_equal(mg.means, [[1.0], [-1.0]])
    np.testing.assert_array_equal(mg.covariances, [[[0.5]], [[1.0]]])
    mean = 0.3 * np.array([0.0, 1.0]) + 0.7 * np.array([2.0, -1.0])
    np.testing.assert_allclose(m.mean(), mean, rtol=1e-15)


def test_reduce_preserves_moments_and_matches_the_cli(cli, tmp_path):
    m = mix48()
    r = m.reduce(16)
    assert r.n_components == 16
    np.testing.assert_allclose(r.mean(), m.mean(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.covariance(), m.covariance(), rtol=0, atol=1e-12)
    out = tmp_path / "reduced.json"
    cli("reduce", "--input", fixture("bench", "mix48_6d.json"), "--max-components", 16, "--output", out)
    # The same library call: the same bits.
    assert r == hilcps.Mixture.from_json(out.read_text())
    assert r.to_json() == out.read_text().strip()
    # A threshold below every cost merges nothing.
    assert m.reduce(16, threshold=-1.0).n_components == 48
    assert m.reduce(1).n_components == 1


@pytest.mark.parametrize("method", ["west", "salmond", "gmrc", "williams"])
def test_every_merging_method_matches_the_cli(cli, tmp_path, method):
    m = mix48()
    r = m.reduce(16, method=method)
    assert r.n_components <= 16
    np.testing.assert_allclose(r.mean(), m.mean(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.covariance(), m.covariance(), rtol=0, atol=1e-12)
    out = tmp_path / f"{method}.json"
    cli("reduce", "--input", fixture("bench", "mix48_6d.json"), "--max-components", 16, "--method", method,
        "--output", out)
    assert r.to_json() == out.read_text().strip()


def test_bad_methods_raise():
    m = mix48()
    with pytest.raises(ValueError, match="unknown reduction method"):
        m.reduce(16, method="nearest")
    with pytest.raises(ValueError, match="gm_phd_reduce"):
        m.reduce(16, method="gmphd")
    with pytest.raises(ValueError, match="at most 12 components"):
        m.reduce(4, method="brute-force")


def test_reduce_matches_the_numpy_reference():
    # As gmm-core's runnalls_fixture test: weights to 1e-14, the rest to 1e-12 relative.
    ref = read_json("runnalls", "runnalls_reference.json")
    src = hilcps.Mixture.from_json(fixture("runnalls", "mix12_6d.json").read_text())
    r = src.reduce(4)
    want = hilcps.Mixture.from_json(json.dumps(ref["reduced"]["4"]))
    np.testing.assert_allclose(r.weights, want.weights, rtol=0, atol=1e-14)
    for ours, theirs in [(r.means, want.means), (r.covariances, want.covariances)]:
        assert np.all(np.abs(ours - theirs) < 1e-12 * np.maximum(np.abs(ours), 1.0))


def test_box_probability_matches_the_cli_and_mpmath(cli):
    m = mix2()
    p = m.box_probability([-1.0, -np.inf], [1.0, 2.5], dims=[0, 1])
    path = fixture("..", "target", "mix2_box.json")
    path.write_text(m.to_json())
    try:
        out = json.loads(cli("prob", "--input", path, "--dims", "0,1", "--lower=-1,-inf", "--upper=1,2.5"))
    finally:
        path.unlink()
    assert p == out["probability"]
    # A standard bivariate normal against the mpmath references, at gmm-core's targets:
    # 1e-15 absolute, 1e-10 relative wherever P >= 1e-300.
    ref = read_json("region", "region_reference.json")
    for case in ref["bvn"]:
        rho = case["rho"]
        g = hilcps.Mixture([1.0], [[0.0, 0.0]], [[[1.0, rho], [rho, 1.0]]])
        got = g.box_probability([float(v) for v in case["lower"]], [float(v) for v in case["upper"]])
        want = float(case["p"])
        assert abs(got - want) <= 1e-15, (case, got)
        if want >= 1e-300:
            assert abs(got - want) <= 1e-10 * want, (case, got)
    # Three dimensions: an estimate with its error bound.
    g3 = hilcps.Mixture([1.0], [[0.0, 0.0, 0.0]], [np.eye(3)])
    p3, err = g3.box_probability([-1, -1, -1], [1, 1, 1], return_error=True)
    exact = (2 * 0.3413447460685429) ** 3
    assert err is not None and abs(p3 - exact) <= max(err, 1e-6)
    assert m.box_probability([-1.0], [1.0], return_error=True)[1] is None


def test_ise_closed_form():
    f = hilcps.Mixture([1.0], [[0.0]], [[[1.0]]])
    g = hilcps.Mixture([1.0], [[1.0]], [[[1.0]]])
    c = 1.0 / (2.0 * np.sqrt(np.pi))
    want = 2 * c - 2 * c * np.exp(-0.25)
    assert abs(f.ise(g) - want) < 1e-15 and abs(hilcps.ise(f, g) - want) < 1e-15
    assert abs(hilcps.nise(f, g) - want / (2 * c)) < 1e-15
    assert f.ise(f) == 0.0


def test_json_round_trip_is_exact_and_reads_sklearn_names():
    m = mix48()
    assert hilcps.Mixture.from_json(m.to_json()) == m
    assert pickle.loads(pickle.dumps(m)) == m
    sk = {"weights_": [0.5, 0.5], "means_": [[0.0], [1.0]], "covariances_": [[[1.0]], [[2.0]]]}
    m1 = hilcps.Mixture.from_json(json.dumps(sk))
    np.testing.assert_array_equal(m1.covariances, [[[1.0]], [[2.0]]])
    diag = {"weights": [1.0], "means": [[0.0, 0.0]], "covariances": [[1.0, 2.0]]}
    np.testing.assert_array_equal(hilcps.Mixture.from_json(json.dumps(diag)).covariances, [np.diag([1.0, 2.0])])


@pytest.mark.parametrize(
    "weights, means, covs, message",
    [
        ([0.5, 0.6], [[0.0], [1.0]], [[[1.0]], [[1.0]]], "sum to 1.1"),
        ([np.nan, 1.0], [[0.0], [1.0]], [[[1.0]], [[1.0]]], "negative or not finite"),
        ([1.0], [[np.inf]], [[[1.0]]], "non-finite value in mean"),
        ([1.0], [[0.0, 0.0]], [[[1.0, 0.5], [0.4, 1.0]]], "not symmetric"),
        ([1.0], [[0.0, 0.0]], [[[1.0, 2.0], [2.0, 1.0]]], "not positive semi-definite"),
        ([1.0], [[0.0, 0.0]], [[[1.0]]], "shape (K, d, d) = (1, 2, 2)"),
        ([1.0, 0.0], [[0.0]], [[[1.0]]], "weights has 2 entries but means has 1 rows"),
        ([1.0], [0.0], [[[1.0]]], "means must have shape (K, d)"),
        ([], np.zeros((0, 1)), np.zeros((0, 1, 1)), "at least one component"),
        ([1.0], [["a"]], [[[1.0]]], "means must be an array of numbers"),
    ],
)
def test_bad_mixtures_raise_value_error(weights, means, covs, message):
    with pytest.raises(ValueError, match=None) as e:
        hilcps.Mixture(weights, means, covs)
    assert message in str(e.value)


def test_bad_arguments_raise_value_error():
    m = mix2()
    with pytest.raises(ValueError, match=r"x must have shape \(n, 2\) or \(2,\)"):
        m.logpdf(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        m.logpdf([np.nan, 0.0])
    with pytest.raises(ValueError, match="non-finite"):
        m.responsibilities([[np.inf, 0.0]])
    with pytest.raises(ValueError, match="dims must be >= 0"):
        m.marginal([-1])
    with pytest.raises(ValueError, match="out of range"):
        m.marginal([2])
    with pytest.raises(ValueError, match="max_components must be at least 1"):
        m.reduce(0)
    with pytest.raises(ValueError, match="threshold is NaN"):
        m.reduce(1, threshold=float("nan"))
    with pytest.raises(ValueError, match="exceeds upper bound"):
        m.box_probability([1.0], [0.0])
    with pytest.raises(ValueError, match="out of range"):
        m.box_probability([0.0], [1.0], dims=[5])
    with pytest.raises(ValueError, match="n_samples must be at least 0"):
        m.sample(-1)
    with pytest.raises(ValueError, match="cannot parse mixture JSON"):
        hilcps.Mixture.from_json("{not json")
    point = hilcps.Mixture([1.0], [[0.0, 0.0]], [np.zeros((2, 2))])
    with pytest.raises(ValueError, match="singular"):
        point.logpdf([0.0, 0.0])
    with pytest.raises(ValueError, match="dimension mismatch"):
        m.ise(hilcps.Mixture([1.0], [[0.0]], [[[1.0]]]))
    with pytest.raises(TypeError):
        m.ise("not a mixture")


def test_help_shows_the_docstrings():
    assert "Runnalls" in hilcps.Mixture.reduce.__doc__
    assert "Gaussian mixture" in hilcps.Mixture.__doc__
    assert "log-sum-exp" in hilcps.Mixture.logpdf.__doc__


def test_sizes_that_cannot_be_allocated_raise_instead_of_aborting():
    m = mix2()
    with pytest.raises(ValueError, match="too many"):
        m.sample(2**62)
    with pytest.raises(MemoryError):
        m.sample(2**58)
