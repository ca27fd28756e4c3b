"""Heuristic payoffs of GMAA*'s Bayesian games: Q_MDP, Q_POMDP and Q_BG (Oliehoek, Spaan
and Vlassis, JAIR 2008, section 4).

Each is a function ``Q^t(b, a)``: the value from stage ``t`` on (stage ``t``'s reward
included, later stages discounted relative to ``t``) of taking joint action ``a`` in joint
belief ``b`` and acting well afterwards, with more information than the agents have:

- **Q_MDP**: the state is seen from stage ``t + 1`` on (``b . Q_MDP^t(., a)``);
- **Q_POMDP**: the joint observation is seen by both agents (a centralised POMDP):
  ``Q^t(b, a) = R(b, a) + gamma sum_o P(o|b,a) max_a' Q^{t+1}(b^{ao}, a')``;
- **Q_BG**: the previous joint observation is shared, the last one private:
  ``Q^t(b, a) = R(b, a) + gamma max_beta sum_o P(o|b,a) Q^{t+1}(b^{ao}, beta(o))``, where
  ``beta`` maps each agent's own last observation to its action (a one-stage Bayesian game,
  solved exactly).

``Q_MDP >= Q_POMDP >= Q_BG >= Q*`` (all admissible for the Dec-POMDP). At the last stage each
is the immediate reward ``R(b, a)``. Q_POMDP and Q_BG are computed by recursion over the
beliefs that occur, memoised on ``(stages to go, belief)`` (the belief rounded to ``ROUND``
decimals for the key), so only beliefs reachable from the ones asked about are visited.
"""

from __future__ import annotations

import math

import numpy as np

from shapeform.decpomdp.planners.bayesian_game import BayesianGame, solve_exact
from shapeform.decpomdp.planners.forward import Clock, Forward
from shapeform.errors import ShapeformError

HEURISTICS = ("qmdp", "qpomdp", "qbg")
ROUND = 12
"""Decimals of a belief's probabilities in the memo key."""


class Heuristic:
    """``q(t, beliefs)``: the heuristic ``Q^t(b, a)`` of each row of ``beliefs`` ``(K, S)``,
    float ``(K, JA)``."""

    def __init__(self, fw: Forward, kind: str, clock: Clock | None = None,
                 memo: dict | None = None) -> None:
        if kind not in HEURISTICS:
            raise ShapeformError(f"unknown heuristic {kind!r} (use {'|'.join(HEURISTICS)})")
        self.fw, self.kind = fw, kind
        self.clock = clock
        self.JA = fw.model.n_joint_actions
        self.n_obs1 = int(fw.n_obs[1])
        self.memo: dict[tuple, np.ndarray] = {} if memo is None else memo
        """Keyed by ``(stages to go, belief)``: shareable by runs of the same model, kind
        and discount at other horizons (``Q^t`` at horizon ``h`` is ``Q^{t-1}`` at ``h - 1``)."""
        self.qmdp = _qmdp_tables(fw)

    @property
    def beliefs_visited(self) -> int:
        return len(self.memo)

    def q(self, t: int, beliefs: np.ndarray) -> np.ndarray:
        if t == self.fw.h - 1 or self.kind == "qmdp":
            return beliefs @ self.qmdp[t].T
        out = np.empty((beliefs.shape[0], self.JA))
        for k, b in enumerate(beliefs):
            support = np.flatnonzero(b > 0)
            out[k] = self._q(t, support, b[support])
        return out

    def _q(self, t: int, states: np.ndarray, probs: np.ndarray) -> np.ndarray:
        """``Q^t(b, .)`` of the belief ``probs`` on ``states`` (a normalised distribution)."""
        fw = self.fw
        key = (fw.h - t, states.tobytes(), np.round(probs, ROUND).tobytes())
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        if self.clock is not None:
            self.clock.check()
        reward = fw.reward[:, states] @ probs                      # (JA,)
        if t == fw.h - 1:
            self.memo[key] = reward
            return reward
        ja_all = np.repeat(np.arange(self.JA), states.size)
        s_all = np.tile(states, self.JA)
        w_all = np.tile(probs, self.JA)
        rep, idx = fw.successor_index(s_all, ja_all)
        ja = ja_all[rep]
        ns = fw.succ.next_state[idx]
        obs = fw.succ.obs[idx]
        jo = obs[:, 0] * self.n_obs1 + obs[:, 1]
        w = w_all[rep] * fw.succ.prob[idx]
        n_jo = int(fw.n_obs[0]) * self.n_obs1
        group = ja * n_jo + jo
        order = np.lexsort((ns, group))
        group, ns, w = group[order], ns[order], w[order]
        # merge equal (group, s') entries
        key2 = group * fw.S + ns
        uniq, start = np.unique(key2, return_index=True)
        w = np.add.reduceat(w, start)
        group, ns = uniq // fw.S, uniq % fw.S
        g_uniq, g_start = np.unique(group, return_index=True)
        g_end = np.append(g_start[1:], group.size)
        mass = np.add.reduceat(w, g_start)
        g_ja = g_uniq // n_jo
        g_jo = g_uniq % n_jo
        future = np.empty((g_uniq.size, self.JA))
        for g in range(g_uniq.size):
            lo, hi = g_start[g], g_end[g]
            future[g] = self._q(t + 1, ns[lo:hi], w[lo:hi] / mass[g])
        gamma = fw.gamma
        if self.kind == "qpomdp":
            cont = np.bincount(g_ja, weights=mass * future.max(axis=1), minlength=self.JA)
        else:
            cont = np.zeros(self.JA)
            a0, a1 = int(fw.n_act[0]), int(fw.n_act[1])
            bounds = np.searchsorted(g_ja, np.arange(self.JA + 1))
            for a in range(self.JA):
                lo, hi = bounds[a], bounds[a + 1]
                if lo == hi:
                    continue
                o0, o1 = g_jo[lo:hi] // self.n_obs1, g_jo[lo:hi] % self.n_obs1
                u0, t0 = np.unique(o0, return_inverse=True)
                u1, t1 = np.unique(o1, return_inverse=True)
                pay = (mass[lo:hi, None] * future[lo:hi]).reshape(-1, a0, a1)
                game = BayesianGame((u0.size, u1.size), t0.reshape(-1), t1.reshape(-1), pay)
                sol = solve_exact(game, clock=self.clock)
                assert sol is not None
                cont[a] = sol.value
        value = reward + gamma * cont
        self.memo[key] = value
        return value


def _qmdp_tables(fw: Forward) -> np.ndarray:
    """``Q_MDP^t(s, a)`` for every stage, float ``(h, JA, S)`` (as ``R[ja, s]``)."""
    JA, S = fw.model.n_joint_actions, fw.S
    succ = fw.succ
    rows = np.repeat(np.arange(JA * S), np.diff(succ.ptr))
    out = np.empty((fw.h, JA, S))
    v_next = np.zeros(S)
    for t in range(fw.h - 1, -1, -1):
        cont = np.bincount(rows, weights=succ.prob * v_next[succ.next_state], minlength=JA * S)
        out[t] = fw.reward + fw.gamma * cont.reshape(JA, S)
        v_next = out[t].max(axis=0)
    return out


def root_bound(h: Heuristic, start: np.ndarray) -> float:
    """``max_a Q^0(b0, a)``: the heuristic's upper bound on the optimal value."""
    return float(h.q(0, start[None])[0].max()) if start.size else -math.inf
