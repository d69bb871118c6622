"""Active learning for reward estimation in inverse reinforcement learning.

The module wraps the Rust core of active-irl (Lopes, Melo and Montesano, 2009): tabular MDPs
(:class:`Mdp`), their solution, the Boltzmann likelihood of a demonstration, the MAP reward,
the posterior (PolicyWalk, Algorithm 1, or the MAP plus local samples, Algorithm 2), the
query criteria, and the active loop as ask and tell (:class:`Learner`). Arrays go in and out
as numpy arrays; the core computes in float32.
"""

from ._native import (
    Iteration,
    Learner,
    MapResult,
    Mdp,
    PosteriorResult,
    QueryResult,
    SolveResult,
    __version__,
)

__all__ = [
    "Iteration",
    "Learner",
    "MapResult",
    "Mdp",
    "PosteriorResult",
    "QueryResult",
    "SolveResult",
    "__version__",
]
