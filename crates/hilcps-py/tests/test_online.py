"""The online predictor (hilcps watch's loop) from Python: the batch prediction at the
start, conditioning on inputs, the CLI's stream, and bad observations."""

import json
import re

import numpy as np
import pytest

import hilcps
from conftest import fixture

LATENT = fixture("model_m3_latent.json")
X0 = np.array([0.2, 0.1, 0.01, 0.05, 1.1, 0.0])


def scenario_from(x0):
    s = json.loads(hilcps.Scenario.paper_default().to_json())
    s["initial"] = {"weights": [1.0], "means": [list(x0)], "covariances": [np.zeros((6, 6)).tolist()]}
    return hilcps.Scenario.from_json(json.dumps(s))


@pytest.mark.parametrize("model", [fixture("model_m3.json"), LATENT])
def test_the_first_update_is_the_batch_prediction(model):
    steps = hilcps.predict(str(model), scenario_from(X0))
    p = hilcps.OnlinePredictor(str(model), ahead=[1.0, 4.0])
    a = p.update(0.0, X0)
    np.testing.assert_array_equal(a["collision"], [s.collision_probability for s in steps])
    assert a["collision_probability"] == max(s.collision_probability for s in steps)
    for ahead, k in zip(a["ahead"], [25, 100]):
        assert ahead["t"] == steps[k].t
        np.testing.assert_array_equal(ahead["mixture"].means, steps[k].mixture.means)
        np.testing.assert_array_equal(ahead["mixture"].covariances, steps[k].mixture.covariances)


def test_inputs_condition_the_prediction_and_reset_forgets_them():
    p = hilcps.OnlinePredictor(str(LATENT), ahead=[1.0])
    first = p.update(0.0, X0)
    cov = np.diag([1e-3, 1e-3, 1e-5, 1e-3, 1e-3, 1e-5])
    # An operator pushing hard to one side for 0.4 s.
    for k in range(1, 11):
        last = p.update(0.04 * k, X0, covariance=cov, input=[0.3, 0.0])
    blind = hilcps.OnlinePredictor(str(LATENT), ahead=[1.0]).update(0.4, X0, covariance=cov)
    shift = last["ahead"][0]["mixture"].mean() - blind["ahead"][0]["mixture"].mean()
    assert abs(shift[0]) > 0.05, shift
    p.reset()
    again = p.update(0.0, X0)
    np.testing.assert_array_equal(again["collision"], first["collision"])


def test_the_stream_matches_hilcps_watch(cli, tmp_path):
    lines = [{"t": 0.0, "state": X0.tolist()}]
    lines += [{"t": 0.04 * k, "state": X0.tolist(), "input": [0.01 * k, 0.02]} for k in range(1, 4)]
    src = tmp_path / "in.jsonl"
    src.write_text("".join(json.dumps(l) + "\n" for l in lines))
    out = tmp_path / "out.jsonl"
    cli("watch", "--model", LATENT, "--ahead", "0.5", "--output", out, stdin=src)
    theirs = [json.loads(l) for l in out.read_text().splitlines()]
    p = hilcps.OnlinePredictor(str(LATENT), ahead=[0.5])
    for l, want in zip(lines, theirs):
        a = p.update(l["t"], np.array(l["state"]), input=l.get("input"))
        assert a["collision_probability"] == want["collision_probability"]
        assert a["first_risk_t"] == want["first_risk_t"] and a["alarm"] == want["alarm"]
        np.testing.assert_array_equal(a["ahead"][0]["mixture"].weights, want["ahead"][0]["mixture"]["weights"])


@pytest.mark.parametrize(
    "t, state, kwargs, message",
    [
        (0.05, X0, {}, "not on the scenario's grid"),
        (0.04, X0[:5], {}, "state has 5 values, expected 6"),
        (0.04, X0, {"input": [0.1]}, "the input has 1 values"),
        (0.04, X0, {"input": [np.nan, 0.0]}, "non-finite value in input[0]"),
        (0.0, X0, {"input": [0.0, 0.0]}, "no previous step"),
        (0.04, X0, {"covariance": -np.eye(6)}, "not positive semi-definite"),
        (0.04, X0, {"covariance": np.eye(5)}, "covariance has 25 values, expected 36"),
        (0.04, X0, {"covariance": np.ones(6)}, "covariance must have shape (6, 6)"),
    ],
)
def test_bad_observations_raise_and_change_nothing(t, state, kwargs, message):
    p = hilcps.OnlinePredictor(str(LATENT), ahead=[0.5])
    p.update(0.0, X0)
    with pytest.raises(ValueError, match=re.escape(message)):
        p.update(t, state, **kwargs)
    fresh = hilcps.OnlinePredictor(str(LATENT), ahead=[0.5])
    fresh.update(0.0, X0)
    np.testing.assert_array_equal(p.update(0.04, X0)["collision"], fresh.update(0.04, X0)["collision"])


def test_bad_settings_raise():
    with pytest.raises(ValueError, match="at most the horizon"):
        hilcps.OnlinePredictor(str(LATENT), ahead=[9.0])
    with pytest.raises(ValueError, match=r"threshold"):
        hilcps.OnlinePredictor(str(LATENT), threshold=2.0)
