"""Type stubs of the native module active_irl._native, re-exported by active_irl."""

from __future__ import annotations

import os
from typing import Any, Callable, Sequence, Tuple, Union, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Mdp",
    "Learner",
    "SolveResult",
    "MapResult",
    "PosteriorResult",
    "QueryResult",
    "Iteration",
    "__version__",
]

__version__: str

# Demo exists for type checkers only: import it under `if typing.TYPE_CHECKING:`.
Demo = Union[Sequence[Tuple[Union[int, str], Union[int, str]]], NDArray[np.integer[Any]]]
"""A demonstration: (state, action) pairs, each by index or name, or an (n, 2) integer array."""

_Path = Union[str, os.PathLike[str]]

@final
class Mdp:
    """A finite MDP: states, actions, transitions, discount, and optionally a reward, a grid and names."""

    @staticmethod
    def from_arrays(
        P: ArrayLike | Sequence[Any],
        R: ArrayLike | Sequence[Any] | None,
        gamma: float,
        *,
        actions: Sequence[str] | None = None,
        state_names: Sequence[str] | None = None,
    ) -> Mdp:
        """The MDP of P ((A, S, S), or A dense or scipy.sparse (S, S) matrices) and R ((S,), (S, A), (S, A, S), A (S, S) matrices, or None)."""
    @staticmethod
    def from_gymnasium(env: Any, gamma: float, *, actions: Sequence[str] | None = None) -> Mdp:
        """The MDP of a gymnasium toy-text environment's table env.unwrapped.P, its episode ends absorbing."""
    @staticmethod
    def gridworld(
        width: int,
        height: int,
        *,
        reward: str = "none",
        goal: tuple[int, int] | None = None,
        slip: float = 0.1,
        gamma: float = 0.95,
        seed: int = 0,
    ) -> Mdp:
        """A grid world as `active-irl gen gridworld` writes it; reward is none, random, goal or smooth."""
    @staticmethod
    def load(path: _Path) -> Mdp:
        """Reads an MDP file (active-irl/mdp-v1)."""
    def save(self, path: _Path) -> None:
        """Writes the MDP file (active-irl/mdp-v1, one line of JSON)."""
    @property
    def num_states(self) -> int:
        """The number of states S."""
    @property
    def num_actions(self) -> int:
        """The number of actions A."""
    @property
    def gamma(self) -> float:
        """The discount."""
    @property
    def actions(self) -> list[str]:
        """The action names."""
    @property
    def state_names(self) -> list[str] | None:
        """The state names, or None when the MDP has none."""
    @property
    def grid(self) -> tuple[int, int] | None:
        """The grid's (width, height), or None."""
    @property
    def reward(self) -> NDArray[np.float32] | None:
        """The reward, shape (S,) or (S, A), or None."""
    def transition_matrix(self) -> NDArray[np.float32]:
        """The transition probabilities as a dense (A, S, S) array."""
    def solve(
        self,
        reward: ArrayLike | None = None,
        *,
        theta: Sequence[float] | None = None,
        tolerance: float = 1e-5,
    ) -> SolveResult:
        """V*, Q* and the greedy policy of a reward, of theta over the features, or of the MDP's own reward."""
    def log_likelihood(
        self,
        demo: Demo,
        reward: ArrayLike | None = None,
        *,
        theta: Sequence[float] | None = None,
        eta: float = 5.0,
        tolerance: float = 1e-5,
    ) -> float:
        """The log-likelihood of a demonstration under the Boltzmann expert of confidence eta."""
    def map_estimate(
        self,
        demo: Demo,
        *,
        eta: float = 5.0,
        bounds: Sequence[float] = ...,
        model: str = "tabular",
        prior: str = "box",
        strength: float | None = None,
        prior_mean: Sequence[float] | None = None,
        prior_std: Sequence[float] | None = None,
        seed: int = 0,
        max_iterations: int = 200,
        tolerance: float = 1e-5,
        threads: int | None = None,
    ) -> MapResult:
        """The MAP reward of a demonstration (as `active-irl map`; bounds default to [0.0, 1.0]; threads: of the solves past 65,535 states, default the cores)."""
    def posterior(
        self,
        demo: Demo,
        *,
        algorithm: int | str | None = None,
        eta: float = 5.0,
        bounds: Sequence[float] = ...,
        samples: int = 100,
        seed: int = 0,
        model: str = "tabular",
        prior: str = "box",
        strength: float | None = None,
        prior_mean: Sequence[float] | None = None,
        prior_std: Sequence[float] | None = None,
        delta: float | None = None,
        burn_in: int = 500,
        thinning: int = 5,
        radius: float | None = None,
        proposal: str = "ball",
        bins: int = 10,
        max_iterations: int = 200,
        tolerance: float = 1e-5,
        threads: int | None = None,
    ) -> PosteriorResult:
        """The reward's posterior by Algorithm 1 or 2 (as `active-irl posterior`; bounds default to [0.0, 1.0])."""
    def query_scores(
        self,
        demo: Demo,
        *,
        criterion: str = "entropy",
        alpha: float = 0.95,
        count: int = 1,
        exclude_states: Sequence[int] = ...,
        epsilon: float = 0.1,
        start_states: Sequence[int] = ...,
        horizon: int = 1,
        algorithm: int | str | None = None,
        eta: float = 5.0,
        bounds: Sequence[float] = ...,
        samples: int = 100,
        seed: int = 0,
        model: str = "tabular",
        prior: str = "box",
        strength: float | None = None,
        prior_mean: Sequence[float] | None = None,
        prior_std: Sequence[float] | None = None,
        delta: float | None = None,
        burn_in: int = 500,
        thinning: int = 5,
        radius: float | None = None,
        proposal: str = "ball",
        bins: int = 10,
        max_iterations: int = 200,
        tolerance: float = 1e-5,
        threads: int | None = None,
    ) -> QueryResult:
        """The posterior, a criterion's score of every state and the count states it asks (as `active-irl query`)."""

