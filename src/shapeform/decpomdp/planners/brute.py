"""Brute force: the optimal joint policy by enumeration (ALGORITHMS.md section 7).

Every complete policy of agents ``0 .. n-2`` is enumerated, in batches of candidates
numbered in mixed radix (:func:`_candidate_tables`); for each, the last agent's exact best
response is computed for the whole batch at once (:func:`_batched_best_values`, the
recursion of :func:`~.best_response.best_response_dp` with the candidate as one more
coordinate of every particle). Tiny problems only: a problem whose candidate tables would
not fit in ``TABLE_LIMIT`` actions is not enumerated at all and reported as not finished.
"""

from __future__ import annotations

import math

import numpy as np

from shapeform.decpomdp.model import DecPOMDP
from shapeform.decpomdp.planners.best_response import best_response_dp
from shapeform.decpomdp.planners.forward import (
    Clock,
    Forward,
    JointPolicy,
    OutOfTime,
    PlanResult,
    all_histories,
    merge_columns,
)

BRUTE_BATCH = 2048
"""Candidate policies evaluated together by :func:`brute_force`."""
TABLE_LIMIT = 200_000
"""Most actions held in one batch of candidate tables (a policy with more histories than
this is not enumerated at all: brute force reports that it did not finish)."""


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
    fw = Forward(model, horizon, discount)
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
            best_v, best_k, done = best_response_dp(fw, [{}], 0, [None], clock)[0], 0, 1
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
        best_v, policy = _candidate_policy(fw, best_k, n_hist)
    return PlanResult("brute", horizon, best_v, policy, clock.elapsed(), finished,
                      {"candidates": candidates, "log10_candidates": log10_candidates,
                       "enumerated": done,
                       "too_large_to_enumerate": too_large})


def _candidate_policy(fw: Forward, k: int, n_hist: list[int]) -> tuple[float, JointPolicy]:
    """Candidate ``k`` as a joint policy, completed by the last agent's best response;
    with its exact value."""
    last = fw.n - 1
    policy: JointPolicy = [{} for _ in range(fw.n)]
    if last > 0:
        tables = _candidate_tables(k, 1, n_hist, fw.n_act)
        for j, tab in tables.items():
            keys = all_histories(int(fw.n_obs[j]), fw.h)
            policy[j] = {key: int(a) for key, a in zip(keys, tab[0])}
    value, policy[last] = best_response_dp(fw, policy, last, [None] * fw.n, Clock(None))
    return value, policy


def _history_offsets(n_obs: int, horizon: int) -> np.ndarray:
    """``offset[t]``: index of the first history of length ``t`` in a dense table."""
    return np.concatenate([[0], np.cumsum([n_obs**t for t in range(horizon)])]).astype(np.int64)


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


def _batched_best_values(fw: Forward, tables: dict[int, np.ndarray], agent: int,
                         clock: Clock) -> np.ndarray:
    """For each of ``B`` candidate policies of the other agents (``tables[j]``: int
    ``(B, n_histories_j)``, dense over histories), the value of ``agent``'s exact best
    response, float ``(B,)``. Same recursion as :func:`best_response_dp`, with the candidate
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
                    ns, nh, nc, npb = merge_columns(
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
