"""Finite-horizon Dec-POMDP planners (ALGORITHMS.md section 7).

A *deterministic policy* of agent ``i`` maps each of its observation histories of length
``0 .. h-1`` to an action. A history of length ``t`` is the key ``(t, code)`` with
``code = sum_k o_k * O_i**(t-1-k)`` (its observations ``o_0 .. o_{t-1}``, oldest first), so
the children of ``(t, c)`` are ``(t + 1, c * O_i + o)``. A :data:`JointPolicy` is one
``dict[(t, code), action]`` per agent. Policies may be *lazy*: a planner passes a ``fill``
function that chooses (and records) the action of a history the first time it is needed,
so that only the histories that can occur are ever stored (the shape-formation model has
49**7 histories of length 7 per agent, but at most 600 of them occur under a given joint
policy).

Exact evaluation pushes forward the distribution over ``(state, joint history)`` pairs
(paper section III; ALGORITHMS.md section 7): ``V = sum_t gamma**t E[R(s_t, a_t)]``.

Every planner takes ``(model, horizon, *, seed, time_limit, ...)`` and returns a
:class:`PlanResult`; all randomness comes from ``numpy.random.default_rng(seed)``. A planner
checks the clock inside its loops; when ``time_limit`` (seconds) runs out it stops and
returns the best policy found so far with ``finished=False`` ("did not finish").
"""

from __future__ import annotations

import itertools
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

IMPROVEMENT_TOL = 1e-9
"""JESP stops when a full round of best responses improves the value by no more than this."""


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


# -- the forward pass -----------------------------------------------------------------


class _Forward:
    """Particles ``(state, joint history, probability)`` pushed through the model."""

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
            states, cols, _, prob = _merge_columns(
                [states, *new_hist.T, np.zeros_like(states)], ranges, prob)
            new_hist = np.ascontiguousarray(np.stack(cols, axis=1))
        return states, new_hist, prob


def _merge_columns(cols: list[np.ndarray], ranges, prob: np.ndarray):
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




def _actions(policy: dict[History, int], t: int, codes: np.ndarray, fill: Fill | None,
             ) -> np.ndarray:
    """The action ``policy`` takes for each history ``(t, codes[k])`` (filled if missing)."""
    if codes.size > 16:
        uniq, inv = np.unique(codes, return_inverse=True)
        if uniq.size < codes.size:
            return _actions(policy, t, uniq, fill)[inv.reshape(-1)]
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


def evaluate_policy(model: DecPOMDP, policy: JointPolicy, horizon: int, *,
                    discount: float | None = None,
                    fills: list[Fill | None] | None = None) -> float:
    """Exact value of a deterministic joint policy of observation histories.

    ``V = sum_s b0(s) V_0(s, empty)`` (ALGORITHMS.md section 7), computed forward over the
    reachable ``(state, joint history)`` pairs. ``fills[i]`` (optional) supplies, and records
    in ``policy[i]``, the action of a history agent ``i``'s table lacks.
    """
    fw = _Forward(model, horizon, discount)
    return _evaluate(fw, policy, fills or [None] * fw.n)


def _evaluate(fw: _Forward, policy: JointPolicy, fills: list[Fill | None],
              clock: Clock | None = None) -> float:
    states, hist, prob = fw.start
    value = 0.0
    for t in range(fw.h):
        if clock is not None:
            clock.check()
        acts = np.stack([_actions(policy[i], t, hist[:, i], fills[i]) for i in range(fw.n)],
                        axis=1)
        ja = fw.joint(acts)
        value += fw.gamma**t * float(prob @ fw.reward[ja, states])
        if t < fw.h - 1:
            states, hist, prob = fw.expand(states, hist, prob, ja)
    return value


def _simulate(fw: _Forward, policy: JointPolicy, fills: list[Fill | None], runs: int,
              rng: np.random.Generator) -> float:
    """Mean (discounted) return of ``runs`` sampled episodes (DICEPS's ``N_e`` evaluation)."""
    b0 = fw.model.start
    states = rng.choice(fw.S, size=runs, p=b0 / b0.sum()).astype(np.int64)
    hist = np.zeros((runs, fw.n), dtype=np.int64)
    total = 0.0
    succ = fw.succ
    for t in range(fw.h):
        acts = np.stack([_actions(policy[i], t, hist[:, i], fills[i]) for i in range(fw.n)],
                        axis=1)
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


# -- best responses -------------------------------------------------------------------


