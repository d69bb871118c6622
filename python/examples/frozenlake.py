"""An active session on gymnasium's FrozenLake (4 x 4, slippery) with a simulated expert.

The expert acts optimally for the environment's own reward (the greedy policy of its Q*).
The learner starts from three of the expert's pairs, asks one state an iteration by the
entropy criterion (Algorithm 2: the MAP reward plus local samples), and after each
iteration this prints the demonstration size its estimate used and the policy error of that
estimate: the fraction of states where the learner's action is not optimal under the true
reward. `finish()` makes the final estimate, over every answer.

    python python/examples/frozenlake.py [--iterations N] [--seed S] [--plot errors.png]

The plot needs matplotlib; without it the session runs and says so on stderr.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
import numpy as np

from active_irl import Learner, Mdp

ACTIONS = ["left", "down", "right", "up"]  # FrozenLake's actions 0 to 3


def policy_error(q: np.ndarray, policy: np.ndarray) -> float:
    """The fraction of states where `policy`'s action is not optimal under `q`."""
    chosen = q[np.arange(len(policy)), policy]
    return float(np.mean(chosen < q.max(axis=1) - 1e-6))


def absorbing_states(mdp: Mdp) -> list[int]:
    """The states every action of which stays put: FrozenLake's holes and its goal."""
    p = mdp.transition_matrix()
    return [x for x in range(mdp.num_states) if np.all(p[:, x, x] == 1.0)]


def plot(path: str, sizes: list[int], errors: list[float]) -> None:
    """Policy error against demonstration size, as a PNG at `path`."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print(
            f"frozenlake.py: matplotlib is not installed; {path} not written",
            file=sys.stderr,
        )
        return
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(sizes, errors, marker="o", drawstyle="steps-post")
    ax.set_xlabel("demonstration size (pairs)")
    ax.set_ylabel("policy error")
    ax.set_ylim(bottom=0)
    ax.set_title("FrozenLake 4x4, entropy queries (Algorithm 2)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"plot: {path}")


def main() -> int:
    parser = argparse.ArgumentParser(
        description="An active session on FrozenLake 4x4 with a simulated expert."
    )
    parser.add_argument("--iterations", type=int, default=10, help="iterations (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="the learner's seed (default 0)")
    parser.add_argument("--plot", metavar="PATH", help="write the error curve to this PNG")
    args = parser.parse_args()

    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    mdp = Mdp.from_gymnasium(env, gamma=0.95, actions=ACTIONS)
    truth = mdp.solve()
    expert = truth.policy  # the expert answers with the optimal action
    q = truth.q

    # Where the episode ends every action is alike, so there is nothing to ask: leave the
    # holes and the goal out of the questions.
    absorbing = absorbing_states(mdp)
    demo = [(x, int(expert[x])) for x in (0, 1, 2)]  # the expert's actions on the top row
    learner = Learner(
        mdp,
        demo,
        algorithm=2,
        criterion="entropy",
        queries=1,
        eta=20.0,
        samples=30,
        seed=args.seed,
        exclude_states=absorbing,
    )
    print(
        f"FrozenLake-v1 4x4 slippery: {mdp.num_states} states, {mdp.num_actions} actions, "
        f"gamma {mdp.gamma:.2f}; states never asked (holes, goal): {absorbing}"
    )
    print("initial demonstration: " + ", ".join(f"{x} ({ACTIONS[a]})" for x, a in demo))
    print("iteration  asked (answer)       demo size  policy error")

    sizes: list[int] = []
    errors: list[float] = []
    for _ in range(args.iterations):
        asked = learner.ask()
        error = policy_error(q, learner.policy)  # the estimate this ask made
        record = None
        for x in asked:
            record = learner.tell(x, int(expert[x]))
        assert record is not None  # the last answer completes the batch
        answers = ", ".join(f"{x} ({ACTIONS[a]})" for x, a in zip(record.queries, record.answers))
        print(f"{record.iteration:9d}  {answers:<20} {record.demo_size:9d}  {error:12.3f}")
        sizes.append(record.demo_size)
        errors.append(error)

    learner.finish()
    final = policy_error(q, learner.policy)
    size = len(learner.demonstration)
    print(f"{'final':>9}  {'':<20} {size:9d}  {final:12.3f}")
    print(f"MDP solves: {learner.solves}")
    sizes.append(size)
    errors.append(final)

    if args.plot:
        plot(args.plot, sizes, errors)
    return 0


if __name__ == "__main__":
    sys.exit(main())
