"""CONJPOMDP (ALGORITHMS.md section 3): the ascent's state and one iteration of it.

``AscentState`` is one conjugate-gradient ascent: the point ``theta``, the last gradient
``g``, the direction ``h``, each table's last line-search step length, each table's
``g . g`` and the training steps per goal at the point. ``start`` makes its first estimate
(``g = h = GRAD(theta)``); ``conjpomdp_step`` does one iteration for a block of the
schedule's tables: GSEARCH along ``h`` restricted to the block, ``Delta = GRAD(theta)`` at
the chosen point, then the Polak-Ribiere update of ``g`` and ``h``. The learner around it
(``shapeform.learn.ascent``) says which blocks, how long each estimate is
(``shapeform.learn.tschedule``) and when an ascent starts over
(``shapeform.learn.restarts``).

Random streams: estimate ``e`` of line search ``k`` in iteration ``it`` draws from the
chains of key ``(it, k, e)``; ``e = 0`` is the estimate at the point the search chose and
the probes are ``e = 1`` (all of them, with common random numbers) or ``e = 1, 2, ...``.
The first estimate of an ascent that began after iteration ``i`` draws ``(i, 0, attempt)``.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shapeform.learn.config import GpomdpConfig
from shapeform.learn.gpomdp import Estimate, dot
from shapeform.learn.gsearch import Probe, SearchResult, gsearch, polak_ribiere

SEARCH_KEYS = ("theta", "g", "h", "step_len", "last_gg", "steps_per_goal")
"""The checkpoint arrays of an ascent's search state (also saved as ``saved_<key>``)."""

EstimateFn = Callable[[np.ndarray, int, tuple[int, ...], "np.ndarray | None"], Estimate]
"""``estimate(theta, n_steps, key, direction)``: a GPOMDP estimate (``GpomdpEstimator``)."""


@dataclass
class AscentState:
    """One CONJPOMDP ascent over ``tables`` tables (float64[tables, N_OBS, 5] each)."""

    theta: np.ndarray
    g: np.ndarray
    h: np.ndarray
    step_len: np.ndarray     # float64[tables]: each table's last step length
    last_gg: np.ndarray      # float64[tables]: g_i . g_i at the current point
    steps_per_goal: float = math.nan
    started: bool = False    # the first estimate is made (g and h hold it)

    @classmethod
    def fresh(cls, theta: np.ndarray, step0: float) -> AscentState:
        """An ascent at ``theta``, not started: no gradient yet, every step length step0."""
        tables = theta.shape[0]
        return cls(theta, np.zeros(theta.shape), np.zeros(theta.shape),
                   np.full(tables, float(step0)), np.full(tables, math.inf))

    def arrays(self) -> dict[str, np.ndarray]:
        """The search state as copies, under ``SEARCH_KEYS``."""
        return {"theta": self.theta.copy(), "g": self.g.copy(), "h": self.h.copy(),
                "step_len": self.step_len.copy(), "last_gg": self.last_gg.copy(),
                "steps_per_goal": np.array(self.steps_per_goal)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str = "",
                    started: bool = True) -> AscentState:
        """The state ``arrays`` holds under ``prefix + SEARCH_KEYS`` (copied as float64)."""
        theta, g, h, step_len, last_gg = (np.asarray(arrays[prefix + k], dtype=np.float64).copy()
                                          for k in SEARCH_KEYS[:5])
        return cls(theta, g, h, step_len, last_gg,
                   float(arrays[prefix + "steps_per_goal"]), started)


def point(theta0: np.ndarray, s: float, direction: np.ndarray, limit: float) -> np.ndarray:
    """``theta0 + s d``; with ``limit > 0`` (``theta_range``) every row lifted to within
    ``limit`` of its largest entry (so no action's probability falls below about
    ``exp(-limit) / 5``: a group cannot freeze for long in a configuration where every
    agent's policy says wait)."""
    theta = theta0 + s * direction
    if limit > 0:
        theta = np.maximum(theta, theta.max(axis=-1, keepdims=True) - limit)
    return theta


