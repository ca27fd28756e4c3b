"""The same corner, similar policies; no agent a fixed role (V-B's text, issue 21).

The paper (V-B): "the policies of agents that learned to form the same shape in the same
corner were similar. For example, groups that formed a square in the lower left corner had
similar performance whether the group contained agents that had trained together, agents
that had trained separately, or copies of the same agent. Despite learning to move to a
particular corner, agents did not learn a specific role within the group; they were
equally likely to end up in any position in the goal state."

Three measurements on a study's trained groups (each with its preferred corner):

- ``similarity``: the distance between two agents' tables is the visit-weighted mean total
  variation ``0.5 * sum_a |p(a|o) - q(a|o)|`` over the observations either visits in its
  own group's episodes (``visit_counts``); it is averaged over the pairs of agents of one
  group (*together*), of different groups with the same preferred corner (*apart, same
  corner*) and of groups with different corners (*apart, other corner*, the baseline);
- ``compositions``: at every corner preferred by two or more groups, groups made of agents
  trained *apart* (agent ``i`` from the ``i``-th of those groups, cyclically) and of
  *copies* of one agent (each group's agent 0 in every place), evaluated on the same starts
  as the groups trained *together*;
- ``roles``: in each group's finished episodes, which place of the formation each agent
  ends in (places: the formation's cells in (row, col) order); an agent has a fixed role
  when one place takes much more than ``1/n`` of its formations.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from itertools import combinations

import numpy as np
from scipy.stats import chi2_contingency

from shapeform.corner import formation_episodes
from shapeform.evaluate import steps_to_goal
from shapeform.policy import Policy, is_shared, policy_task
from shapeform.vector import VectorEnv

VISIT_STEPS = 4_000
"""Steps of each of ``VISIT_GROUPS`` simulated groups that count a policy's visits."""
VISIT_GROUPS = 64
ROLE_SHARE = 2.0
"""An agent takes a fixed role when one place of the formation takes more than
``ROLE_SHARE / n`` of its formations (``n`` agents: ``1/n`` each when no agent has one)."""


def visit_counts(policy: Policy, seed: int = 0, steps: int = VISIT_STEPS,
                 groups: int = VISIT_GROUPS) -> tuple[np.ndarray, np.ndarray]:
    """``(probabilities, visits)``: the policy's action probabilities ``[n, obs, actions]``
    and how often each agent saw each observation ``[n, obs]`` in its own episodes in the
    empty 7x7 world (``groups`` groups of ``steps`` steps each, fresh starts after every
    goal, at most 1,000 steps an episode; seeded by ``seed`` alone)."""
    probs = policy.probabilities()
    rng = np.random.default_rng(seed)
    env = VectorEnv(policy.shape_name, "7x7", num_envs=groups, seed=seed, max_cycles=1000)
    obs, _ = env.reset(seed=seed)
    n = probs.shape[0]
    visits = np.zeros(probs.shape[:2], dtype=np.int64)
    cum = np.cumsum(probs, axis=-1)
    agents = np.arange(n)
    for _ in range(steps):
        np.add.at(visits, (np.broadcast_to(agents, obs.shape), obs), 1)
        u = rng.random(obs.shape)[..., None]
        actions = (u > cum[agents[None, :], obs]).sum(axis=-1)
        obs, *_ = env.step(np.minimum(actions, probs.shape[-1] - 1))
    return probs, visits


def table_distance(p: np.ndarray, q: np.ndarray, weights: np.ndarray) -> float:
    """Visit-weighted mean total variation between two agents' tables ``[obs, actions]``
    (``weights`` ``[obs]``, e.g. both agents' visits): 0 for equal tables, 1 for tables
    that never pick the same action."""
    tv = 0.5 * np.abs(p - q).sum(axis=-1)
    total = weights.sum()
    return float(np.sum(weights * tv) / total) if total > 0 else 0.0


@dataclass(frozen=True)
class Member:
    """A trained group of a study: its index, preferred corner and policy."""

    group: int
    corner: str
    policy: Policy


def similarity(members: list[Member], seed: int = 0) -> dict[str, float]:
    """Mean table distance (``table_distance``, weighted by both agents' visits) over the
    pairs of agents of one group (``together``), of two groups with the same preferred
    corner (``apart_same``) and of two groups with different corners (``apart_other``);
    NaN where there is no such pair. ``*_pairs``: how many pairs each mean is over."""
    tables = [visit_counts(m.policy, seed) for m in members]
    kinds: dict[str, list[float]] = {"together": [], "apart_same": [], "apart_other": []}
    for a, (pa, va) in enumerate(tables):
        for i, j in combinations(range(pa.shape[0]), 2):
            kinds["together"].append(table_distance(pa[i], pa[j], va[i] + va[j]))
        for b in range(a + 1, len(tables)):
            pb, vb = tables[b]
            kind = "apart_same" if members[a].corner == members[b].corner else "apart_other"
            for i in range(pa.shape[0]):
                for j in range(pb.shape[0]):
                    kinds[kind].append(table_distance(pa[i], pb[j], va[i] + vb[j]))
    out = {k: float(np.mean(v)) if v else float("nan") for k, v in kinds.items()}
    out.update({f"{k}_pairs": len(v) for k, v in kinds.items()})
    return out


