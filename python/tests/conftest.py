"""Shared fixtures: the command-line binary the tests compare with, and small MDPs."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import active_irl as ai

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Runs `active-irl` (ACTIVE_IRL_BIN, else the repository's release build) and returns
    its stdout; `json=True` parses it."""
    binary = os.environ.get("ACTIVE_IRL_BIN") or str(ROOT / "target/release/active-irl")
    if not os.path.exists(binary):
        pytest.fail(
            f"{binary} does not exist: build it (cargo build --release -p active-irl) "
            "or set ACTIVE_IRL_BIN"
        )

    def run(*args, json_out=True):
        done = subprocess.run(
            [binary, *map(str, args)], capture_output=True, text=True, check=False
        )
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout) if json_out else done.stdout

    return run


@pytest.fixture
def grid():
    """A 4x3 grid world with the goal in the top-right corner."""
    return ai.Mdp.gridworld(4, 3, reward="goal", goal=(3, 2), gamma=0.9)


def random_mdp(rng, states, actions, successors=3):
    """A dense (A, S, S) kernel with `successors` next states a row, and an (S, A) reward."""
    P = np.zeros((actions, states, states))
    for a in range(actions):
        for x in range(states):
            ys = rng.choice(states, size=successors, replace=False)
            P[a, x, ys] = rng.dirichlet(np.ones(successors))
    return P, rng.uniform(-1, 1, size=(states, actions))


def write_demo(path, pairs):
    """A CSV demonstration file of (state, action) index pairs."""
    lines = ["state,action"] + [f"{x},{a}" for x, a in pairs]
    path.write_text("\n".join(lines) + "\n")
    return path