def held(direction: np.ndarray, theta: np.ndarray, limit: float) -> np.ndarray:
    """``direction`` without the entries that the floor of range ``limit`` holds at
    ``theta`` (``floor_mask``): each row's largest entries where it is positive and the
    entries at the floor where it is negative, what the box ``[top - limit, top]`` around
    the row would clip. In a saturated row raising the largest changes no probability (the
    floor lifts the rest with it), yet its gradient would set the step's scale."""
    top = theta.max(axis=-1, keepdims=True)
    tol = 1e-9 * np.maximum(1.0, np.abs(top))
    out = (((theta >= top - tol) & (direction > 0))
           | ((theta <= top - limit + tol) & (direction < 0)))
    return np.where(out, 0.0, direction)


def start(ascent: AscentState, config: GpomdpConfig, estimate: EstimateFn, first: int,
          goals: float) -> None:
    """CONJPOMDP's ``g = GRAD(theta); h = g``: the first estimate at ``ascent.theta``, of
    ``estimate_steps`` (fixed T) or from ``t_min`` growing until it sees ``goals`` goals
    (or reaches ``t_max``); ``first``: the iteration before the ascent's first."""
    n_steps = int(config.estimate_steps or config.t_min)
    attempt = 0
    while True:
        est = estimate(ascent.theta, n_steps, (first, 0, attempt), None)
        if config.estimate_steps or est.goals >= goals or n_steps >= config.t_max:
            break
        factor = 4.0 if est.goals == 0 else goals / est.goals * 1.2
        n_steps = int(min(config.t_max, max(2 * n_steps, n_steps * factor)))
        attempt += 1
    ascent.g = est.grad.copy()
    ascent.h = est.grad.copy()
    ascent.steps_per_goal = est.steps_per_goal
    ascent.last_gg = np.array([dot(g, g) for g in ascent.g])
    ascent.started = True


@dataclass(frozen=True)
class Search:
    """What one CONJPOMDP iteration takes besides the ascent: the learner's settings, its
    estimates, the key ``(it, k)`` of this search, the goals an estimate aims for and the
    least T (``shrink_probes``), the parameter range of a point (``theta_range``, or
    ``polish_range`` while polishing), and the tables whose ``g``, ``h`` the estimate at
    the chosen point refreshes (``refresh``: the block's own, or every table's)."""

    config: GpomdpConfig
    estimate: EstimateFn
    key: tuple[int, int]
    goals: float
    t_floor: int
    limit: float
    refresh: list[list[int]]


@dataclass(frozen=True)
class Step:
    """One CONJPOMDP iteration's outcome: the search, the estimate at the chosen point,
    and the step as the largest change of a parameter (``s * max |h|`` of the block)."""

    result: SearchResult
    estimate: Estimate
    length: float


class _Probes:
    """GSEARCH's ``probe(s)`` along one direction: each an estimate with the direction (its
    ``p`` and sign-test threshold), shortening the later ones (``shrink_probes``) when one
    sees far more goals than the search aims for."""

    def __init__(self, search: Search, theta0: np.ndarray, direction: np.ndarray,
                 n_steps: int, rate0: float) -> None:
        self.search, self.theta0, self.direction = search, theta0, direction
        self.n_steps = n_steps     # T of the next probe (and of the estimate after them)
        self.rate0 = rate0
        self.count = 0

    def __call__(self, s: float) -> Probe:
        search, c = self.search, self.search.config
        self.count += 1
        e = 1 if c.crn else self.count
        est = search.estimate(point(self.theta0, s, self.direction, search.limit),
                              self.n_steps, (*search.key, e), self.direction)
        ok = est.goals > 0 and est.rate >= c.rate_guard * self.rate0
        if c.shrink_probes and c.estimate_steps == 0 and est.goals > 4 * search.goals:
            wanted = math.ceil(search.goals * est.steps_per_goal)
            self.n_steps = max(min(self.n_steps, wanted), min(search.t_floor, self.n_steps))
        return Probe(s, est.p, c.sign_z * est.p_se + c.sign_eps, ok)


