"""Collaborative Bayesian games of two agents and their solvers (GMAA*'s inner problem).

A :class:`BayesianGame` has, per agent, ``n_types[i]`` types and ``n_actions[i]`` actions,
a list of ``J`` joint types ``(type0[j], type1[j])`` that occur, and the payoff
``payoff[j, a0, a1]``: the joint type's probability times the (heuristic) value of the
joint action (so a BG policy's value is a plain sum, no weights). A BG policy is one int
array of actions per agent, indexed by type; its value is
``sum_j payoff[j, beta0[type0[j]], beta1[type1[j]]]``.

Solvers:

- :func:`solve_exact`: the maximum, by branch and bound over one agent's types (the one with
  fewer policies) with the other agent's exact best response inside the bound
  (``sum_{c1} max_{a1} sum_{j in c1} (payoff at the assigned a0, or max over a0)``, which is
  exact once every type is assigned); batches of partial assignments are expanded with
  numpy, depth first.
- :func:`solve_am`: alternating maximisation with random restarts (a local optimum).
- :func:`ranked_policies`: every BG policy above a threshold, in decreasing order of value,
  lazily (a generator): GMAA*-ICE's incremental expansion takes the next one when it needs it.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from shapeform.decpomdp.planners.forward import Clock

BATCH = 4096
"""Partial assignments expanded together by :func:`solve_exact`."""

AM_SEED_RESTARTS = 3
"""Restarts of the alternating maximisation that gives :func:`solve_exact` its first incumbent."""

EPS = 1e-12
"""Values closer than this count as equal (ties are not improvements)."""


@dataclass(frozen=True)
class BayesianGame:
    """A two-agent collaborative Bayesian game (see the module docstring)."""

    n_types: tuple[int, int]
    type0: np.ndarray
    type1: np.ndarray
    payoff: np.ndarray

    @property
    def n_actions(self) -> tuple[int, int]:
        return int(self.payoff.shape[1]), int(self.payoff.shape[2])

    def value(self, beta0: np.ndarray, beta1: np.ndarray) -> float:
        """The value of the BG policy ``(beta0, beta1)``."""
        j = np.arange(self.type0.size)
        return float(self.payoff[j, beta0[self.type0], beta1[self.type1]].sum())

    def transposed(self) -> BayesianGame:
        """The same game with the agents' roles swapped."""
        return BayesianGame((self.n_types[1], self.n_types[0]), self.type1, self.type0,
                            np.ascontiguousarray(self.payoff.transpose(0, 2, 1)))

    def best_response1(self, beta0: np.ndarray) -> tuple[float, np.ndarray]:
        """Agent 1's best response to ``beta0``: its value and actions (ties: lowest)."""
        m = self.response_table1(beta0)
        return float(m.max(axis=1).sum()), m.argmax(axis=1)

    def response_table1(self, beta0: np.ndarray) -> np.ndarray:
        """``M[c1, a1] = sum_{j of type c1} payoff[j, beta0[type0[j]], a1]``."""
        j = np.arange(self.type0.size)
        rows = self.payoff[j, beta0[self.type0], :]
        m = np.zeros((self.n_types[1], self.n_actions[1]))
        np.add.at(m, self.type1, rows)
        return m


@dataclass
class BGSolution:
    """A BG policy and its value."""

    value: float
    beta0: np.ndarray
    beta1: np.ndarray


def solve_am(game: BayesianGame, rng: np.random.Generator, restarts: int = 10,
             clock: Clock | None = None) -> BGSolution:
    """Alternating maximisation: from a uniformly random ``beta0``, agents in turn best
    respond until neither improves the value by more than ``EPS``; the best of ``restarts``
    runs (at least one)."""
    best: BGSolution | None = None
    t_game = game.transposed()
    for _ in range(max(1, restarts)):
        if clock is not None:
            clock.check()
        beta0 = rng.integers(game.n_actions[0], size=game.n_types[0])
        value, beta1 = game.best_response1(beta0)
        while True:
            v0, beta0_new = t_game.best_response1(beta1)
            if v0 <= value + EPS:
                break
            value, beta0 = v0, beta0_new
            v1, beta1_new = game.best_response1(beta0)
            if v1 <= value + EPS:
                break
            value, beta1 = v1, beta1_new
        if best is None or value > best.value + EPS:
            best = BGSolution(value, beta0.copy(), beta1.copy())
    assert best is not None
    return best


def solve_exact(game: BayesianGame, lower: float = -math.inf,
                clock: Clock | None = None) -> BGSolution | None:
    """The optimal BG policy, or None if no policy is worth more than ``lower`` + ``EPS``.

    The game splits into its connected components (types linked by the joint types that
    occur), each maximised on its own by :func:`_solve_connected`.
    """
    parts = components(game)
    if len(parts) == 1:
        return _solve_connected(game, lower, clock)
    beta0 = np.zeros(game.n_types[0], dtype=np.int64)
    beta1 = np.zeros(game.n_types[1], dtype=np.int64)
    total = 0.0
    for sub, g0, g1 in parts:
        sol = _solve_connected(sub, -math.inf, clock)
        assert sol is not None
        beta0[g0], beta1[g1] = sol.beta0, sol.beta1
        total += sol.value
    if total <= lower + EPS:
        return None
    return BGSolution(game.value(beta0, beta1), beta0, beta1)


