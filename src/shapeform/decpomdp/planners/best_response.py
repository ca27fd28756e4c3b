"""Exact best response of one agent to the others' fixed policies (ALGORITHMS.md section 7).

JESP's step, and the inner maximisation of brute force. Two ways, with the same maximum:

- :func:`best_response_dp`: dynamic programming over the agent's observation histories;
  each history carries the (unnormalised) distribution over states and the others'
  histories that it is consistent with (the belief of JESP).
- :func:`best_response_exhaustive`: enumerate every policy of the agent (tiny problems only).

Both take a prepared :class:`Forward`, the joint policy (``policy[agent]`` is not read),
the lazy ``fills`` of the others and a :class:`Clock`, and return the best value with the
agent's table; ties go to the lowest action (dp) or the first policy (exhaustive).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from shapeform.decpomdp.model import DecPOMDP
from shapeform.decpomdp.planners.forward import (
    Clock,
    Fill,
    Forward,
    History,
    JointPolicy,
    all_histories,
    exact_value,
    policy_actions,
)


def best_response(model: DecPOMDP, policy: JointPolicy, agent: int, horizon: int, *,
                  discount: float | None = None, fills: list[Fill | None] | None = None,
                  clock: Clock | None = None) -> tuple[float, dict[History, int]]:
    """Exact best response of ``agent`` to the others' fixed policies, by dynamic
    programming over its observation histories: each history carries the (unnormalised)
    distribution over states and the others' histories that it is consistent with.

    Returns the best value and agent ``agent``'s table on the histories it can reach
    (ties go to the lowest action). ``policy[agent]`` is not read.
    """
    fw = Forward(model, horizon, discount)
    return best_response_dp(fw, policy, agent, fills or [None] * fw.n, clock or Clock(None))


def best_response_dp(fw: Forward, policy: JointPolicy, agent: int, fills: list[Fill | None],
                     clock: Clock) -> tuple[float, dict[History, int]]:
    """:func:`best_response` on a prepared :class:`Forward`."""
    n_a = int(fw.n_act[agent])
    o_i = int(fw.n_obs[agent])
    others = [j for j in range(fw.n) if j != agent]

    def node(t: int, code: int, states, hist, prob) -> tuple[float, dict[History, int]]:
        clock.check()
        ja0 = np.zeros(states.size, dtype=np.int64)
        for j in others:
            ja0 += fw.stride[j] * policy_actions(policy[j], t, hist[:, j], fills[j])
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


def best_response_exhaustive(fw: Forward, policy: JointPolicy, agent: int,
                             fills: list[Fill | None], clock: Clock,
                             ) -> tuple[float, dict[History, int]]:
    """The best of every complete table of ``agent``, each evaluated exactly."""
    keys = all_histories(int(fw.n_obs[agent]), fw.h)
    best_v, best_t = -math.inf, {}
    trial = list(policy)
    for combo in itertools.product(range(int(fw.n_act[agent])), repeat=len(keys)):
        clock.check()
        trial[agent] = dict(zip(keys, combo))
        v = exact_value(fw, trial, fills)
        if v > best_v + 1e-12:
            best_v, best_t = v, trial[agent]
    return best_v, best_t
