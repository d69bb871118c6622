"""V* against pymdptoolbox's examples solved exactly, random MDPs against a numpy policy
iteration, gymnasium's toy-text environments, and the interpreter lock released."""

import threading
import time

import gymnasium as gym
import mdptoolbox.example
import mdptoolbox.mdp
import numpy as np
import pytest

import active_irl as ai
from conftest import random_mdp


def policy_iteration(P, R, gamma):
    """Exact V* and Q* of an (A, S, S) kernel and an (S, A) reward, in float64."""
    A, S, _ = P.shape
    policy = np.zeros(S, dtype=int)
    while True:
        P_pi = P[policy, np.arange(S)]
        r_pi = R[np.arange(S), policy]
        V = np.linalg.solve(np.eye(S) - gamma * P_pi, r_pi)
        Q = R + gamma * np.einsum("axy,y->xa", P, V)
        better = Q.argmax(axis=1)
        improve = Q[np.arange(S), better] > Q[np.arange(S), policy] + 1e-12
        if not improve.any():
            return V, Q
        policy = np.where(improve, better, policy)


def check_optimal(result, V, Q, gamma):
    """Values within the solve's error bound (plus float32 rounding) and a greedy policy."""
    scale = max(1.0, np.abs(V).max())
    np.testing.assert_allclose(result.values, V, atol=result.error_bound + 1e-5 * scale)
    chosen = Q[np.arange(len(V)), result.policy.astype(int)]
    assert np.all(chosen >= Q.max(axis=1) - 1e-4 * scale)


@pytest.mark.parametrize("example", ["forest", "small"])
def test_pymdptoolbox_examples(example):
    P, R = getattr(mdptoolbox.example, example)()
    exact = mdptoolbox.mdp.PolicyIteration(P, R, 0.9, eval_type=0)
    exact.run()
    result = ai.Mdp.from_arrays(P, R, 0.9).solve()
    assert result.status in ("converged", "precision_floor")
    np.testing.assert_allclose(result.values, exact.V, rtol=1e-5)
    assert tuple(result.policy) == tuple(exact.policy)


def test_pymdptoolbox_sparse_forest():
    P, R = mdptoolbox.example.forest(S=30, is_sparse=True)
    exact = mdptoolbox.mdp.PolicyIteration(P, R, 0.95, eval_type=0)
    exact.run()
    result = ai.Mdp.from_arrays(P, R, 0.95).solve()
    np.testing.assert_allclose(result.values, exact.V, rtol=1e-4)


@pytest.mark.parametrize("seed", range(5))
def test_random_mdps_against_policy_iteration(seed):
    rng = np.random.default_rng(seed)
    P, R = random_mdp(rng, 40, 4, successors=int(rng.integers(1, 6)))
    gamma = float(rng.uniform(0.5, 0.97))
    mdp = ai.Mdp.from_arrays(P, R, gamma)
    V, Q = policy_iteration(P, R, gamma)
    check_optimal(mdp.solve(), V, Q, gamma)
    # The reward given to solve overrides the file's.
    R2 = rng.uniform(size=40)
    V2, Q2 = policy_iteration(P, np.repeat(R2[:, None], 4, axis=1), gamma)
    check_optimal(mdp.solve(R2), V2, Q2, gamma)


def latest(name):
    """`name` with its version, or the newest registered version of `name`."""
    if "-v" in name:
        return name
    versions = [spec.version for key, spec in gym.registry.items() if spec.name == name]
    return f"{name}-v{max(v for v in versions if v is not None)}"


def gym_reference(env, gamma):
    """V*, Q* of a toy-text table with every terminal state absorbing, in float64."""
    table = env.unwrapped.P
    S, A = env.observation_space.n, env.action_space.n
    terminal = {y for s in table for a in table[s] for (_, y, _, d) in table[s][a] if d}
    P = np.zeros((A, S, S))
    R = np.zeros((S, A))
    for s in range(S):
        for a in range(A):
            if s in terminal:
                P[a, s, s] = 1.0
                continue
            for p, y, r, _ in table[s][a]:
                P[a, s, y] += p
                R[s, a] += p * r
    return policy_iteration(P, R, gamma)


@pytest.mark.parametrize("name, kwargs", [("FrozenLake-v1", {}),
                                          ("FrozenLake-v1", {"map_name": "8x8"}),
                                          ("Taxi", {}), ("CliffWalking", {})])
def test_gymnasium_optimal_policies(name, kwargs):
    env = gym.make(latest(name), **kwargs)
    mdp = ai.Mdp.from_gymnasium(env, 0.95)
    assert (mdp.num_states, mdp.num_actions) == (env.observation_space.n, env.action_space.n)
    V, Q = gym_reference(env, 0.95)
    check_optimal(mdp.solve(tolerance=1e-6), V, Q, 0.95)


