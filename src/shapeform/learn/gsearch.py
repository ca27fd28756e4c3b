"""GSEARCH and CONJPOMDP's direction update (ALGORITHMS.md sections 2-3); the learner that
uses them, MAGRADASCENT, is ``shapeform.learn.ascent``.

``gsearch`` is Baxter, Bartlett & Weaver's line search that uses only the signs of
``p = GRAD(theta0 + s d) . d``, with the safeguards the published version lacks: a cap on
the halvings/doublings, ``s_min``/``s_max``, and a point that is clearly worse than the
start counts as overshot whatever its ``p``. "Clearly worse" is no goal at all (the
gradient is then zero, not small: treating it as "not clearly positive" would let the
doubling run on into a dead policy) or a goal rate below ``rate_guard`` times the start's:
``grad_beta eta`` is a biased gradient of the goal rate ``eta`` (beta < 1), so far along
it ``eta`` itself can fall while ``p`` still looks positive, and the goals counted by the
same estimate show it for free. Every cap that fires is recorded.

``polak_ribiere`` is CONJPOMDP's direction update with its reset rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from shapeform.learn.gpomdp import dot


@dataclass(frozen=True)
class Probe:
    """One estimate along the line: ``p = GRAD(theta0 + step d) . d`` and the sign test's
    threshold ``eps``. ``ok`` is False when the point is clearly worse than the search's
    start (no goal at all, or far fewer goals): its ``p`` is not trusted and the point
    counts as overshot."""

    step: float
    p: float
    eps: float = 0.0
    ok: bool = True


@dataclass
class SearchResult:
    step: float
    """the chosen step ``s`` (0: stay)"""
    minus: Probe | None
    plus: Probe | None
    probes: list[Probe] = field(default_factory=list)
    fired: list[str] = field(default_factory=list)
    """the caps that stopped this search: ``bracket``, ``s_min``, ``s_max``"""


def gsearch(probe: Callable[[float], Probe], s0: float, s_min: float = 0.0,
            s_max: float = math.inf, max_brackets: int = 1_000) -> SearchResult:
    """GSEARCH (ALGORITHMS.md section 2) along a direction, through ``probe(s)``.

    Overshot at ``s0`` (``p < 0`` or not ``ok``): halve until ``p > -eps``; else double until
    ``p < eps`` (or not ``ok``). Then the secant zero of ``p`` between the bracket's ends if
    their signs differ, else their midpoint. With a cap: halving stopped short of a point
    that is not clearly downhill stays put (``step = 0``); doubling stopped while still
    clearly uphill takes the largest step tried.
    """
    probes: list[Probe] = []
    fired: list[str] = []

    def at(s: float) -> Probe:
        result = probe(s)
        probes.append(result)
        return result

    s = min(max(s0, s_min), s_max)
    pr = at(s)
    brackets = 0
    if not pr.ok or pr.p < 0:
        while True:
            plus = pr
            if brackets >= max_brackets:
                fired.append("bracket")
                break
            if s / 2 < s_min:
                fired.append("s_min")
                break
            s /= 2
            brackets += 1
            pr = at(s)
            if pr.ok and pr.p > -pr.eps:
                break
        if fired:
            return SearchResult(0.0, None, plus, probes, fired)
        minus = pr
    else:
        while True:
            minus = pr
            if brackets >= max_brackets:
                fired.append("bracket")
                break
            if 2 * s > s_max:
                fired.append("s_max")
                break
            s *= 2
            brackets += 1
            pr = at(s)
            if not pr.ok or pr.p < pr.eps:
                break
        if fired:
            return SearchResult(minus.step, minus, None, probes, fired)
        plus = pr
    if minus.p > 0 and plus.ok and plus.p < 0:
        step = minus.step - minus.p * (plus.step - minus.step) / (plus.p - minus.p)
    else:
        step = (minus.step + plus.step) / 2
    return SearchResult(step, minus, plus, probes, fired)


def polak_ribiere(g: np.ndarray, h: np.ndarray, delta: np.ndarray,
                  rule: str = "pr") -> tuple[np.ndarray, float, bool]:
    """CONJPOMDP's update: ``h' = delta + gamma h`` with the Polak-Ribiere
    ``gamma = (delta - g) . delta / (g . g)``, reset to ``h' = delta`` when
    ``h' . delta < 0`` (so the next GSEARCH starts uphill). Returns ``(h', gamma, reset)``.
    ``rule`` ``pr+`` also resets when ``gamma < 0``; ``steepest`` always takes
    ``h' = delta`` (reported as no reset)."""
    if rule == "steepest":
        return delta.copy(), 0.0, False
    gg = dot(g, g)
    gamma = dot(delta - g, delta) / gg if gg > 0 else 0.0
    if rule == "pr+" and gamma < 0:
        return delta.copy(), gamma, True
    h_new = delta + gamma * h
    if dot(h_new, delta) < 0:
        return delta.copy(), gamma, True
    return h_new, gamma, False
