"""GMAA*'s partial joint policies (:mod:`.gmaa`): search nodes, their stage distributions
over ``(state, type0, type1)`` particles, the Bayesian games of a stage, lossless clustering
of histories, and the observation histories behind each stage's types (to write a policy as
tables, or to follow a given policy).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from shapeform.decpomdp.planners.bayesian_game import BayesianGame, BGSolution
from shapeform.decpomdp.planners.forward import Forward, JointPolicy, merge_columns
from shapeform.decpomdp.planners.heuristics import Heuristic

CLUSTER_DECIMALS = 10
"""Conditional probabilities are compared rounded to this many decimals when clustering."""


@dataclass
class Stage:
    """The stage-``t`` distribution of a node: particles ``(state, type0, type1, prob)``
    with types per agent ``0 .. n_types[i] - 1``; ``raw[i]`` / ``cluster[i]``: the sorted
    codes ``parent_type * O_i + o`` of the histories that occur and the type of each."""

    states: np.ndarray
    types: np.ndarray
    prob: np.ndarray
    n_types: tuple[int, int]
    raw: tuple[np.ndarray, np.ndarray]
    cluster: tuple[np.ndarray, np.ndarray]


@dataclass
class Node:
    """A partial joint policy ``phi^t``: the parent's stage and the BG policy taken there."""

    t: int
    parent: Node | None
    beta: tuple[np.ndarray, np.ndarray] | None
    v_past: float
    f: float
    stage: Stage | None = None
    children: Iterator[BGSolution] | None = None
    reward_game: BayesianGame | None = field(default=None, repr=False)
    joint_type: np.ndarray | None = field(default=None, repr=False)
    keys: tuple | None = field(default=None, repr=False)
    """``(stage.raw, stage.cluster)``, kept after the stage is freed (to write the policy)."""
    pending: int = 0
    """Children generated but not yet materialised (they need this node's stage)."""
    exhausted: bool = False


@dataclass
class Start:
    """Where a component's sub-search starts: stage ``t``'s particles of one connected
    component of a node's type graph (types renumbered ``0 .. n - 1``), each agent's history
    codes there with their types, and the value its completion must exceed (``floor``)."""

    t: int
    stage: Stage
    codes: tuple[np.ndarray, np.ndarray]
    types: tuple[np.ndarray, np.ndarray]
    floor: float


def root_stage(fw: Forward) -> Stage:
    """The stage-0 distribution: the start states, one (empty) history per agent."""
    states, prob = fw.start[0], fw.start[2]
    types = np.zeros((states.size, 2), dtype=np.int64)
    zero = (np.zeros(1, np.int64), np.zeros(1, np.int64))
    return Stage(states, types, prob, (1, 1), zero, zero)


def reward_game(fw: Forward, stage: Stage) -> tuple[BayesianGame, np.ndarray]:
    """The stage's BG with payoff ``sum_s p(s, theta) R(s, a)``, and each particle's joint
    type (its row in the game)."""
    a0, a1 = int(fw.n_act[0]), int(fw.n_act[1])
    jt, jt_inv = np.unique(stage.types[:, 0] * stage.n_types[1] + stage.types[:, 1],
                           return_inverse=True)
    jt_inv = jt_inv.reshape(-1)
    pay = np.zeros((jt.size, fw.model.n_joint_actions))
    np.add.at(pay, jt_inv, stage.prob[:, None] * fw.reward[:, stage.states].T)
    game = BayesianGame(stage.n_types, jt // stage.n_types[1], jt % stage.n_types[1],
                        pay.reshape(-1, a0, a1))
    return game, jt_inv


def component_start(t: int, stage: Stage, at: list[tuple[np.ndarray, np.ndarray]],
                    g0: np.ndarray, g1: np.ndarray, floor: float) -> Start:
    """The :class:`Start` of the component with agent 0's types ``g0`` and agent 1's ``g1``
    (sorted global numbers) of a stage-``t`` ``stage`` whose histories are ``at`` (per
    agent: codes and types)."""
    sel = np.isin(stage.types[:, 0], g0)
    local = np.stack([np.searchsorted(g0, stage.types[sel, 0]),
                      np.searchsorted(g1, stage.types[sel, 1])], axis=1)
    keys = (np.arange(g0.size), np.arange(g1.size))
    codes, types = [], []
    for i, g in enumerate((g0, g1)):
        mine = np.isin(at[i][1], g)
        codes.append(at[i][0][mine])
        types.append(np.searchsorted(g, at[i][1][mine]))
    sub = Stage(stage.states[sel], local, stage.prob[sel], (g0.size, g1.size), keys, keys)
    return Start(t, sub, (codes[0], codes[1]), (types[0], types[1]), floor)


def heuristic_game(fw: Forward, node: Node, heur: Heuristic) -> BayesianGame:
    """The node's BG with payoffs ``P(theta) Q^t(b_theta, a)`` of ``heur``."""
    stage = node.stage
    rg = node.reward_game
    jt_inv = node.joint_type
    mass = np.bincount(jt_inv, weights=stage.prob, minlength=rg.type0.size)
    beliefs = np.zeros((rg.type0.size, fw.S))
    np.add.at(beliefs, (jt_inv, stage.states), stage.prob)
    beliefs /= mass[:, None]
    q = heur.q(node.t, beliefs)
    a0, a1 = int(fw.n_act[0]), int(fw.n_act[1])
    return BayesianGame(rg.n_types, rg.type0, rg.type1,
                        (mass[:, None] * q).reshape(-1, a0, a1))