def test_frozenlake_policy_reaches_the_goal():
    env = gym.make("FrozenLake-v1", is_slippery=False)
    policy = ai.Mdp.from_gymnasium(env, 0.9).solve().policy
    state, _ = env.reset(seed=0)
    for _ in range(20):
        state, reward, done, _, _ = env.step(int(policy[state]))
        if done:
            break
    assert reward == 1.0


def timed_solve(mdp, spans):
    """One solve, its start and end (perf_counter) appended to `spans`."""
    start = time.perf_counter()
    mdp.solve()
    spans.append((start, time.perf_counter()))


def test_a_solve_releases_the_interpreter():
    """The main thread runs Python in the middle of another thread's solve: it could not if
    the solve held the interpreter lock (only the order of the time stamps is checked)."""
    mdp = ai.Mdp.gridworld(200, 200, reward="random", gamma=0.99)
    spans, stamps = [], []
    worker = threading.Thread(target=timed_solve, args=(mdp, spans))
    worker.start()
    while worker.is_alive():
        stamps.append(time.perf_counter())
        time.sleep(0.0005)
    worker.join()
    (start, end), = spans
    middle = (start + 0.25 * (end - start), start + 0.75 * (end - start))
    assert any(middle[0] < t < middle[1] for t in stamps)


def test_two_threads_solve_at_once():
    """Two threads' solves overlap in time (they would run one after the other if a solve
    held the interpreter lock)."""
    mdp = ai.Mdp.gridworld(200, 200, reward="random", gamma=0.99)
    spans = []
    threads = [threading.Thread(target=timed_solve, args=(mdp, spans)) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    (a0, a1), (b0, b1) = spans
    overlap = min(a1, b1) - max(a0, b0)
    assert overlap > 0.5 * min(a1 - a0, b1 - b0)


def test_mdps_past_65535_states(tmp_path, cli):
    """A 300 x 300 grid world (90,000 states: 32-bit state indices) solves as the command
    line solves its file, and a scipy.sparse MDP of 70,000 states solves to its bound."""
    grid = ai.Mdp.gridworld(300, 300, reward="goal", goal=(200, 120))
    assert grid.num_states == 90_000
    result = grid.solve()
    grid.save(tmp_path / "grid.mdp.json")
    # One thread: the core's sweep (more threads give other bits within the tolerance).
    ours = cli("solve", tmp_path / "grid.mdp.json", "--json", "--threads", 1)
    np.testing.assert_array_equal(result.values, np.array(ours["values"], dtype=np.float32))
    assert result.iterations == ours["iterations"]

    # Pairs past 65,535: the Boltzmann log-likelihood from Q at those very states (a random
    # reward, so that a state cut to 16 bits would give another value).
    noisy = ai.Mdp.gridworld(300, 300, reward="random", seed=1)
    q = 5.0 * noisy.solve(tolerance=1e-6).q.astype(np.float64).reshape(90_000, 4)
    pairs = [(70_000, 0), (89_999, 2), (65_536, 1)]

    def from_q(states):
        rows = q[[states(x) for x, _ in pairs]]
        top = rows.max(axis=1, keepdims=True)
        log_z = top[:, 0] + np.log(np.exp(rows - top).sum(axis=1))
        return float(sum(rows[k, a] - log_z[k] for k, (_, a) in enumerate(pairs)))

    assert abs(from_q(lambda x: x) - from_q(lambda x: x % 65_536)) > 1e-2
    got = noisy.log_likelihood(pairs, eta=5.0, tolerance=1e-6)
    assert got == pytest.approx(from_q(lambda x: x), abs=1e-3)

    import scipy.sparse as sp

    S = 70_000
    rng = np.random.default_rng(7)
    # Each action moves to the next state or to a random one: a chain with shortcuts.
    kernels = []
    for _ in range(2):
        rows = np.repeat(np.arange(S), 2)
        cols = np.stack([(np.arange(S) + 1) % S, rng.integers(0, S, size=S)], axis=1).ravel()
        kernels.append(sp.csr_matrix((np.full(2 * S, 0.5), (rows, cols)), shape=(S, S)))
    reward = rng.uniform(size=S)
    mdp = ai.Mdp.from_arrays(kernels, reward, 0.9)
    solved = mdp.solve()
    assert solved.values.shape == (S,)
    # One Bellman backup of the values moves them by no more than the bound allows.
    backup = reward + 0.9 * np.max([k @ solved.values for k in kernels], axis=0)
    assert np.abs(backup - solved.values).max() <= solved.error_bound * 0.1 / 0.9 + 1e-5