def best_response(model: DecPOMDP, policy: JointPolicy, agent: int, horizon: int, *,
                  discount: float | None = None, fills: list[Fill | None] | None = None,
                  clock: Clock | None = None) -> tuple[float, dict[History, int]]:
    """Exact best response of ``agent`` to the others' fixed policies, by dynamic
    programming over its observation histories: each history carries the (unnormalised)
    distribution over states and the others' histories that it is consistent with.

    Returns the best value and agent ``agent``'s table on the histories it can reach
    (ties go to the lowest action). ``policy[agent]`` is not read.
    """
    fw = _Forward(model, horizon, discount)
    return _best_response_dp(fw, policy, agent, fills or [None] * fw.n, clock or Clock(None))


def _best_response_dp(fw: _Forward, policy: JointPolicy, agent: int, fills: list[Fill | None],
                      clock: Clock) -> tuple[float, dict[History, int]]:
    n_a = int(fw.n_act[agent])
    o_i = int(fw.n_obs[agent])
    others = [j for j in range(fw.n) if j != agent]

    def node(t: int, code: int, states, hist, prob) -> tuple[float, dict[History, int]]:
        clock.check()
        ja0 = np.zeros(states.size, dtype=np.int64)
        for j in others:
            ja0 += fw.stride[j] * _actions(policy[j], t, hist[:, j], fills[j])
        disc = fw.gamma**t
        jas = ja0[:, None] + np.arange(n_a) * fw.stride[agent]          # (P, n_a)
        values = disc * (prob @ fw.reward[jas, states[:, None]])
        subs: list[dict[History, int]] = [{} for _ in range(n_a)]
        if t < fw.h - 1:
            for a in range(n_a):
                ns, nh, npb = fw.expand(states, hist, prob, jas[:, a])
                obs = nh[:, agent] % o_i
                present = range(o_i) if o_i <= 8 else np.unique(obs).tolist()
                for o in present:
                    mask = obs == o
                    if not mask.any():
                        continue
                    v, sub = node(t + 1, code * o_i + o, ns[mask], nh[mask], npb[mask])
                    values[a] += v
                    subs[a].update(sub)
        best = int(np.argmax(values > values.max() - 1e-12))
        table = subs[best]
        table[(t, code)] = best
        return float(values[best]), table

    states, hist, prob = fw.start
    return node(0, 0, states, hist, prob)


def all_histories(n_obs: int, horizon: int) -> list[History]:
    """Every history key ``(t, code)`` of one agent with ``n_obs`` observations."""
    return [(t, c) for t in range(horizon) for c in range(n_obs**t)]


def _best_response_exhaustive(fw: _Forward, policy: JointPolicy, agent: int,
                              fills: list[Fill | None], clock: Clock,
                              ) -> tuple[float, dict[History, int]]:
    keys = all_histories(int(fw.n_obs[agent]), fw.h)
    best_v, best_t = -math.inf, {}
    trial = list(policy)
    for combo in itertools.product(range(int(fw.n_act[agent])), repeat=len(keys)):
        clock.check()
        trial[agent] = dict(zip(keys, combo))
        v = _evaluate(fw, trial, fills)
        if v > best_v + 1e-12:
            best_v, best_t = v, trial[agent]
    return best_v, best_t


# -- brute force ----------------------------------------------------------------------

BRUTE_BATCH = 2048
"""Candidate policies evaluated together by :func:`brute_force`."""
TABLE_LIMIT = 200_000
"""Most actions held in one batch of candidate tables (a policy with more histories than
this is not enumerated at all: brute force reports that it did not finish)."""


def _history_offsets(n_obs: int, horizon: int) -> np.ndarray:
    """``offset[t]``: index of the first history of length ``t`` in a dense table."""
    return np.concatenate([[0], np.cumsum([n_obs**t for t in range(horizon)])]).astype(np.int64)


