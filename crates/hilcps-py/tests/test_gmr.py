"""GMR: hilcps.condition / Conditioner against the gmr library, mpmath and the CLI."""

import json

import gmr
import numpy as np
import pytest

import hilcps
from conftest import fixture, read_json

TIMES = np.arange(113) * 0.04


def model():
    return hilcps.Mixture.from_json(fixture("gmr", "model.json").read_text())


def their_gmm():
    m = json.loads(fixture("gmr", "model.json").read_text())
    return gmr.GMM(3, priors=np.array(m["weights"]), means=np.array(m["means"]),
                   covariances=np.array(m["covariances"]))


def close(ours, theirs, rtol, atol):
    ours, theirs = np.asarray(ours), np.asarray(theirs)
    assert ours.shape == theirs.shape
    assert np.all(np.abs(ours - theirs) <= rtol * np.abs(theirs) + atol), np.max(np.abs(ours - theirs))


def test_conditionals_match_the_gmr_library():
    # gmr is within 3.7e-13 relative of the mpmath reference on the training range and
    # we are within 1e-12 of it (test below), hence 1e-11 here.
    c = hilcps.condition(model(), [0], TIMES)
    assert len(c) == 113 and c.weights.shape == (113, 3) and c.means.shape == (113, 3, 2)
    theirs = their_gmm()
    for i, t in enumerate(TIMES):
        g = theirs.condition([0], [t])
        close(c.weights[i], g.priors, 1e-11, 1e-16)
        close(c.means[i], g.means, 1e-11, 1e-16)
        close(c.covariances, g.covariances, 1e-11, 1e-17)
    close(c.mean, theirs.predict([0], TIMES[:, None]), 1e-11, 1e-16)


def test_conditionals_match_the_mpmath_reference():
    # gmr's own Rust fixture test: 1e-12 relative with a floor far below every scale.
    ref = read_json("gmr", "gmr_reference.json")
    ts = np.array([case["t"] for case in ref["cases"]])
    c = hilcps.condition(model(), [0], ts)
    for i, case in enumerate(ref["cases"]):
        for field, ours in [("weights", c.weights[i]), ("means", c.means[i]), ("covariances", c.covariances),
                            ("mean", c.mean[i]), ("covariance", c.covariance[i])]:
            theirs = np.array(case[field], dtype=float)
            assert np.all(np.abs(ours - theirs) <= 1e-12 * np.abs(theirs) + 1e-17), (case["t"], field)


def test_condition_matches_the_cli(cli):
    at = ",".join(repr(float(t)) for t in TIMES[:20])
    out = json.loads(cli("condition", "--model", fixture("gmr", "model.json"), "--given", "0", "--at", at))
    c = hilcps.Conditioner(model(), [0]).condition(TIMES[:20])
    for i, entry in enumerate(out):
        assert entry["weights"] == c.weights[i].tolist()
        assert entry["means"] == c.means[i].tolist()
        assert entry["mean"] == c.mean[i].tolist()
        assert entry["covariance"] == c.covariance[i].tolist()
        assert entry["covariances"] == c.covariances.tolist()


def test_shapes_and_far_values():
    gmr_ = hilcps.Conditioner(model(), [0])
    assert gmr_.given_dims == [0] and gmr_.output_dims == [1, 2] and gmr_.n_components == 3
    one = gmr_.condition(1.5)
    assert len(one) == 1 and one[0].dim == 2 and one.mixture(-1) == one[0]
    batch = gmr_.condition(np.array([[1.5], [2.0]]))
    np.testing.assert_array_equal(batch.mean[0], one.mean[0])
    far = gmr_.condition([1e6, -1e6])
    assert np.all(np.isfinite(far.weights)) and np.allclose(far.weights.sum(axis=1), 1.0)
    a, b = gmr_.affine_map(1)
    assert a.shape == (2, 1) and b.shape == (2,)
    np.testing.assert_allclose(one.means[0, 1], b + a @ [1.5], rtol=1e-14)
    # Two conditioning dimensions: one value (p,) or many (n, p).
    two = hilcps.Conditioner(model(), [0, 2])
    assert len(two.condition([1.0, 0.0])) == 1 and len(two.condition(np.zeros((4, 2)))) == 4
    # Clamping holds the value inside the range.
    clamped = hilcps.Conditioner(model(), [0], clamp=([0.0, -1.0, -1.0], [4.48, 1.0, 1.0]))
    np.testing.assert_array_equal(clamped.condition(100.0).mean, gmr_.condition(4.48).mean)