def compositions(members: list[Member], episodes: int, seed: int,
                 max_steps: int) -> list[dict[str, object]]:
    """At every corner preferred by two or more groups: each group as trained
    (``together``), one group of agents from different groups (``apart``: agent ``i`` from
    the ``i``-th group of that corner, cyclically) and, per group, copies of its agent 0
    (``copies``), each on the same ``episodes`` starts (``seed``) at the cap ``max_steps``.
    One row each: corner, kind, the groups its agents came from, mean, median, censored."""
    rows: list[dict[str, object]] = []
    corners = sorted({m.corner for m in members})
    for corner in corners:
        mine = [m for m in members if m.corner == corner]
        if len(mine) < 2:
            continue
        n = mine[0].policy.n_agents
        made = [("together", [m.group] * n, m.policy) for m in mine]
        picks = [mine[i % len(mine)] for i in range(n)]
        apart = np.stack([p.policy.per_agent()[i] for i, p in enumerate(picks)])
        made.append(("apart", [p.group for p in picks],
                     replace(mine[0].policy, theta=apart, agents=n)))
        for m in mine:          # agent 0's table shared by all n
            copies = m.policy.per_agent()[:1].copy()
            made.append(("copies", [m.group] * n, replace(m.policy, theta=copies, agents=n)))
        for kind, groups, policy in made:
            stats = steps_to_goal(policy_task(policy), policy, episodes, seed, max_steps)
            rows.append({"corner": corner, "kind": kind, "groups": groups,
                         "mean": stats.mean, "median": stats.median,
                         "censored": stats.censored})
    return rows


def places(cells: np.ndarray) -> np.ndarray:
    """Each agent's place in each formation: ``cells`` int ``[episodes, n, 2]`` (final
    cells, agent order) -> int ``[episodes, n]``, the rank of the agent's cell among the
    formation's cells in (row, col) order."""
    keys = cells[..., 0] * 10_000 + cells[..., 1]
    return np.argsort(np.argsort(keys, axis=1), axis=1)


def roles(policy: Policy, episodes: int, seed: int, max_steps: int) -> dict[str, object]:
    """Which place each agent ends in over the group's finished episodes (``places``):
    ``table`` ``[agent][place]`` counts, ``max_share`` (the largest share of one agent's
    formations in one place), ``chi2_p`` (the p-value of independence of agent and place;
    1.0 when undefined) and ``formations`` (finished episodes)."""
    raw, cells = formation_episodes(policy_task(policy), policy, episodes, seed, max_steps)
    return place_table(cells[raw >= 0], policy.n_agents)


def place_table(cells: np.ndarray, n: int) -> dict[str, object]:
    """``roles``' statistics of the final cells ``[formations, n, 2]`` of finished
    episodes."""
    table = np.zeros((n, n), dtype=np.int64)
    if len(cells):
        ranks = places(cells)
        for agent in range(n):
            table[agent] = np.bincount(ranks[:, agent], minlength=n)
    formations = len(cells)
    share = float(table.max() / formations) if formations else float("nan")
    usable = table[:, table.sum(axis=0) > 0]
    p = float(chi2_contingency(usable)[1]) if usable.shape[1] > 1 and formations else 1.0
    return {"table": table.tolist(), "max_share": share, "chi2_p": p,
            "formations": formations}


def study(members: list[Member], episodes: int, seed: int, max_steps: int,
          role_episodes: int) -> dict[str, object]:
    """All three measurements of a study's groups (see the module docstring): the
    compositions on ``episodes`` starts, the places over ``role_episodes`` episodes."""
    per_group = []
    for m in members:
        r = roles(m.policy, role_episodes, seed, max_steps)
        per_group.append({"group": m.group, "corner": m.corner,
                          "shared": m.policy.shared or is_shared(m.policy.theta), **r})
    return {"similarity": similarity(members, seed),
            "compositions": compositions(members, episodes, seed, max_steps),
            "roles": per_group, "agents": members[0].policy.n_agents if members else 0,
            "episodes": episodes, "role_episodes": role_episodes, "max_steps": max_steps}