@final
class Learner:
    """The active learner as ask and tell, with the defaults of `active-irl active`."""

    def __new__(
        cls,
        mdp: Mdp,
        demo: Demo | None = None,
        *,
        algorithm: int | str | None = None,
        criterion: str = "entropy",
        alpha: float = 0.95,
        queries: int = 1,
        exclude_states: Sequence[int] = ...,
        epsilon: float = 0.1,
        start_states: Sequence[int] = ...,
        horizon: int = 1,
        eta: float = 5.0,
        bounds: Sequence[float] = ...,
        model: str = "tabular",
        prior: str = "box",
        strength: float | None = None,
        prior_mean: Sequence[float] | None = None,
        prior_std: Sequence[float] | None = None,
        samples: int = 100,
        seed: int = 0,
        delta: float | None = None,
        burn_in: int = 500,
        thinning: int = 5,
        radius: float | None = None,
        proposal: str = "ball",
        bins: int = 10,
        keep_samples: bool = False,
        threads: int | None = None,
    ) -> Learner:
        """A learner of mdp's reward from demo (exclude_states defaults to [], bounds to [0.0, 1.0])."""
    def ask(self) -> list[int]:
        """The posterior step on the demonstration, then the states to ask."""
    def next_question(self) -> int | None:
        """The first unanswered question of the open batch, or None."""
    def tell(self, state: int | str, action: int | str) -> Iteration | None:
        """Records the expert's action in a state; returns the iteration this answer completes, else None."""
    def retract(self) -> tuple[int, int]:
        """Takes back the open batch's last answer and returns it as (state, action)."""
    def estimate(self) -> None:
        """One posterior step over the whole demonstration, without asking."""
    def finish(self) -> None:
        """The final estimate of a session: one posterior step over every answer told."""
    def run(self, expert: Callable[[int], int | str], iterations: int = 5) -> list[Iteration]:
        """Runs iterations with expert(state) answering, then finish(); returns their records."""
    @property
    def policy(self) -> NDArray[np.uint8]:
        """The learner's policy after the last posterior step, shape (S,)."""
    @property
    def theta(self) -> NDArray[np.float32]:
        """The reward parameters after the last posterior step (the MAP, or the chain's state)."""
    @property
    def history(self) -> list[Iteration]:
        """The completed iterations."""
    @property
    def demonstration(self) -> list[tuple[int, int]]:
        """The demonstration: the initial pairs and the completed batches' answers."""
    @property
    def queries(self) -> list[int]:
        """The last ask's questions."""
    @property
    def iteration(self) -> int:
        """The number of iterations asked so far."""
    @property
    def solves(self) -> int:
        """The MDP solves of every posterior step so far."""
    @property
    def mean_policy(self) -> NDArray[np.float32]:
        """The last posterior step's mean policy pi_D(x, a), shape (S, A)."""
    @property
    def entropy(self) -> NDArray[np.float32]:
        """The last posterior step's entropy Hbar(x), shape (S,)."""
    @property
    def scores(self) -> NDArray[np.float32]:
        """The criterion's scores of the last ask, shape (S,)."""
    @property
    def sample_thetas(self) -> NDArray[np.float32]:
        """The last posterior step's sample parameters, shape (N, P) (empty unless keep_samples=True)."""