def test_gmr_style_gmm():
    m = json.loads(fixture("gmr", "model.json").read_text())
    ours = hilcps.GMM(3, priors=m["weights"], means=m["means"], covariances=m["covariances"], random_state=0)
    theirs = their_gmm()
    g = ours.condition([0], [2.0])
    assert isinstance(g, hilcps.GMM)
    close(g.priors, theirs.condition([0], [2.0]).priors, 1e-11, 1e-16)
    close(ours.predict([0], TIMES), theirs.predict([0], TIMES[:, None]), 1e-11, 1e-16)
    x = np.array([[1.0, 0.0, 0.0], [2.0, 0.01, -0.02]])
    close(ours.to_probability_density(x), theirs.to_probability_density(x), 1e-12, 0)
    close(ours.to_responsibilities(x), theirs.to_responsibilities(x), 1e-11, 1e-16)
    s1 = ours.sample(10)
    assert s1.shape == (10, 3) and s1.tobytes() != ours.sample(10).tobytes()  # a seeded stream
    again = hilcps.GMM(3, priors=m["weights"], means=m["means"], covariances=m["covariances"], random_state=0)
    assert again.sample(10).tobytes() == s1.tobytes()
    fitted = hilcps.GMM(2, random_state=0).from_samples(ours.sample(2000))
    assert fitted.means.shape == (2, 3) and np.isclose(fitted.priors.sum(), 1.0)


def test_bad_conditioning_raises_value_error():
    m = model()
    with pytest.raises(ValueError, match="conditioning dimension 3 is out of range"):
        hilcps.Conditioner(m, [3])
    with pytest.raises(ValueError, match="given twice"):
        hilcps.Conditioner(m, [0, 0])
    with pytest.raises(ValueError, match="no output dimension"):
        hilcps.Conditioner(m, [0, 1, 2])
    with pytest.raises(ValueError, match="given_dims must be >= 0"):
        hilcps.Conditioner(m, [-1])
    with pytest.raises(ValueError, match="no conditioning dimension"):
        hilcps.condition(m, [], [1.0])
    with pytest.raises(ValueError, match="not finite"):
        hilcps.condition(m, [0], [1.0, np.nan])
    with pytest.raises(ValueError, match=r"values must have shape \(n, 2\)"):
        hilcps.condition(m, [0, 1], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="invalid clamping range"):
        hilcps.Conditioner(m, [0], clamp=([0.0], [1.0]))
    with pytest.raises(IndexError):
        hilcps.condition(m, [0], [1.0])[5]
    singular = hilcps.Mixture([1.0], [[0.0, 0.0]], [[[0.0, 0.0], [0.0, 1.0]]])
    with pytest.raises(ValueError, match="singular"):
        hilcps.Conditioner(singular, [0])


def test_large_batches_give_the_same_bits():
    # From 2048 values gmr's parallel batch is used; below, one reused buffer.
    ts = np.linspace(-1.0, 6.0, 3000)
    prepared = hilcps.Conditioner(model(), [0])
    whole = prepared.condition(ts)
    parts = [prepared.condition(ts[i:i + 1000]) for i in range(0, 3000, 1000)]
    for field in ("weights", "means", "mean", "covariance"):
        assert getattr(whole, field).tobytes() == np.concatenate([getattr(p, field) for p in parts]).tobytes()
