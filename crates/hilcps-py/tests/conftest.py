"""Shared paths and helpers of the hilcps Python tests.

The suite runs against the installed module `hilcps` (cargo xtask test builds it into
target/pyenv). HILCPS_CLI names the CLI binary for the parity tests against its outputs;
without it the dev build target/debug/hilcps is used when present, else those tests are
skipped (cargo xtask test always sets it).
"""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
FIXTURES = ROOT / "fixtures"


def fixture(*parts):
    return FIXTURES.joinpath(*parts)


def read_json(*parts):
    return json.loads(fixture(*parts).read_text())


@pytest.fixture(scope="session")
def cli():
    """A function running the hilcps CLI with arguments, returning its standard output."""
    path = os.environ.get("HILCPS_CLI")
    if path:
        if not Path(path).is_file():
            pytest.fail(f"HILCPS_CLI={path} does not exist")
    else:
        path = ROOT / "target" / "debug" / "hilcps"
        if not path.is_file():
            pytest.skip("no CLI binary: set HILCPS_CLI or build it (cargo build -p hilcps)")

    def run(*args, stdin=None):
        text = Path(stdin).read_text() if stdin is not None else None
        done = subprocess.run([str(path), *map(str, args)], cwd=ROOT, capture_output=True, text=True, input=text)
        if done.returncode != 0:
            raise AssertionError(f"hilcps {' '.join(map(str, args))} failed: {done.stderr}")
        return done.stdout

    return run