def components(game: BayesianGame) -> list[tuple[BayesianGame, np.ndarray, np.ndarray]]:
    """The connected components of the game's type graph: ``(sub-game, its agent-0 types,
    its agent-1 types)`` (global type numbers, in the sub-game's order)."""
    n0, n1 = game.n_types
    parent = list(range(n0 + n1))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in zip(game.type0.tolist(), game.type1.tolist()):
        ra, rb = find(a), find(n0 + b)
        if ra != rb:
            parent[ra] = rb
    roots = np.array([find(x) for x in range(n0 + n1)])
    root_of_j = roots[game.type0]
    out = []
    for r in np.unique(root_of_j):
        g0 = np.flatnonzero(roots[:n0] == r)
        g1 = np.flatnonzero(roots[n0:] == r)
        js = np.flatnonzero(root_of_j == r)
        loc0 = np.searchsorted(g0, game.type0[js])
        loc1 = np.searchsorted(g1, game.type1[js])
        out.append((BayesianGame((g0.size, g1.size), loc0, loc1, game.payoff[js]), g0, g1))
    return out


def _solve_connected(game: BayesianGame, lower: float = -math.inf,
                     clock: Clock | None = None) -> BGSolution | None:
    """:func:`solve_exact` on one component.

    Branch and bound over the types of the agent with fewer policies; the other agent
    best-responds (exactly, inside the bound). ``lower`` (e.g. a known policy's value)
    prunes from the start, and so does the best of ``AM_SEED_RESTARTS`` runs of alternating
    maximisation (seeded, so the result is deterministic).
    """
    n0, n1 = game.n_types
    a0, a1 = game.n_actions
    if n1 * math.log(a1) < n0 * math.log(a0):
        sol = _solve_connected(game.transposed(), lower, clock)
        if sol is None:
            return None
        return BGSolution(sol.value, sol.beta1, sol.beta0)
    base, order, deltas = _agent0_deltas(game)
    best_value = lower
    best_assign: np.ndarray | None = None
    if n0 > 2:
        # an incumbent from alternating maximisation prunes from the start
        seed = solve_am(game, np.random.default_rng(0), AM_SEED_RESTARTS, clock)
        if seed.value > best_value + EPS:
            best_value, best_assign = seed.value, seed.beta0[order]
    # A stack of batches: (level, assignments (B, level), M (B, n1, a1)).
    stack = [(0, np.zeros((1, 0), dtype=np.int64), base[None])]
    while stack:
        if clock is not None:
            clock.check()
        level, assign, m = stack.pop()
        if level == n0:
            values = m.max(axis=2).sum(axis=1)
            k = int(np.argmax(values))
            if values[k] > best_value + EPS:
                best_value, best_assign = float(values[k]), assign[k].copy()
            continue
        d = deltas[level]                                        # (a0, n1, a1)
        new_m = m[:, None, :, :] + d[None]                       # (B, a0, n1, a1)
        bounds = new_m.max(axis=3).sum(axis=2)                   # (B, a0)
        keep = bounds > best_value + EPS
        if not keep.any():
            continue
        bi, ai = np.nonzero(keep)
        order_k = np.argsort(bounds[bi, ai], kind="stable")      # best last: popped first
        bi, ai = bi[order_k], ai[order_k]
        child_assign = np.concatenate([assign[bi], ai[:, None]], axis=1)
        child_m = new_m[bi, ai]
        for lo in range(0, bi.size, BATCH):
            stack.append((level + 1, child_assign[lo:lo + BATCH], child_m[lo:lo + BATCH]))
    if best_assign is None:
        return None
    beta0 = np.zeros(n0, dtype=np.int64)
    beta0[order] = best_assign
    value, beta1 = game.best_response1(beta0)
    return BGSolution(value, beta0, beta1)


def _agent0_deltas(game: BayesianGame) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The bound's start and increments for assigning agent 0's types one at a time.

    Returns ``(base, order, deltas)``: ``base[c1, a1]`` sums, over the joint types of agent-1
    type c1, the payoff maximised over agent 0's action (every agent-0 type free);
    ``order`` is the order agent 0's types are assigned in; ``deltas[k][a, c1, :]`` is what
    assigning action a to type ``order[k]`` adds to ``base[c1, :]``.
    """
    n0, n1 = game.n_types
    a0, a1 = game.n_actions
    payoff = game.payoff
    umax = payoff.max(axis=1)                                   # (J, a1): a0 free
    base = np.zeros((n1, a1))
    np.add.at(base, game.type1, umax)
    order = _type_order(game.type0, payoff, n0)
    deltas = []
    for c0 in order:
        js = np.flatnonzero(game.type0 == c0)
        d = np.zeros((a0, n1, a1))
        for a in range(a0):
            np.add.at(d[a], game.type1[js], payoff[js, a, :] - umax[js])
        deltas.append(d)
    return base, order, deltas


def _type_order(types: np.ndarray, payoff: np.ndarray, n: int) -> np.ndarray:
    """Types in decreasing order of their payoffs' spread (the most decisive first)."""
    spread = np.zeros(n)
    np.add.at(spread, types, payoff.max(axis=(1, 2)) - payoff.min(axis=(1, 2)))
    return np.argsort(-spread, kind="stable")