def next_stage(fw: Forward, stage: Stage, beta: tuple[np.ndarray, np.ndarray],
           cluster: bool) -> Stage:
    """The stage-``t + 1`` distribution after BG policy ``beta`` at ``stage``; types are
    the histories that occur, or (``cluster``) their lossless clusters."""
    acts = np.stack([beta[0][stage.types[:, 0]], beta[1][stage.types[:, 1]]], axis=1)
    ja = fw.joint(acts)
    rep, idx = fw.successor_index(stage.states, ja)
    ns = fw.succ.next_state[idx]
    raw = stage.types[rep] * fw.n_obs + fw.succ.obs[idx]
    prob = stage.prob[rep] * fw.succ.prob[idx]
    ranges = [fw.S, int(raw[:, 0].max()) + 1, int(raw[:, 1].max()) + 1, 1]
    ns, cols, _, prob = merge_columns([ns, raw[:, 0], raw[:, 1], np.zeros_like(ns)],
                                      ranges, prob)
    raw = np.stack(cols, axis=1)
    keys, clusters, types = [], [], np.empty_like(raw)
    for i in range(2):
        uniq, inv = np.unique(raw[:, i], return_inverse=True)
        inv = inv.reshape(-1)
        if cluster:
            cl = cluster_histories(inv, uniq.size, ns, raw[:, 1 - i], prob)
        else:
            cl = np.arange(uniq.size)
        keys.append(uniq)
        clusters.append(cl)
        types[:, i] = cl[inv]
    n_types = (int(clusters[0].max()) + 1, int(clusters[1].max()) + 1)
    return Stage(ns, types, prob, n_types, (keys[0], keys[1]), (clusters[0], clusters[1]))


def chain_to(node: Node | None) -> list[Node]:
    """The nodes from the root to ``node``."""
    chain: list[Node] = []
    while node is not None:
        chain.append(node)
        node = node.parent
    chain.reverse()
    return chain


def walk(chain: list[Node], betas: list[tuple[np.ndarray, np.ndarray]], start: Start | None,
     n_obs: np.ndarray) -> tuple[JointPolicy, list[tuple[np.ndarray, np.ndarray]]]:
    """Each agent's histories along ``chain`` (root first; at the root: ``start``'s, or the
    empty history), mapped through the stages' types: the tables of the actions ``betas[k]`` gives at ``chain[k]``'s stage, and the
    history codes that occur at the last node with their types."""
    policy: JointPolicy = [{}, {}]
    at = []
    for i in range(2):
        o_i = int(n_obs[i])
        if start is None:
            codes, types = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
        else:
            codes, types = start.codes[i], start.types[i]
        for k, node in enumerate(chain):
            if k > 0:
                codes, types = next_codes(codes, types, node.keys[0][i],
                                          node.keys[1][i], o_i)
            if k < len(betas):
                acts = betas[k][i][types]
                policy[i].update(zip(((node.t, int(c)) for c in codes), acts.tolist()))
        at.append((codes, types))
    return policy, at


def next_codes(codes: np.ndarray, types: np.ndarray, raw_keys: np.ndarray,
                cluster: np.ndarray, o_i: int) -> tuple[np.ndarray, np.ndarray]:
    """One agent's histories one stage on: from its stage-``t`` history codes that occur and
    their types, the stage-``t + 1`` codes that occur (their raw keys ``type * O_i + o`` are
    in the sorted ``raw_keys``) and their types (``cluster`` of the raw key)."""
    raw = (types[:, None] * o_i + np.arange(o_i)).reshape(-1)
    nc = (codes[:, None] * o_i + np.arange(o_i)).reshape(-1)
    pos = np.minimum(np.searchsorted(raw_keys, raw), raw_keys.size - 1)
    ok = raw_keys[pos] == raw
    return nc[ok], cluster[pos[ok]]


def seed_actions(table: dict, t: int, codes: np.ndarray, types: np.ndarray,
                  n_types: int) -> np.ndarray | None:
    """The action ``table`` takes at the first history ``(t, code)`` of each type, or None
    if a type has no history or the table lacks the action of one."""
    uniq, first = np.unique(types, return_index=True)
    if uniq.size != n_types:
        return None
    acts = [table.get((t, int(c))) for c in codes[first].tolist()]
    if None in acts:
        return None
    return np.array(acts, dtype=np.int64)


def cluster_histories(inv: np.ndarray, n: int, states: np.ndarray, other: np.ndarray,
             prob: np.ndarray) -> np.ndarray:
    """Lossless clustering of one agent's ``n`` histories (particle ``k`` has history
    ``inv[k]``): histories with equal distributions over ``(state, other's history)`` get
    one type. Returns the type of each history, numbered in order of first occurrence."""
    mass = np.bincount(inv, weights=prob, minlength=n)
    cond = np.round(prob / mass[inv], CLUSTER_DECIMALS)
    order = np.lexsort((other, states, inv))
    inv_s, st_s, ot_s, c_s = inv[order], states[order], other[order], cond[order]
    bounds = np.searchsorted(inv_s, np.arange(n + 1))
    seen: dict[bytes, int] = {}
    out = np.empty(n, dtype=np.int64)
    for h in range(n):
        lo, hi = bounds[h], bounds[h + 1]
        key = st_s[lo:hi].tobytes() + ot_s[lo:hi].tobytes() + c_s[lo:hi].tobytes()
        out[h] = seen.setdefault(key, len(seen))
    return out