def _batched_best_values(fw: _Forward, tables: dict[int, np.ndarray], agent: int,
                         clock: Clock) -> np.ndarray:
    """For each of ``B`` candidate policies of the other agents (``tables[j]``: int
    ``(B, n_histories_j)``, dense over histories), the value of ``agent``'s exact best
    response, float ``(B,)``. Same recursion as :func:`best_response`, with the candidate
    carried as one more coordinate of every particle."""
    n_a = int(fw.n_act[agent])
    o_i = int(fw.n_obs[agent])
    B = next(iter(tables.values())).shape[0]
    offsets = {j: _history_offsets(int(fw.n_obs[j]), fw.h) for j in tables}

    def node(t: int, states, hist, cand, prob) -> np.ndarray:
        clock.check()
        ja0 = np.zeros(states.size, dtype=np.int64)
        for j, tab in tables.items():
            ja0 += fw.stride[j] * tab[cand, offsets[j][t] + hist[:, j]]
        jas = ja0[:, None] + np.arange(n_a) * fw.stride[agent]
        r = prob[:, None] * fw.reward[jas, states[:, None]]
        values = np.stack([np.bincount(cand, weights=r[:, a], minlength=B)
                           for a in range(n_a)]) * fw.gamma**t
        if t < fw.h - 1:
            for a in range(n_a):
                rep, idx = fw.successor_index(states, jas[:, a])
                ns = fw.succ.next_state[idx]
                nh = hist[rep] * fw.n_obs + fw.succ.obs[idx]
                nc = cand[rep]
                npb = prob[rep] * fw.succ.prob[idx]
                if ns.size > 2 * B:
                    ns, nh, nc, npb = _merge_columns(
                        [ns, *nh.T, nc], [fw.S, *(fw.n_obs ** (t + 1)), B], npb)
                    nh = np.ascontiguousarray(np.stack(nh, axis=1))
                obs = nh[:, agent] % o_i
                present = range(o_i) if o_i <= 8 else np.unique(obs).tolist()
                for o in present:
                    mask = obs == o
                    if mask.any():
                        values[a] += node(t + 1, ns[mask], nh[mask], nc[mask], npb[mask])
        return values.max(axis=0)

    states, hist, prob = fw.start
    P = states.size
    return node(0, np.repeat(states, B), np.repeat(hist, B, axis=0),
                np.tile(np.arange(B), P), np.repeat(prob, B))