def ranked_policies(game: BayesianGame, threshold: Callable[[], float],
                    clock: Clock | None = None) -> Iterator[BGSolution]:
    """Every BG policy worth more than ``threshold()`` (re-read as it rises), best first.

    Each connected component is ranked on its own (:func:`_ranked_connected`, lazily) and
    the sums are merged best first over tuples of ranks: a tuple's successors raise one rank
    at or after the last one raised, so every tuple comes up once, after its predecessors.
    """
    parts = components(game)
    if len(parts) == 1:
        yield from _ranked_connected(game, threshold, clock)
        return
    best = []
    for sub, _, _ in parts:
        sol = solve_exact(sub, clock=clock)
        best.append(sol.value)
    total_best = sum(best)
    lists: list[list[BGSolution]] = [[] for _ in parts]
    gens = []
    for k, (sub, _, _) in enumerate(parts):
        slack = total_best - best[k]
        gens.append(_ranked_connected(sub, lambda s=slack: threshold() - s, clock))

    def get(k: int, rank: int) -> BGSolution | None:
        while len(lists[k]) <= rank:
            sol = next(gens[k], None)
            if sol is None:
                return None
            lists[k].append(sol)
        return lists[k][rank]

    first = [get(k, 0) for k in range(len(parts))]
    if any(f is None for f in first):
        return
    start = tuple([0] * len(parts))
    heap = [(-sum(f.value for f in first), start, 0)]
    while heap:
        if clock is not None:
            clock.check()
        neg, ranks, last = heapq.heappop(heap)
        if -neg <= threshold() + EPS:
            return
        beta0 = np.zeros(game.n_types[0], dtype=np.int64)
        beta1 = np.zeros(game.n_types[1], dtype=np.int64)
        for k, (_, g0, g1) in enumerate(parts):
            sol = lists[k][ranks[k]]
            beta0[g0], beta1[g1] = sol.beta0, sol.beta1
        yield BGSolution(-neg, beta0, beta1)
        for p in range(last, len(parts)):
            nxt = get(p, ranks[p] + 1)
            if nxt is None:
                continue
            v = -neg - lists[p][ranks[p]].value + nxt.value
            if v > threshold() + EPS:
                heapq.heappush(heap, (-v, ranks[:p] + (ranks[p] + 1,) + ranks[p + 1:], p))


def _ranked_connected(game: BayesianGame, threshold: Callable[[], float],
                      clock: Clock | None = None) -> Iterator[BGSolution]:
    """:func:`ranked_policies` on one component.

    Best-first search over assignments of agent 0's types, then agent 1's: a partial
    assignment's bound is ``sum_{c1} max_{a1} M[c1, a1]`` with agent 0's unassigned types
    maximised inside (as in :func:`solve_exact`) and, once agent 0 is complete, agent 1's
    assigned types at their actions; popped complete assignments come out in decreasing
    order of value (among equal bounds the deepest, then the latest, first: a plateau of
    ties is searched depth first).
    """
    n0, n1 = game.n_types
    a0, a1 = game.n_actions
    base, order, deltas = _agent0_deltas(game)
    counter = itertools.count()
    # entry: (-bound, -depth, -count, beta0 tuple, beta1 tuple, M)
    heap: list = [(-float(base.max(axis=1).sum()), 0, 0, (), (), base)]
    while heap:
        if clock is not None:
            clock.check()
        neg, _, _, b0, b1, m = heapq.heappop(heap)
        bound = -neg
        if bound <= threshold() + EPS:
            return
        if len(b0) < n0:
            d = deltas[len(b0)]
            for a in range(a0):
                mm = m + d[a]
                v = float(mm.max(axis=1).sum())
                if v > threshold() + EPS:
                    heapq.heappush(heap, (-v, -len(b0) - 1, -next(counter), b0 + (a,), b1, mm))
            continue
        if len(b1) == n1:
            beta0 = np.empty(n0, dtype=np.int64)
            beta0[order] = b0
            yield BGSolution(bound, beta0, np.array(b1, dtype=np.int64))
            continue
        c1 = len(b1)
        rest = float(m[c1 + 1:].max(axis=1).sum()) if c1 + 1 < n1 else 0.0
        fixed = bound - float(m[c1:].max(axis=1).sum())
        for a in range(a1):
            v = fixed + float(m[c1, a]) + rest
            if v > threshold() + EPS:
                heapq.heappush(heap, (-v, -n0 - c1 - 1, -next(counter), b0, b1 + (a,), m))
