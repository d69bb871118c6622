"""The computations equal their commands' `--json` (solve, loglik, map, posterior, query),
and the posterior's samples and weights."""

import numpy as np
import pytest

import active_irl as ai
from conftest import write_demo

DEMO = [(0, 2), (3, 0), (6, 2), (9, 2), (10, 2)]


@pytest.fixture
def files(tmp_path, grid):
    mdp = tmp_path / "grid.mdp.json"
    grid.save(mdp)
    return mdp, write_demo(tmp_path / "demo.csv", DEMO)


def f32(values):
    return np.array(values, dtype=np.float32)


def test_solve_and_loglik(cli, grid, files):
    mdp, demo = files
    expected = cli("solve", mdp, "--json")
    result = grid.solve()
    np.testing.assert_array_equal(result.values, f32(expected["values"]))
    np.testing.assert_array_equal(result.q, f32(expected["q"]))
    assert result.policy.tolist() == expected["policy"]
    assert (result.status, result.iterations) == (expected["status"], expected["iterations"])
    assert result.error_bound == np.float32(expected["error_bound"])
    loglik = cli("loglik", mdp, demo, "--eta", 3, "--json")["loglik"]
    assert grid.log_likelihood(DEMO, eta=3.0) == np.float32(loglik)


def test_map_estimate(cli, grid, files):
    mdp, demo = files
    expected = cli("map", mdp, demo, "--seed", 2, "--json")
    result = grid.map_estimate(DEMO, seed=2)
    np.testing.assert_array_equal(result.theta, f32(expected["theta"]))
    assert (result.status, result.iterations) == (expected["status"], expected["iterations"])
    assert result.log_likelihood == np.float32(expected["loglik"])


@pytest.mark.parametrize("algorithm", [1, 2])
def test_posterior(cli, grid, files, algorithm):
    mdp, demo = files
    expected = cli("posterior", mdp, demo, "--algorithm", algorithm, "--samples", 30,
                   "--seed", 4, "--json")
    result = grid.posterior(DEMO, algorithm=algorithm, samples=30, seed=4)
    np.testing.assert_array_equal(result.mean_policy, f32(expected["mean_policy"]))
    np.testing.assert_array_equal(result.entropy, f32(expected["entropy"]))
    assert result.query == expected["query"] and result.solves == expected["solves"]
    assert result.samples.shape == (30, 12) and result.weights.shape == (30,)
    assert result.weights.sum() == pytest.approx(1.0, rel=1e-5)
    assert np.all((result.samples >= 0) & (result.samples <= 1))
    # The mean reward is the weighted mean of the samples.
    np.testing.assert_allclose(result.weights @ result.samples, result.mean_reward, atol=1e-5)
    if algorithm == 1:
        assert result.map_theta is None and result.acceptance is not None
        np.testing.assert_allclose(result.weights, 1 / 30)
    else:
        assert result.map_theta is not None and result.acceptance is None


CRITERIA = ["entropy", "information-gain", "var", "action-gap", "pac-eig", "variance",
            "random", "fresh"]


@pytest.mark.parametrize("criterion", CRITERIA)
@pytest.mark.parametrize("algorithm", [1, 2])
def test_query_scores(cli, grid, files, criterion, algorithm):
    mdp, demo = files
    expected = cli("query", mdp, demo, "--strategy", criterion, "--algorithm", algorithm,
                   "--count", 3, "--samples", 20, "--seed", 6, "--json")
    result = grid.query_scores(DEMO, criterion=criterion, algorithm=algorithm, count=3,
                               samples=20, seed=6)
    np.testing.assert_array_equal(result.scores, f32(expected["scores"]))
    assert result.states == expected["states"]
    assert result.excluded == expected["left_out"]["excluded"]


def test_trajectory_query_scores_are_the_command_lines(cli, grid, files):
    mdp, demo = files
    expected = cli("query", mdp, demo, "--strategy", "information-gain", "--count", 2,
                   "--samples", 20, "--seed", 6, "--query", "trajectory", "--horizon", 4,
                   "--json")
    result = grid.query_scores(DEMO, criterion="information-gain", count=2, samples=20,
                               seed=6, horizon=4)
    np.testing.assert_array_equal(result.scores, f32(expected["scores"]))
    assert result.states == expected["states"]
    states = grid.query_scores(DEMO, criterion="information-gain", count=2, samples=20, seed=6)
    assert np.all(result.scores >= states.scores) and np.any(result.scores > states.scores)
    with pytest.raises(ValueError, match="horizon: 0 is not in 1..=1000"):
        grid.query_scores(DEMO, horizon=0)


def test_query_excludes_states(grid):
    result = grid.query_scores(DEMO, count=12, exclude_states=[1, 2], samples=20)
    assert 1 not in result.states and 2 not in result.states and result.excluded == 2


def test_reward_and_theta_arguments(grid):
    reward = np.linspace(0, 1, 12)
    by_array = grid.solve(reward)
    by_list = grid.solve(list(reward))
    np.testing.assert_array_equal(by_array.values, by_list.values)
    with pytest.raises(ValueError, match=r"reward: shape \(5,\), expected \(12,\) or \(12, 4\)"):
        grid.solve(np.zeros(5))
    with pytest.raises(ValueError, match="features"):
        grid.solve(theta=[1.0])
    with pytest.raises(ValueError, match="tolerance"):
        grid.solve(tolerance=0.0)
    with pytest.raises(ValueError, match="eta"):
        grid.log_likelihood(DEMO, eta=float("nan"))


def test_threads_are_the_command_lines(cli, files):
    """`threads` is `--threads`: 0 is refused, by name; a small MDP solves on one thread
    whatever it says, so every count gives the command line's bits."""
    mdp_path, demo = files
    mdp = ai.Mdp.load(mdp_path)
    for call in (lambda: mdp.map_estimate(DEMO, threads=0),
                 lambda: mdp.posterior(DEMO, threads=0),
                 lambda: mdp.query_scores(DEMO, threads=0),
                 lambda: ai.Learner(mdp, DEMO, threads=0)):
        with pytest.raises(ValueError, match="threads: 0 is not in 1"):
            call()
    expected = cli("map", mdp_path, demo, "--threads", 2, "--json")
    for threads in (None, 1, 3):
        result = mdp.map_estimate(DEMO, threads=threads)
        np.testing.assert_array_equal(result.theta, f32(expected["theta"]))