def brute_force(model: DecPOMDP, horizon: int, *, seed: int = 0,
                time_limit: float | None = None, discount: float | None = None,
                ) -> PlanResult:
    """The optimal joint policy by enumeration (tiny problems only).

    Every complete policy of agents ``0 .. n-2`` is enumerated (in batches of
    ``BRUTE_BATCH``); for each, the last agent's policy is maximised exactly by dynamic
    programming (:func:`best_response`), which gives the same maximum as enumerating its
    policies too. Candidates: ``prod_{i<n-1} |U_i| ** |histories_i|``. ``seed`` is unused
    (the search is deterministic); ties go to the first candidate.
    """
    clock = Clock(time_limit)
    fw = _Forward(model, horizon, discount)
    last = fw.n - 1
    n_hist = [int(_history_offsets(int(fw.n_obs[i]), horizon)[-1]) for i in range(last)]
    too_large = sum(n_hist) > TABLE_LIMIT
    log10_candidates = sum(n_hist[i] * math.log10(int(fw.n_act[i])) for i in range(last))
    candidates = 0 if too_large else math.prod(
        int(fw.n_act[i]) ** n_hist[i] for i in range(last))
    best_v, best_k, done = -math.inf, -1, 0
    finished = True
    # A batch holds (batch x sum(n_hist)) actions; keep it within TABLE_LIMIT entries.
    batch = max(1, min(BRUTE_BATCH, TABLE_LIMIT // max(1, sum(n_hist))))
    try:
        if too_large:
            raise OutOfTime
        if last == 0:
            best_v, best_k, done = _best_response_dp(fw, [{}], 0, [None], clock)[0], 0, 1
        for lo in range(0, candidates if last > 0 else 0, batch):
            count = min(batch, candidates - lo)
            tables = _candidate_tables(lo, count, n_hist, fw.n_act)
            values = _batched_best_values(fw, tables, last, clock)
            k = int(np.argmax(values))
            if values[k] > best_v + 1e-12:
                best_v, best_k = float(values[k]), lo + k
            done += count
    except OutOfTime:
        finished = False
    policy = None
    if best_k >= 0:
        policy = [{} for _ in range(fw.n)]
        if last > 0:
            tables = _candidate_tables(best_k, 1, n_hist, fw.n_act)
            for j, tab in tables.items():
                keys = all_histories(int(fw.n_obs[j]), horizon)
                policy[j] = {key: int(a) for key, a in zip(keys, tab[0])}
        best_v, policy[last] = _best_response_dp(fw, policy, last, [None] * fw.n, Clock(None))
    return PlanResult("brute", horizon, best_v, policy, clock.elapsed(), finished,
                      {"candidates": candidates, "log10_candidates": log10_candidates,
                       "enumerated": done,
                       "too_large_to_enumerate": too_large})


def _candidate_tables(lo: int, count: int, n_hist: list[int],
                      n_act: np.ndarray) -> dict[int, np.ndarray]:
    """Dense action tables ``(count, n_hist[j])`` of candidates ``lo .. lo + count - 1``.

    A candidate's number is written in mixed radix over the histories of agent 0, then
    agent 1, ... (agent 0's first history most significant), digit ``d`` of agent ``j`` in
    base ``|U_j|``; Python integers, so any number of candidates can be counted."""
    radix = np.concatenate([np.full(n_hist[j], int(n_act[j]), dtype=np.int64)
                            for j in range(len(n_hist))])
    first = np.zeros(radix.size, dtype=np.int64)
    rest = lo
    for pos in range(radix.size - 1, -1, -1):
        rest, first[pos] = divmod(rest, int(radix[pos]))
    digits = np.tile(first, (count, 1))
    carry = np.arange(count, dtype=np.int64)
    for pos in range(radix.size - 1, -1, -1):
        if not carry.any():
            break
        total = digits[:, pos] + carry
        digits[:, pos] = total % radix[pos]
        carry = total // radix[pos]
    bounds = np.cumsum([0] + n_hist)
    return {j: digits[:, bounds[j]:bounds[j + 1]] for j in range(len(n_hist))}


# -- JESP -----------------------------------------------------------------------------


def _random_fill(rng: np.random.Generator, n_actions: int) -> Fill:
    return lambda key: int(rng.integers(n_actions))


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
    fw = _Forward(model, horizon, discount)
    rng = np.random.default_rng(seed)
    respond = _best_response_dp if response == "dp" else _best_response_exhaustive
    best_v, best_p = -math.inf, None
    runs: list[dict] = []
    finished = True
    try:
        for r in range(restarts):
            fills: list[Fill | None] = [_random_fill(rng, int(a)) for a in fw.n_act]
            if r == 0 and initial is not None:
                policy = [dict(p) for p in initial]
            else:
                policy = [{} for _ in range(fw.n)]
            value = _evaluate(fw, policy, fills, clock)
            run = {"initial_value": value, "rounds": 0}
            runs.append(run)
            if value > best_v:
                best_v, best_p = value, [dict(p) for p in policy]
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
                    if value > best_v:
                        best_v, best_p = value, [dict(p) for p in policy]
                    if stalled >= fw.n:
                        break
            run["value"] = value
    except OutOfTime:
        finished = False
    return PlanResult("jesp", horizon, best_v, best_p, clock.elapsed(), finished,
                      {"restarts": runs, "response": response})


# -- DICEPS ---------------------------------------------------------------------------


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
    fw = _Forward(model, horizon, discount)
    rng = np.random.default_rng(seed)
    uniform = [np.full(int(a), 1.0 / int(a)) for a in fw.n_act]
    best = (-math.inf, -math.inf, None)  # (score, exact value, policy)
    per_restart: list[float] = []
    evaluations = 0
    finished = True

    def sampler(dist: dict[History, np.ndarray], i: int) -> Fill:
        n_a = int(fw.n_act[i])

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

    try:
        for _ in range(config.restarts):
            dists: list[dict[History, np.ndarray]] = [{} for _ in range(fw.n)]
            restart_best = -math.inf
            for _ in range(config.iterations):
                snapshot = [dict(d) for d in dists]
                drawn = []
                for _ in range(config.n_samples):
                    clock.check()
                    policy: JointPolicy = [{} for _ in range(fw.n)]
                    fills: list[Fill | None] = [sampler(snapshot[i], i) for i in range(fw.n)]
                    if config.evaluation == "exact":
                        score = _evaluate(fw, policy, fills)
                    else:
                        score = _simulate(fw, policy, fills, config.n_eval, rng)
                    evaluations += 1
                    drawn.append((score, policy, fills))
                drawn.sort(key=lambda d: -d[0])
                elite = drawn[: config.n_best]
                score, policy, fills = elite[0]
                if score > best[0]:
                    value = score if config.evaluation == "exact" else _evaluate(
                        fw, policy, fills, clock)
                    best = (score, value, [dict(p) for p in policy])
                restart_best = max(restart_best, score)
                for i in range(fw.n):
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
            per_restart.append(restart_best)
    except OutOfTime:
        finished = False
    return PlanResult("diceps", horizon, best[1], best[2], clock.elapsed(), finished,
                      {"restart_best": per_restart, "evaluations": evaluations,
                       "config": config.__dict__.copy()})


# -- memoryless stochastic policies ---------------------------------------------------


def memoryless_value(model: DecPOMDP, probs: np.ndarray, horizon: int, *,
                     discount: float | None = None,
                     initial_probs: np.ndarray | None = None) -> float:
    """Exact value of a memoryless stochastic policy over ``horizon`` steps.

    ``probs[agent, obs, action]``: each agent's action distribution given its current
    observation. ``obs`` runs over the model's observation indices, or over the simulator's
    codes (0..6560) when the model keeps ``observation_codes`` and ``probs.shape[1]`` is
    larger than the model's observation count.

    At ``t = 0`` each agent acts on its observation of the start state when the model's
    observations are a function of the state (the shape-formation model: as in the
    simulator); otherwise on ``initial_probs[agent, action]`` (default uniform). Then the
    distribution over (state, last joint observation) is pushed forward ``horizon`` steps:
    ``V = sum_t gamma**t E[R(s_t, a_t)]``.
    """
    gamma = model.discount if discount is None else float(discount)
    n, S = model.n_agents, model.n_states
    local = []
    for i in range(n):
        p = np.asarray(probs[i], dtype=np.float64)
        if p.shape[0] != model.n_observations[i]:
            if model.observation_codes is None or p.shape[0] <= model.observation_codes[i].max():
                raise ShapeformError(
                    f"the policy has {p.shape[0]} observation rows for agent {i}; the model "
                    f"has {model.n_observations[i]} observations and no simulator codes")
            p = p[model.observation_codes[i]]
        if p.shape[1] != model.n_actions[i]:
            raise ShapeformError(f"the policy has {p.shape[1]} actions for agent {i}; the "
                                 f"model has {model.n_actions[i]}")
        local.append(p)
    # P(ja | joint observation), shape (JO, JA): product of the agents' own choices.
    pja = np.ones((1, 1))
    for p in local:
        pja = (pja[:, None, :, None] * p[None, :, None, :]).reshape(
            pja.shape[0] * p.shape[0], pja.shape[1] * p.shape[1])
    t_ja, t_s, t_next, t_p = model.trans
    state_obs = model.state_observations
    if state_obs is not None:
        jo_of_state = model.joint_observation(state_obs)
        pja_s = pja[jo_of_state]                      # (S, JA)
        d = model.start.astype(np.float64)
        value = 0.0
        for t in range(horizon):
            value += gamma**t * float(np.sum(d[:, None] * pja_s * model.reward.T))
            if t < horizon - 1:
                w = d[t_s] * pja_s[t_s, t_ja] * t_p
                d = np.bincount(t_next, weights=w, minlength=S)
        return value
    # General case: distribution over (state, last joint observation).
    if initial_probs is None:
        initial_probs = np.stack([np.full(a, 1.0 / a) for a in model.n_actions])
    p0 = np.ones(1)
    for i in range(n):
        p0 = np.outer(p0, initial_probs[i]).reshape(-1)
    succ = model.successors
    row_of = np.repeat(np.arange(succ.ptr.size - 1), np.diff(succ.ptr))
    e_ja, e_s = np.divmod(row_of, S)
    e_jo = model.joint_observation(succ.obs)
    value = float(np.sum(model.start[:, None] * p0[None, :] * model.reward.T))
    # d[s, jo] after the first step:
    w = model.start[e_s] * p0[e_ja] * succ.prob
    d = np.zeros((S, model.n_joint_observations))
    np.add.at(d, (succ.next_state, e_jo), w)
    for t in range(1, horizon):
        # expected reward: sum_{s,jo} d[s,jo] sum_ja pja[jo,ja] R[ja,s]
        value += gamma**t * float(np.sum(d * (pja @ model.reward).T))
        if t < horizon - 1:
            ds = d @ pja                                  # (S, JA): P(s, ja)
            w = ds[e_s, e_ja] * succ.prob
            d = np.zeros_like(d)
            np.add.at(d, (succ.next_state, e_jo), w)
    return value


# -- common interface -----------------------------------------------------------------

SOLVERS = ("brute", "jesp", "diceps")


def solve(model: DecPOMDP, solver: str, horizon: int, *, seed: int = 0,
          time_limit: float | None = None, discount: float | None = None) -> PlanResult:
    """Run planner ``solver`` (brute|jesp|diceps, default settings) on ``model``."""
    if solver == "brute":
        return brute_force(model, horizon, seed=seed, time_limit=time_limit, discount=discount)
    if solver == "jesp":
        return jesp(model, horizon, seed=seed, time_limit=time_limit, discount=discount)
    if solver == "diceps":
        return diceps(model, horizon, seed=seed, time_limit=time_limit, discount=discount)
    raise ShapeformError(f"unknown solver {solver!r} (use {'|'.join(SOLVERS)})")
