"""Shared fixtures: the vendored BROAD trials and the `triaid` command of the same repo."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import triaid

REPO = pathlib.Path(__file__).resolve().parents[3]
DATA = REPO / "tests" / "data"
TRIALS = sorted(DATA.glob("*.csv.gz"))


@pytest.fixture(scope="session")
def trial_path():
    """The undisturbed vendored BROAD trial (59 212 rows at 285.7 Hz)."""
    p = DATA / "05_undisturbed_slow_rotation_with_breaks_B.csv.gz"
    assert p.exists(), f"{p} is vendored with the repository"
    return p


@pytest.fixture(scope="session")
def trial(trial_path):
    return triaid.read_recording(trial_path)


@pytest.fixture(scope="session")
def cli():
    """The `triaid` binary built from this repository (`cargo build --release -p triaid-cli`;
    .ci/run builds it first, so there this never skips)."""
    path = pathlib.Path(os.environ.get("TRIAID_CLI", REPO / "target" / "release" / "triaid"))
    if not path.exists():
        if os.environ.get("CI"):
            pytest.fail(f"{path} not found: .ci/run builds it before the Python tests")
        pytest.skip(
            f"{path} not found: build it with `cargo build --release -p triaid-cli` "
            "(or set TRIAID_CLI) to compare with the command line"
        )

    def call(*args):
        done = subprocess.run(
            [str(path), *map(str, args)], capture_output=True, text=True, check=False
        )
        assert done.returncode == 0, done.stderr
        return done

    return call


def short(trial, n):
    """The first n rows of a recording's arrays."""
    return {k: np.ascontiguousarray(v[:n]) for k, v in trial.items()}
