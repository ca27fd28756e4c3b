"""Policies of observation histories, the forward pass, and the value of a joint policy.

A *deterministic policy* of agent ``i`` maps each of its observation histories of length
``0 .. h-1`` to an action. A history of length ``t`` is the key ``(t, code)`` with
``code = sum_k o_k * O_i**(t-1-k)`` (its observations ``o_0 .. o_{t-1}``, oldest first), so
the children of ``(t, c)`` are ``(t + 1, c * O_i + o)``. A :data:`JointPolicy` is one
``dict[(t, code), action]`` per agent. Policies may be *lazy*: a planner passes a ``fill``
function that chooses (and records) the action of a history the first time it is needed,
so that only the histories that can occur are ever stored (the shape-formation model has
49**7 histories of length 7 per agent, but at most 600 of them occur under a given joint
policy).

:class:`Forward` pushes *particles* ``(state, joint history, probability)`` through the
model. Exact evaluation (:func:`evaluate_policy`, :func:`exact_value`) pushes forward the
distribution over reachable ``(state, joint history)`` pairs (paper section III;
ALGORITHMS.md section 7): ``V = sum_t gamma**t E[R(s_t, a_t)]``. :func:`sampled_value` is
the mean return of simulated episodes instead (DICEPS's ``N_e`` evaluation).

Also here, because every planner shares them: :class:`PlanResult` (what a planner returns)
and :class:`Clock` / :class:`OutOfTime` (the time limit).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from shapeform.decpomdp.model import DecPOMDP
from shapeform.errors import ShapeformError

History = tuple[int, int]
JointPolicy = list[dict[History, int]]
Fill = Callable[[History], int]


@dataclass
class PlanResult:
    """What a planner returns.

    ``value``: exact expected (discounted) sum of rewards over the horizon of ``policy``
    (``-inf`` if none was found in time); ``finished``: False if the time limit stopped the
    planner; ``stats``: planner-specific counts (evaluations, restarts, rounds, ...).
    """

    solver: str
    horizon: int
    value: float
    policy: JointPolicy | None
    seconds: float
    finished: bool
    stats: dict = field(default_factory=dict)


class OutOfTime(Exception):
    """Raised inside a planner when its time limit has passed."""


class Clock:
    """A deadline; ``check()`` raises :class:`OutOfTime` once it has passed."""

    def __init__(self, time_limit: float | None) -> None:
        self.start = time.perf_counter()
        self.deadline = math.inf if time_limit is None else self.start + time_limit

    def check(self) -> None:
        if time.perf_counter() > self.deadline:
            raise OutOfTime

    def elapsed(self) -> float:
        return time.perf_counter() - self.start


def all_histories(n_obs: int, horizon: int) -> list[History]:
    """Every history key ``(t, code)`` of one agent with ``n_obs`` observations."""
    return [(t, c) for t in range(horizon) for c in range(n_obs**t)]


# -- the forward pass -----------------------------------------------------------------


class Forward:
    """Particles ``(state, joint history, probability)`` pushed through the model.

    ``discount=None`` uses the model's. Raises :class:`ShapeformError` for a horizon below
    1 or one whose history codes would not fit in 64 bits.
    """

    def __init__(self, model: DecPOMDP, horizon: int, discount: float | None) -> None:
        if horizon < 1:
            raise ShapeformError(f"the horizon must be at least 1, got {horizon}")
        self.model = model
        self.h = horizon
        self.gamma = model.discount if discount is None else float(discount)
        self.n = model.n_agents
        self.n_obs = np.array(model.n_observations, dtype=np.int64)
        self.n_act = np.array(model.n_actions, dtype=np.int64)
        if any(float(o) ** (horizon - 1) >= 2.0**62 for o in self.n_obs):
            raise ShapeformError(f"horizon {horizon} is too long for {model.name}: history "
                                 "codes would not fit in 64 bits")
        self.succ = model.successors
        self.S = model.n_states
        self.reward = model.reward
        nz = np.flatnonzero(model.start)
        self.start = (nz.astype(np.int64), np.zeros((nz.size, self.n), dtype=np.int64),
                      model.start[nz].astype(np.float64))

        # joint index = acts @ stride (last agent fastest)
        self.stride = np.array([math.prod(model.n_actions[i + 1:]) for i in range(self.n)],
                               dtype=np.int64)
        self._cum: np.ndarray | None = None

    def joint(self, acts: np.ndarray) -> np.ndarray:
        return acts @ self.stride

    @property
    def cum(self) -> np.ndarray:
        """Cumulative successor probabilities (for sampling)."""
        if self._cum is None:
            self._cum = np.cumsum(self.succ.prob)
        return self._cum

    def successor_index(self, states: np.ndarray, ja: np.ndarray):
        """For particles in ``states`` taking ``ja``: (particle, successor entry) pairs."""
        k = ja * self.S + states
        lo = self.succ.ptr[k]
        counts = self.succ.ptr[k + 1] - lo
        rep = np.repeat(np.arange(states.size), counts)
        idx = np.repeat(lo - np.cumsum(counts) + counts, counts) + np.arange(rep.size)
        return rep, idx

    def expand(self, states: np.ndarray, hist: np.ndarray, prob: np.ndarray, ja: np.ndarray):
        """Successor particles: every ``(s', jo)`` of every particle, histories extended."""
        rep, idx = self.successor_index(states, ja)
        new_hist = hist[rep] * self.n_obs + self.succ.obs[idx]
        states, prob = self.succ.next_state[idx], prob[rep] * self.succ.prob[idx]
        if states.size > 256:
            # Sum the probabilities of particles with the same state and joint history.
            ranges = [self.S, *(int(r) for r in new_hist.max(axis=0) + 1), 1]
            states, cols, _, prob = merge_columns(
                [states, *new_hist.T, np.zeros_like(states)], ranges, prob)
            new_hist = np.ascontiguousarray(np.stack(cols, axis=1))
        return states, new_hist, prob


def merge_columns(cols: list[np.ndarray], ranges, prob: np.ndarray):
    """Sum ``prob`` over rows with equal ``cols`` (``cols[k] < ranges[k]``); returns the
    first column, the middle ones (as a list), the last column and the summed weights."""
    if math.prod(int(r) for r in ranges) < 2**62:
        key = np.zeros(prob.size, dtype=np.int64)
        for c, r in zip(cols, ranges):
            key = key * int(r) + c
        uniq, inv = np.unique(key, return_inverse=True)
        out = []
        for r in reversed(ranges):
            out.append(uniq % int(r))
            uniq = uniq // int(r)
        out.reverse()
    else:
        stacked = np.stack(cols, axis=1)
        uniq2, inv = np.unique(stacked, axis=0, return_inverse=True)
        out = [uniq2[:, k].copy() for k in range(len(cols))]
    weights = np.bincount(inv.reshape(-1), weights=prob)
    return out[0], out[1:-1], out[-1], weights


def policy_actions(policy: dict[History, int], t: int, codes: np.ndarray, fill: Fill | None,
                   ) -> np.ndarray:
    """The action ``policy`` takes for each history ``(t, codes[k])`` (filled if missing)."""
    if codes.size > 16:
        uniq, inv = np.unique(codes, return_inverse=True)
        if uniq.size < codes.size:
            return policy_actions(policy, t, uniq, fill)[inv.reshape(-1)]
    get = policy.get
    acts = [get((t, c)) for c in codes.tolist()]
    if None in acts:
        for j, c in enumerate(codes.tolist()):
            if acts[j] is None:
                key = (t, c)
                a = get(key)
                if a is None:
                    if fill is None:
                        raise ShapeformError(f"the policy has no action for history {key}")
                    a = policy[key] = fill(key)
                acts[j] = a
    return np.array(acts, dtype=np.int64)


# -- the value of a joint policy ------------------------------------------------------


def evaluate_policy(model: DecPOMDP, policy: JointPolicy, horizon: int, *,
                    discount: float | None = None,
                    fills: list[Fill | None] | None = None) -> float:
    """Exact value of a deterministic joint policy of observation histories.

    ``V = sum_s b0(s) V_0(s, empty)`` (ALGORITHMS.md section 7), computed forward over the
    reachable ``(state, joint history)`` pairs. ``fills[i]`` (optional) supplies, and records
    in ``policy[i]``, the action of a history agent ``i``'s table lacks.
    """
    fw = Forward(model, horizon, discount)
    return exact_value(fw, policy, fills or [None] * fw.n)


def exact_value(fw: Forward, policy: JointPolicy, fills: list[Fill | None],
                clock: Clock | None = None) -> float:
    """:func:`evaluate_policy` on a prepared :class:`Forward`; checks ``clock`` every step."""
    states, hist, prob = fw.start
    value = 0.0
    for t in range(fw.h):
        if clock is not None:
            clock.check()
        acts = np.stack([policy_actions(policy[i], t, hist[:, i], fills[i])
                         for i in range(fw.n)], axis=1)
        ja = fw.joint(acts)
        value += fw.gamma**t * float(prob @ fw.reward[ja, states])
        if t < fw.h - 1:
            states, hist, prob = fw.expand(states, hist, prob, ja)
    return value


def sampled_value(fw: Forward, policy: JointPolicy, fills: list[Fill | None], runs: int,
                  rng: np.random.Generator) -> float:
    """Mean (discounted) return of ``runs`` episodes sampled with ``rng`` (DICEPS's ``N_e``
    evaluation)."""
    b0 = fw.model.start
    states = rng.choice(fw.S, size=runs, p=b0 / b0.sum()).astype(np.int64)
    hist = np.zeros((runs, fw.n), dtype=np.int64)
    total = 0.0
    succ = fw.succ
    for t in range(fw.h):
        acts = np.stack([policy_actions(policy[i], t, hist[:, i], fills[i])
                         for i in range(fw.n)], axis=1)
        ja = fw.joint(acts)
        total += fw.gamma**t * float(fw.reward[ja, states].sum())
        if t < fw.h - 1:
            k = ja * fw.S + states
            lo, hi = succ.ptr[k], succ.ptr[k + 1]
            cum = fw.cum
            base = np.where(lo > 0, cum[np.maximum(lo - 1, 0)], 0.0)
            u = base + rng.random(runs) * (cum[hi - 1] - base)
            idx = np.minimum(np.searchsorted(cum, u, side="right"), hi - 1)
            idx = np.maximum(idx, lo)
            states = succ.next_state[idx]
            hist = hist * fw.n_obs + succ.obs[idx]
    return total / runs
