"""Finite-horizon Dec-POMDP planners (ALGORITHMS.md section 7).

Every planner takes ``(model, horizon, *, seed, time_limit, ...)`` and returns a
:class:`PlanResult`; all randomness comes from ``numpy.random.default_rng(seed)``. A planner
checks the clock inside its loops; when ``time_limit`` (seconds) runs out it stops and
returns the best policy found so far with ``finished=False`` ("did not finish").

One module a concept; imports run down this list:

- :mod:`.forward`: policies of observation histories, the forward pass over
  ``(state, joint history)`` particles, the exact (and sampled) value of a joint policy,
  :class:`PlanResult`, :class:`Clock`.
- :mod:`.best_response`: one agent's exact best response to the others' policies.
- :mod:`.brute`: :func:`brute_force`, the optimum by enumeration (tiny problems only).
- :mod:`.jesp`: :func:`jesp`, joint equilibrium search.
- :mod:`.diceps`: :func:`diceps`, direct cross-entropy policy search.
- :mod:`.memoryless`: :func:`memoryless_value`, the exact value of a memoryless
  stochastic policy (what the learners learn).
- :mod:`.bayesian_game`: two-agent collaborative Bayesian games and their solvers (exact
  branch and bound, alternating maximisation, best-first ranking).
- :mod:`.heuristics`: Q_MDP, Q_POMDP and Q_BG, the BG payoffs of GMAA*.
- :mod:`.partial_policy`: GMAA*'s nodes (partial joint policies), their stages, Bayesian
  games and lossless clustering, and the histories behind each stage's types.
- :mod:`.gmaa`: :func:`gmaa`, GMAA* and GMAA*-ICE.
- :mod:`.policy_file`: a joint policy of observation histories as a JSON file.

:func:`solve` runs a planner by name with its default settings.
"""

from __future__ import annotations

from shapeform.decpomdp.model import DecPOMDP
from shapeform.decpomdp.planners.best_response import best_response
from shapeform.decpomdp.planners.brute import BRUTE_BATCH, TABLE_LIMIT, brute_force
from shapeform.decpomdp.planners.diceps import DicepsConfig, diceps
from shapeform.decpomdp.planners.forward import (
    Clock,
    Fill,
    History,
    JointPolicy,
    OutOfTime,
    PlanResult,
    all_histories,
    evaluate_policy,
)
from shapeform.decpomdp.planners.gmaa import BG_SOLVERS, GMAA_SOLVERS, gmaa
from shapeform.decpomdp.planners.heuristics import HEURISTICS
from shapeform.decpomdp.planners.jesp import IMPROVEMENT_TOL, jesp
from shapeform.decpomdp.planners.memoryless import memoryless_value
from shapeform.errors import ShapeformError

__all__ = [
    "ALL_SOLVERS",
    "BG_SOLVERS",
    "BRUTE_BATCH",
    "GMAA_SOLVERS",
    "HEURISTICS",
    "IMPROVEMENT_TOL",
    "SOLVERS",
    "TABLE_LIMIT",
    "Clock",
    "DicepsConfig",
    "Fill",
    "History",
    "JointPolicy",
    "OutOfTime",
    "PlanResult",
    "all_histories",
    "best_response",
    "brute_force",
    "diceps",
    "evaluate_policy",
    "gmaa",
    "jesp",
    "memoryless_value",
    "solve",
]

SOLVERS = ("brute", "jesp", "diceps")
"""The planners of the first comparison (the study's default columns before GMAA*)."""
ALL_SOLVERS = (*SOLVERS, *GMAA_SOLVERS)
"""Every planner :func:`solve` runs by name."""


def solve(model: DecPOMDP, solver: str, horizon: int, *, seed: int = 0,
          time_limit: float | None = None, discount: float | None = None,
          heuristic: str = "qbg", bg_solver: str = "exact", restarts: int = 10,
          progress=None, deepen: bool = True, seeds: tuple = (),
          decompose: bool = False) -> PlanResult:
    """Run planner ``solver`` (brute|jesp|diceps|gmaa|gmaa-ice) on ``model``; ``heuristic``,
    ``bg_solver``, ``restarts``, ``progress``, ``deepen``, ``seeds`` and ``decompose`` are GMAA*'s
    (:func:`gmaa`), the other planners run with their default settings."""
    if solver in GMAA_SOLVERS:
        return gmaa(model, horizon, solver=solver, heuristic=heuristic, bg_solver=bg_solver,
                    restarts=restarts, seed=seed, time_limit=time_limit, discount=discount,
                    progress=progress, deepen=deepen, seeds=seeds, decompose=decompose)
    if solver == "brute":
        return brute_force(model, horizon, seed=seed, time_limit=time_limit, discount=discount)
    if solver == "jesp":
        return jesp(model, horizon, seed=seed, time_limit=time_limit, discount=discount)
    if solver == "diceps":
        return diceps(model, horizon, seed=seed, time_limit=time_limit, discount=discount)
    raise ShapeformError(f"unknown solver {solver!r} (use {'|'.join(ALL_SOLVERS)})")
