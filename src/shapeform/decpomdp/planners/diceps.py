"""DICEPS, direct cross-entropy policy search (Oliehoek, Kooij & Vlassis, Informatica 2008;
ALGORITHMS.md section 7).

Keeps for every agent and history a distribution over actions, uniform at first. Each
iteration draws ``N`` joint policies from it (:func:`_draw`), evaluates them (exactly, or
by ``N_e`` simulated episodes), keeps the best ``N_b`` (the elite) and moves each
distribution by learning rate ``alpha`` toward the elite's action frequencies
(:func:`_move_toward_elite`). :class:`DicepsConfig` holds the settings, with the published
defaults. All randomness (the drawn actions and the simulated episodes) comes from
``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shapeform.decpomdp.model import DecPOMDP
from shapeform.decpomdp.planners.forward import (
    Clock,
    Fill,
    Forward,
    History,
    JointPolicy,
    OutOfTime,
    PlanResult,
    exact_value,
    sampled_value,
)
from shapeform.errors import ShapeformError

ActionDists = list[dict[History, np.ndarray]]
"""Per agent, the action distribution of each history that has one (others: uniform)."""
Drawn = tuple[float, JointPolicy, list[Fill | None]]
"""A drawn joint policy: its score, its (lazily filled) tables and their fills."""


@dataclass(frozen=True)
class DicepsConfig:
    """DICEPS settings; defaults are the published ones (Oliehoek, Kooij & Vlassis 2008)."""

    n_samples: int = 50
    """N: joint policies drawn per iteration."""
    n_best: int = 10
    """N_b: the elite kept per iteration."""
    alpha: float = 0.3
    """Learning rate toward the elite's action frequencies."""
    iterations: int = 50
    restarts: int = 10
    evaluation: str = "exact"
    """'exact' or 'sampled' (mean return of ``n_eval`` simulated episodes)."""
    n_eval: int = 100
    """N_e: simulations per policy for sampled evaluation."""


@dataclass
class _Search:
    """One DICEPS run: its fixed parts and what it has found so far (kept when the time
    limit stops it)."""

    fw: Forward
    config: DicepsConfig
    rng: np.random.Generator
    clock: Clock
    best_score: float = -math.inf
    best_value: float = -math.inf
    """The exact value of the best-scoring policy."""
    best_policy: JointPolicy | None = None
    restart_best: list[float] = field(default_factory=list)
    evaluations: int = 0


def diceps(model: DecPOMDP, horizon: int, *, seed: int = 0, time_limit: float | None = None,
           config: DicepsConfig = DicepsConfig(), discount: float | None = None) -> PlanResult:
    """Direct cross-entropy policy search (Oliehoek, Kooij & Vlassis, Informatica 2008).

    Keeps for every agent and history a distribution over actions, uniform at first. Each
    iteration draws ``N`` joint policies from it, evaluates them, keeps the best ``N_b`` and
    moves each distribution by ``alpha`` toward the elite's action frequencies.

    Policies are drawn lazily (a history's action is drawn when it is first reached). For a
    history that some elite members never reached, those members count with the current
    distribution (the expectation of the action they would have drawn), so histories no
    elite reached keep their distribution. The returned value is the exact value of the best
    policy drawn (with sampled evaluation, the best by its sampled estimate).
    """
    if config.evaluation not in ("exact", "sampled"):
        raise ShapeformError(f"unknown DICEPS evaluation {config.evaluation!r}")
    if not 1 <= config.n_best <= config.n_samples:
        raise ShapeformError("DICEPS needs 1 <= N_b <= N")
    clock = Clock(time_limit)
    search = _Search(Forward(model, horizon, discount), config, np.random.default_rng(seed),
                     clock)
    finished = True
    try:
        for _ in range(config.restarts):
            _restart(search)
    except OutOfTime:
        finished = False
    return PlanResult("diceps", horizon, search.best_value, search.best_policy,
                      clock.elapsed(), finished,
                      {"restart_best": search.restart_best,
                       "evaluations": search.evaluations,
                       "config": config.__dict__.copy()})


def _restart(search: _Search) -> None:
    """``config.iterations`` iterations from uniform distributions; records the best score."""
    fw, config = search.fw, search.config
    uniform = [np.full(int(a), 1.0 / int(a)) for a in fw.n_act]
    dists: ActionDists = [{} for _ in range(fw.n)]
    restart_best = -math.inf
    for _ in range(config.iterations):
        snapshot = [dict(d) for d in dists]
        drawn = _draw(search, snapshot)
        drawn.sort(key=lambda d: -d[0])
        elite = drawn[: config.n_best]
        _keep_best(search, elite[0])
        restart_best = max(restart_best, elite[0][0])
        _move_toward_elite(dists, snapshot, elite, uniform, config)
    search.restart_best.append(restart_best)


def _draw(search: _Search, dists: ActionDists) -> list[Drawn]:
    """``N`` joint policies drawn (lazily) from ``dists``, each with its score."""
    fw, config = search.fw, search.config
    drawn = []
    for _ in range(config.n_samples):
        search.clock.check()
        policy: JointPolicy = [{} for _ in range(fw.n)]
        fills: list[Fill | None] = [_sampler(search, dists[i], i) for i in range(fw.n)]
        if config.evaluation == "exact":
            score = exact_value(fw, policy, fills)
        else:
            score = sampled_value(fw, policy, fills, config.n_eval, search.rng)
        search.evaluations += 1
        drawn.append((score, policy, fills))
    return drawn


def _sampler(search: _Search, dist: dict[History, np.ndarray], i: int) -> Fill:
    """Agent ``i``'s fill: a history's action drawn from ``dist`` (uniform if absent)."""
    n_a = int(search.fw.n_act[i])
    rng = search.rng

    def fill(key: History) -> int:
        p = dist.get(key)
        if p is None:
            return int(rng.integers(n_a))
        u = rng.random()
        for a, pa in enumerate(p.tolist()):
            u -= pa
            if u < 0:
                return a
        return n_a - 1

    return fill


def _keep_best(search: _Search, top: Drawn) -> None:
    """Keep the iteration's best policy if it beats the best so far (with sampled
    evaluation, its exact value is computed now)."""
    score, policy, fills = top
    if score > search.best_score:
        value = score if search.config.evaluation == "exact" else exact_value(
            search.fw, policy, fills, search.clock)
        search.best_score, search.best_value = score, value
        search.best_policy = [dict(p) for p in policy]


def _move_toward_elite(dists: ActionDists, snapshot: ActionDists, elite: list[Drawn],
                       uniform: list[np.ndarray], config: DicepsConfig) -> None:
    """The cross-entropy step: ``dists[i][h] = (1 - alpha) * old + alpha * target`` for
    every history an elite member reached, ``old`` from ``snapshot`` and ``target`` the
    elite's action frequencies, members that never reached ``h`` counting as ``old``."""
    for i in range(len(dists)):
        keys = set().union(*(p[i].keys() for _, p, _ in elite))
        for key in keys:
            old = snapshot[i].get(key, uniform[i])
            counts = np.zeros_like(old)
            missing = 0
            for _, p, _ in elite:
                a = p[i].get(key)
                if a is None:
                    missing += 1
                else:
                    counts[a] += 1
            target = (counts + missing * old) / config.n_best
            dists[i][key] = (1 - config.alpha) * old + config.alpha * target