@final
class SolveResult:
    """V*, Q* and the greedy policy of one reward, with how value iteration ended."""

    @property
    def values(self) -> NDArray[np.float32]:
        """V*, shape (S,)."""
    @property
    def q(self) -> NDArray[np.float32]:
        """Q*, shape (S, A)."""
    @property
    def policy(self) -> NDArray[np.uint8]:
        """The greedy policy, ties to the lowest action, shape (S,)."""
    @property
    def status(self) -> str:
        """converged, precision_floor or iteration_limit."""
    @property
    def error_bound(self) -> float:
        """A bound on max |V - V*|."""
    @property
    def iterations(self) -> int:
        """The value-iteration sweeps."""

@final
class MapResult:
    """The MAP reward by gradient ascent on the log-posterior."""

    @property
    def theta(self) -> NDArray[np.float32]:
        """The MAP parameters, shape (P,)."""
    @property
    def reward(self) -> NDArray[np.float32]:
        """The MAP's reward, shape (S,) or (S, A)."""
    @property
    def policy(self) -> NDArray[np.uint8]:
        """The MAP reward's greedy policy, shape (S,)."""
    @property
    def log_likelihood(self) -> float:
        """The demonstration's log-likelihood at the MAP."""
    @property
    def iterations(self) -> int:
        """The accepted ascent steps."""
    @property
    def status(self) -> str:
        """How the ascent ended: converged, policy_stable, stalled, iteration_limit or line_search_failed."""
    @property
    def solves(self) -> int:
        """The MDP solves."""

@final
class PosteriorResult:
    """The posterior of the reward given a demonstration, summarised."""

    @property
    def algorithm(self) -> int:
        """1 (PolicyWalk) or 2 (the MAP plus the local sampler)."""
    @property
    def samples(self) -> NDArray[np.float32]:
        """The samples' parameters, shape (N, P)."""
    @property
    def weights(self) -> NDArray[np.float32]:
        """The samples' normalised weights, shape (N,)."""
    @property
    def mean_reward(self) -> NDArray[np.float32]:
        """The posterior mean reward, shape (S,) or (S, A)."""
    @property
    def mean_policy(self) -> NDArray[np.float32]:
        """The posterior mean policy pi_D(x, a), shape (S, A)."""
    @property
    def policy_variance(self) -> NDArray[np.float32]:
        """The posterior variance of pi(x, a), shape (S, A)."""
    @property
    def entropy(self) -> NDArray[np.float32]:
        """The binned policy entropy Hbar(x), shape (S,)."""
    @property
    def query(self) -> int:
        """The state of largest Hbar, ties to the lowest."""
    @property
    def map_theta(self) -> NDArray[np.float32] | None:
        """The MAP parameters (Algorithm 2), else None."""
    @property
    def acceptance(self) -> float | None:
        """PolicyWalk's acceptance rate (Algorithm 1), else None."""
    @property
    def solves(self) -> int:
        """The MDP solves."""

@final
class QueryResult:
    """A criterion's scores on the posterior, and the states it asks."""

    @property
    def scores(self) -> NDArray[np.float32]:
        """The criterion's score of each state, shape (S,)."""
    @property
    def states(self) -> list[int]:
        """The states asked, distinct."""
    @property
    def learned_policy(self) -> NDArray[np.uint8]:
        """The learner's policy the criterion saw, shape (S,)."""
    @property
    def excluded(self) -> int:
        """The states never asked because the caller excluded them."""
    @property
    def uninformative(self) -> int:
        """The states never asked because no answer there can inform the posterior."""
    @property
    def posterior(self) -> PosteriorResult:
        """The posterior the criterion read."""

@final
class Iteration:
    """One completed iteration of the active loop."""

    @property
    def iteration(self) -> int:
        """The iteration's number, from 1."""
    @property
    def queries(self) -> list[int]:
        """The states asked."""
    @property
    def answers(self) -> list[int]:
        """The answers' actions, in the order told."""
    @property
    def demo_size(self) -> int:
        """The pairs the iteration's posterior step saw (before its answers)."""
    @property
    def solves(self) -> int:
        """The MDP solves of the iteration's posterior step."""
    @property
    def max_entropy(self) -> float:
        """The largest Hbar of the iteration's posterior."""
    @property
    def acceptance(self) -> float:
        """PolicyWalk's acceptance (0 for Algorithm 2)."""