def conjpomdp_step(ascent: AscentState, block: list[int], n_steps: int, search: Search,
                   tally: Counter, events: list[str]) -> Step:
    """One CONJPOMDP iteration for the tables of ``block`` (ALGORITHMS.md section 3): GSEARCH
    along ``h`` restricted to them from ``T = n_steps`` (backtracking to the last live point
    if the chosen one saw no goal), ``Delta = GRAD(theta)`` there, then the Polak-Ribiere
    update of ``g`` and ``h`` for the tables ``search.refresh`` names. Moves ``ascent``;
    counts what happened in ``tally`` (probes, resets, caps, backtracks, stays) and
    ``events``."""
    result, est, scale = _gsearch(ascent, block, n_steps, search, tally, events)
    length = result.step * scale
    for j in search.refresh:
        h_new, _, reset = polak_ribiere(ascent.g[j], ascent.h[j], est.grad[j],
                                        search.config.cg_rule)
        tally["resets"] += int(reset)
        ascent.g[j] = est.grad[j]
        ascent.h[j] = h_new
    if est.goals:
        ascent.steps_per_goal = est.steps_per_goal
    ascent.last_gg = np.array([dot(g, g) for g in est.grad])
    return Step(result, est, length)


def _gsearch(ascent: AscentState, block: list[int], n_steps: int, search: Search,
             tally: Counter, events: list[str]) -> tuple[SearchResult, Estimate, float]:
    """GSEARCH along ``h`` on ``block`` (with ``floor_mask``, less what the floor holds),
    then the estimate at the chosen point; also the direction's largest entry."""
    c = search.config
    it, k = search.key
    direction = np.zeros_like(ascent.theta)
    direction[block] = ascent.h[block]
    theta0 = ascent.theta
    if c.floor_mask and search.limit > 0:
        direction = held(direction, theta0, search.limit)
    scale = float(np.abs(direction).max(initial=0.0))
    if scale == 0.0:
        tally["stays"] += 1
        return (SearchResult(0.0, None, None),
                search.estimate(theta0, n_steps, (it, k, 0), None), scale)
    probes = _Probes(search, theta0, direction, n_steps, 1.0 / ascent.steps_per_goal)
    unit = scale if c.step_unit == "largest" else 1.0
    length = float(ascent.step_len[block[0]]) if c.step_reuse else float(c.step0)
    result = gsearch(probes, length / unit, c.step_min / unit, c.step_max / unit,
                     c.max_brackets)
    tally["probes"] += len(result.probes)
    for cap in result.fired:
        tally[f"cap_{cap}"] += 1
        events.append(f"iteration {it}, search {k}: the {cap} cap fired "
                      f"(step length {result.step * scale:.4g})")
    n_steps = probes.n_steps
    est = search.estimate(point(theta0, result.step, direction, search.limit), n_steps,
                          (it, k, 0), None)
    if est.goals == 0 and result.step > 0:
        back = (result.minus.step if result.minus is not None
                and result.minus.step < result.step else 0.0)
        events.append(f"iteration {it}, search {k}: no goal at step length "
                      f"{result.step * scale:.4g}; back to {back * scale:.4g}")
        tally["backtracks"] += 1
        result.step = back
        est = search.estimate(point(theta0, back, direction, search.limit), n_steps,
                              (it, k, 0), None)
    if result.step > 0:
        ascent.theta = point(theta0, result.step, direction, search.limit)
        new_len = min(max(result.step * unit, c.step_min), c.step_max)
    else:
        tally["stays"] += 1
        new_len = max(length / 4, c.step_min)
    ascent.step_len[block] = new_len
    return result, est, scale
