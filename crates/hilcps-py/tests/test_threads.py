"""The GIL is released while the crates work: another Python thread runs meanwhile."""

import threading
import time

import numpy as np

import hilcps
from conftest import fixture


def main_thread_runs_during(call):
    """Runs call() in a worker thread; returns how many times the main thread's loop ran
    strictly between the worker's timestamps around the call."""
    window = {}

    def worker():
        window["start"] = time.perf_counter()
        call()
        window["end"] = time.perf_counter()

    stamps = []
    t = threading.Thread(target=worker)
    t.start()
    while t.is_alive():
        stamps.append(time.perf_counter())
    t.join()
    return sum(window["start"] < s < window["end"] for s in stamps), window["end"] - window["start"]


def test_fit_releases_the_gil():
    X = hilcps.Mixture.from_json(fixture("model_m3.json").read_text()).sample(300_000, random_state=0)
    inside, seconds = main_thread_runs_during(lambda: hilcps.GaussianMixture(3, random_state=0).fit(X))
    # Holding the GIL, the main thread could not run at all during the native call.
    assert seconds > 0.02 and inside > 100, (inside, seconds)


def test_simulate_releases_the_gil():
    model = str(fixture("model_m3.json"))
    inside, seconds = main_thread_runs_during(lambda: hilcps.simulate(model, samples=100_000))
    assert seconds > 0.02 and inside > 100, (inside, seconds)
