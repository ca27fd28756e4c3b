"""JESP, joint equilibrium search for policies (Nair et al., IJCAI 2003; ALGORITHMS.md
section 7).

From a random joint policy, agents in turn replace their policy by an exact best response
to the others' fixed policies (:mod:`.best_response`), until a full round improves the
value by no more than ``IMPROVEMENT_TOL``: a Nash equilibrium, which may be a local
optimum (as on DecTiger). The best of several random restarts is returned. All randomness
(the lazily drawn actions of the random starting policies) comes from
``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math

import numpy as np

from shapeform.decpomdp.model import DecPOMDP
from shapeform.decpomdp.planners.best_response import (
    best_response_dp,
    best_response_exhaustive,
)
from shapeform.decpomdp.planners.forward import (
    Clock,
    Fill,
    Forward,
    JointPolicy,
    OutOfTime,
    PlanResult,
    exact_value,
)
from shapeform.errors import ShapeformError

IMPROVEMENT_TOL = 1e-9
"""JESP stops when a full round of best responses improves the value by no more than this."""


def jesp(model: DecPOMDP, horizon: int, *, seed: int = 0, time_limit: float | None = None,
         restarts: int = 10, response: str = "dp", discount: float | None = None,
         initial: JointPolicy | None = None) -> PlanResult:
    """Joint equilibrium search for policies (Nair et al., IJCAI 2003).

    From a random joint policy (each history's action uniform, drawn lazily from the seeded
    generator; or ``initial`` for the first restart) agents in turn replace their policy by
    an exact best response to the others' (``response="dp"``: dynamic programming over
    histories; ``"exhaustive"``: enumerate the agent's policies, tiny problems only) until a
    full round improves the value by at most ``IMPROVEMENT_TOL``: a Nash equilibrium, which
    may be a local optimum. Best of ``restarts`` runs.
    """
    if response not in ("dp", "exhaustive"):
        raise ShapeformError(f"unknown JESP best response {response!r} (use dp|exhaustive)")
    clock = Clock(time_limit)
    fw = Forward(model, horizon, discount)
    rng = np.random.default_rng(seed)
    best = _Best()
    runs: list[dict] = []
    finished = True
    try:
        for r in range(restarts):
            fills: list[Fill | None] = [_random_fill(rng, int(a)) for a in fw.n_act]
            if r == 0 and initial is not None:
                policy = [dict(p) for p in initial]
            else:
                policy = [{} for _ in range(fw.n)]
            value = exact_value(fw, policy, fills, clock)
            run = {"initial_value": value, "rounds": 0}
            runs.append(run)
            best.offer(value, policy)
            run["value"] = _rounds(fw, policy, value, fills, response, clock, run, best)
    except OutOfTime:
        finished = False
    return PlanResult("jesp", horizon, best.value, best.policy, clock.elapsed(), finished,
                      {"restarts": runs, "response": response})


class _Best:
    """The best joint policy seen so far (a copy) and its value."""

    def __init__(self) -> None:
        self.value = -math.inf
        self.policy: JointPolicy | None = None

    def offer(self, value: float, policy: JointPolicy) -> None:
        if value > self.value:
            self.value, self.policy = value, [dict(p) for p in policy]


def _rounds(fw: Forward, policy: JointPolicy, value: float, fills: list[Fill | None],
            response: str, clock: Clock, run: dict, best: _Best) -> float:
    """Best-response rounds on ``policy`` (changed in place), from its ``value``, until
    every agent in turn has failed to improve it; counts ``run["rounds"]``, offers every
    policy to ``best`` and returns the final value."""
    respond = best_response_dp if response == "dp" else best_response_exhaustive
    stalled = 0
    while stalled < fw.n:
        run["rounds"] += 1
        for i in range(fw.n):
            v, table = respond(fw, policy, i, fills, clock)
            if v > value + IMPROVEMENT_TOL:
                policy[i] = {**policy[i], **table}
                value = v
                stalled = 0
            else:
                stalled += 1
            best.offer(value, policy)
            if stalled >= fw.n:
                break
    return value


def _random_fill(rng: np.random.Generator, n_actions: int) -> Fill:
    """A lazy policy's fill: a history's action uniform over ``n_actions``, drawn from ``rng``."""
    return lambda key: int(rng.integers(n_actions))
