"""Scenarios, models, predict and simulate against the CLI's outputs on the fixtures."""

import csv
import io
import json

import numpy as np
import pytest

import hilcps
from conftest import fixture

MODEL = fixture("model_m3.json")
LATENT = fixture("model_m3_latent.json")


def test_scenario_is_the_cli_scenario(cli):
    s = hilcps.Scenario.paper_default()
    assert s.to_json().strip() == cli("scenario").strip()
    assert hilcps.Scenario.from_json(s.to_json()).to_json() == s.to_json()
    assert s.dt == 0.04 and s.steps == 100 and s.step_of(1.5) == 38
    assert s.state_names == ["px", "py", "theta", "vx", "vy", "omega"] and s.input_names == ["alpha", "thrust"]
    assert s.A.shape == (6, 6) and s.B.shape == (6, 2) and s.times.shape == (101,)
    assert s.danger_zone == {"dims": [0, 1], "lower": [-1.5, 2.5], "upper": [1.5, 5.0]}
    assert s.initial.dim == 6
    r = s.replace(horizon=1.0, max_components=4)
    assert (r.horizon, r.max_components, r.steps) == (1.0, 4, 25) and s.horizon == 4.0


@pytest.mark.parametrize("model", [MODEL, LATENT])
def test_predict_matches_the_cli_bit_for_bit(cli, model, tmp_path):
    out = tmp_path / "pred.json"
    cli("predict", "--model", model, "--horizon", 2, "--output", out)
    theirs = json.loads(out.read_text())
    ours = hilcps.predict(str(model), horizon=2.0)
    assert len(ours) == len(theirs["steps"]) == 51
    assert hilcps.Model.load(model).input_process == theirs["input_process"]
    for step, want in zip(ours, theirs["steps"]):
        assert (step.k, step.t) == (want["k"], want["t"])
        assert step.collision_probability == want["collision_probability"]
        assert step.mixture == hilcps.Mixture.from_json(json.dumps(want["mixture"]))


def test_predict_arguments():
    model = hilcps.Model.load(MODEL)
    assert model.columns == ["t", "alpha", "thrust"] and model.time_dim == 0
    a = hilcps.predict(model, hilcps.Scenario.paper_default(), horizon=0.4)
    b = hilcps.predict(model.mixture, horizon=0.4)  # a bare mixture: time in dimension 0
    c = hilcps.predict(hilcps.Model.from_json(model.to_json()), horizon=0.4)
    assert [s.mixture for s in a] == [s.mixture for s in b] == [s.mixture for s in c]
    assert a[0].k == 0 and a[-1].k == 10 and all(s.mixture.n_components <= 16 for s in a)
    assert 0.0 <= a[-1].collision_probability <= 1.0
    capped = hilcps.predict(model, horizon=0.4, max_components=2)
    assert all(s.mixture.n_components <= 2 for s in capped)


def test_simulate_matches_the_cli_bit_for_bit(cli, tmp_path):
    out = tmp_path / "mc.csv"
    cli("simulate", "--model", MODEL, "--samples", 300, "--times", "1.5,3", "--seed", 7, "--output", out)
    rows = list(csv.reader(io.StringIO(out.read_text())))
    header, rows = rows[0], rows[1:]
    mc = hilcps.simulate(str(MODEL), samples=300, times=[1.5, 3.0], seed=7)
    assert header[3:] == mc.state_names and mc.steps == [38, 75] and len(mc) == 300
    states = mc.states
    assert states.shape == (2, 300, 6)
    for row in rows:
        s, k = int(row[0]), int(row[1])
        r = mc.steps.index(k)
        assert float(row[2]) == mc.times[r]
        assert [float(v) for v in row[3:]] == states[r, s].tolist()
    np.testing.assert_array_equal(mc.at_step(75), states[1])


def test_simulate_uniform_inputs_and_determinism():
    a = hilcps.simulate(samples=200, uniform_inputs=True, seed=1)
    b = hilcps.simulate(samples=200, uniform_inputs=True, seed=1)
    assert a.steps == [100] and a.states.tobytes() == b.states.tobytes()
    c = hilcps.simulate(samples=200, uniform_inputs=True, seed=2)
    assert a.states.tobytes() != c.states.tobytes()
    clipped = hilcps.simulate(MODEL, samples=50, clip=True, horizon=0.4)
    assert clipped.steps == [10]


def test_bad_inputs_raise_value_error(tmp_path):
    with pytest.raises(ValueError, match="unknown field"):
        hilcps.Scenario.from_json('{"dt": 0.04, "danger-zone": 1}')
    bad = tmp_path / "bad_scenario.json"
    bad.write_text("{")
    with pytest.raises(ValueError, match=f"invalid scenario in {bad}"):
        hilcps.predict(MODEL, str(bad))
    with pytest.raises(ValueError, match="cannot read"):
        hilcps.Model.load(tmp_path / "missing.json")
    with pytest.raises(ValueError, match="horizon must be a finite number"):
        hilcps.predict(MODEL, horizon=-1.0)
    with pytest.raises(ValueError, match="max_components must be at least 1"):
        hilcps.predict(MODEL, max_components=0)
    two_d = hilcps.Mixture([1.0], [[0.0, 0.0]], [np.eye(2)])
    with pytest.raises(ValueError, match="the human model has 2 dimensions but the system has 2 inputs"):
        hilcps.predict(two_d)
    with pytest.raises(ValueError, match="model must be a hilcps.Model"):
        hilcps.predict(42)
    with pytest.raises(ValueError, match="a model is needed unless uniform_inputs=True"):
        hilcps.simulate(samples=10)
    with pytest.raises(ValueError, match="beyond the horizon"):
        hilcps.simulate(MODEL, samples=10, times=[10.0])
    with pytest.raises(ValueError, match="samples must be at least 1"):
        hilcps.simulate(MODEL, samples=0)
    with pytest.raises(ValueError, match="3 column names for a 2-dimensional model"):
        hilcps.Model(two_d, columns=["t", "a", "b"])
    with pytest.raises(ValueError, match="\"input_process\""):
        hilcps.Model.from_json(json.dumps({**json.loads(MODEL.read_text()), "input_process": {"kind": "x"}}))


def test_an_absurd_horizon_raises_instead_of_overflowing():
    with pytest.raises(ValueError, match="more than 1000000 steps"):
        hilcps.simulate(samples=1, uniform_inputs=True, horizon=1e300)
    with pytest.raises(ValueError, match="more than 1000000 steps"):
        hilcps.predict(MODEL, horizon=1e300)
    with pytest.raises(ValueError, match="more than 1000000 steps"):
        hilcps.OnlinePredictor(MODEL, horizon=1e300)


def test_postcard_models_load_as_the_cli_writes_them(cli, tmp_path):
    path = tmp_path / "model.postcard"
    cli("reduce", "--input", MODEL, "--max-components", 2, "--output", path)
    m = hilcps.Model.load(path)
    assert m.input_process == "independent" and m.columns is None
    assert m.mixture == hilcps.Model.load(MODEL).mixture.reduce(2) and m.mixture.n_components == 2
    bad = tmp_path / "bad.postcard"
    bad.write_bytes(b"\x01\x02")
    with pytest.raises(ValueError, match=f"invalid mixture in {bad}"):
        hilcps.Model.load(bad)
