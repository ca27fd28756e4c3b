"""Explicit finite Dec-POMDP models (ALGORITHMS.md section 6-7).

A model is the tuple ``<A, X, {U_i}, P, R, {Y_i}, O, h>`` of the paper's section III with the
horizon left to the planners. Indices follow the MADP toolbox: a *joint* action (or joint
observation) is one integer in mixed radix with the **last agent fastest**, so for two agents
with 5 actions each ``ja = 5 * u_0 + u_1``.

Sparse where the models are sparse: transitions and observations are stored as sorted
coordinate lists (the shape-formation model is deterministic, so each has exactly one
entry per row); rewards as the dense expected immediate reward ``R[ja, s]``.

Two constructors build models from their definitions rather than from files:

- :func:`dectiger`: the DecTiger problem of Nair et al. (IJCAI 2003), used by the
  always-on tests.
- :func:`shape_formation_model`: a small shape-formation instance, generated from the
  simulator's own ``step``, ``observe`` and ``is_goal`` (``shapeform.reference``) so that
  the model and the simulator cannot disagree.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from shapeform import reference
from shapeform.errors import ShapeformError

PROB_TOL = 1e-6
"""How far a row of ``T`` or ``O`` may sum from 1 (files carry rounded decimals)."""


@dataclass(frozen=True)
class Successors:
    """For every ``(ja, s)`` the distribution over ``(s', jo)``, as a compressed row list.

    Row ``k = ja * S + s`` holds entries ``ptr[k] : ptr[k + 1]`` of ``next_state`` (int64),
    ``obs`` (int64 ``(nnz, n_agents)``, each agent's own observation index) and ``prob``
    (``T(s'|s,ja) * O(jo|ja,s')``, float64). Entries of probability 0 are left out.
    """

    ptr: np.ndarray
    next_state: np.ndarray
    obs: np.ndarray
    prob: np.ndarray


@dataclass(frozen=True, eq=False)
class DecPOMDP:
    """An explicit Dec-POMDP.

    Names are tuples of strings; ``actions[i]`` and ``observations[i]`` are agent ``i``'s.
    ``start``: float64 ``(S,)``, the initial state distribution ``b0``.
    ``trans``: ``(ja, s, s', p)`` coordinate list, four 1-D arrays sorted by ``(ja, s, s')``.
    ``obs``: ``(ja, s', jo, p)`` coordinate list, sorted by ``(ja, s', jo)``.
    ``reward``: float64 ``(JA, S)``, expected immediate reward ``R(s, ja)`` (a file's
    ``R(s, ja, s', jo)`` is averaged over ``T`` and ``O`` when read; costs are negated).
    ``observation_codes``: for the shape-formation model, per agent an int64 array giving
    the simulator's observation code (0..6560) of each observation index; else None.
    """

    agents: tuple[str, ...]
    states: tuple[str, ...]
    actions: tuple[tuple[str, ...], ...]
    observations: tuple[tuple[str, ...], ...]
    discount: float
    start: np.ndarray
    trans: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    obs: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    reward: np.ndarray
    name: str = "model"
    observation_codes: tuple[np.ndarray, ...] | None = field(default=None, repr=False)

    # -- sizes ------------------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_actions(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.actions)

    @property
    def n_observations(self) -> tuple[int, ...]:
        return tuple(len(o) for o in self.observations)

    @property
    def n_joint_actions(self) -> int:
        return int(np.prod(self.n_actions))

    @property
    def n_joint_observations(self) -> int:
        return int(np.prod(self.n_observations))

    # -- joint indices (last agent fastest, as MADP) ----------------------------------
    def joint_action(self, actions: np.ndarray) -> np.ndarray:
        """Joint action index of per-agent actions; ``actions`` int ``(..., n_agents)``."""
        return _to_joint(np.asarray(actions), self.n_actions)

    def split_action(self, ja: np.ndarray) -> np.ndarray:
        """Per-agent actions ``(..., n_agents)`` of joint action indices."""
        return _from_joint(np.asarray(ja), self.n_actions)

    def joint_observation(self, obs: np.ndarray) -> np.ndarray:
        return _to_joint(np.asarray(obs), self.n_observations)

    def split_observation(self, jo: np.ndarray) -> np.ndarray:
        return _from_joint(np.asarray(jo), self.n_observations)

    # -- derived structures -----------------------------------------------------------
    @cached_property
    def successors(self) -> Successors:
        """``T * O`` joined on ``(ja, s')``: what the planners iterate over."""
        t_ja, t_s, t_next, t_p = self.trans
        o_ja, o_next, o_jo, o_p = self.obs
        S = self.n_states
        # O rows keyed by ja * S + s'; both lists are sorted by that key.
        o_key = o_ja * S + o_next
        o_ptr = np.searchsorted(o_key, np.arange(self.n_joint_actions * S + 1))
        t_key = t_ja * S + t_next
        counts = o_ptr[t_key + 1] - o_ptr[t_key]
        rep = np.repeat(np.arange(t_key.size), counts)
        starts = np.repeat(o_ptr[t_key], counts)
        within = np.arange(rep.size) - np.repeat(np.cumsum(counts) - counts, counts)
        oi = starts + within
        prob = t_p[rep] * o_p[oi]
        keep = prob > 0
        rep, oi, prob = rep[keep], oi[keep], prob[keep]
        row = t_ja[rep] * S + t_s[rep]
        order = np.argsort(row, kind="stable")
        row, rep, oi, prob = row[order], rep[order], oi[order], prob[order]
        ptr = np.searchsorted(row, np.arange(self.n_joint_actions * S + 1))
        return Successors(
            ptr=ptr.astype(np.int64),
            next_state=t_next[rep].astype(np.int64),
            obs=self.split_observation(o_jo[oi]).reshape(-1, self.n_agents).astype(np.int64),
            prob=prob,
        )

    def dense_transitions(self) -> np.ndarray:
        """``T[ja, s, s']`` as a dense float64 array (small models only)."""
        out = np.zeros((self.n_joint_actions, self.n_states, self.n_states))
        t_ja, t_s, t_next, t_p = self.trans
        np.add.at(out, (t_ja, t_s, t_next), t_p)
        return out

    def dense_observations(self) -> np.ndarray:
        """``O[ja, s', jo]`` as a dense float64 array (small models only)."""
        out = np.zeros((self.n_joint_actions, self.n_states, self.n_joint_observations))
        o_ja, o_next, o_jo, o_p = self.obs
        np.add.at(out, (o_ja, o_next, o_jo), o_p)
        return out

    @cached_property
    def state_observations(self) -> np.ndarray | None:
        """Int64 ``(S, n_agents)``: each agent's observation of state ``s`` when the
        observation is a deterministic function of the state alone (as in shape formation),
        else None. Used to give a memoryless policy its observation of the start state."""
        o_ja, o_next, o_jo, o_p = self.obs
        if not np.allclose(o_p, 1.0):
            return None
        if o_ja.size != self.n_joint_actions * self.n_states:
            return None
        jo = np.full(self.n_states, -1, dtype=np.int64)
        jo[o_next] = o_jo
        if np.any(jo[o_next] != o_jo) or np.any(jo < 0):
            return None
        return self.split_observation(jo).reshape(self.n_states, self.n_agents).astype(np.int64)

    def summary(self) -> dict[str, int]:
        """Sizes, as the issue counts them (transitions = nonzero ``T`` entries)."""
        return {
            "agents": self.n_agents,
            "states": self.n_states,
            "joint_actions": self.n_joint_actions,
            "joint_observations": self.n_joint_observations,
            "transitions": int(np.count_nonzero(self.trans[3])),
            "observation_entries": int(np.count_nonzero(self.obs[3])),
        }

    def validate(self, source: str | None = None) -> None:
        """Check that ``b0`` and every ``T``/``O`` row are distributions (to ``PROB_TOL``)."""
        where = source or self.name
        S, JA = self.n_states, self.n_joint_actions
        if self.start.shape != (S,) or np.any(self.start < -PROB_TOL):
            raise ShapeformError(f"{where}: the start distribution is not a vector of {S} probs")
        if abs(float(self.start.sum()) - 1.0) > PROB_TOL:
            raise ShapeformError(f"{where}: the start distribution sums to {self.start.sum():.9g}")
        for kind, (ja, s, _, p) in (("T", self.trans), ("O", self.obs)):
            if np.any(p < -PROB_TOL) or np.any(p > 1 + PROB_TOL):
                raise ShapeformError(f"{where}: a {kind} probability lies outside [0, 1]")
            sums = np.bincount(ja * S + s, weights=p, minlength=JA * S)
            bad = np.flatnonzero(np.abs(sums - 1.0) > PROB_TOL)
            if bad.size:
                a, st = divmod(int(bad[0]), S)
                what = "state" if kind == "T" else "end state"
                raise ShapeformError(
                    f"{where}: the {kind} row for joint action {self.joint_action_name(a)} "
                    f"and {what} {self.states[st]} sums to {sums[bad[0]]:.9g}, not 1 "
                    f"({bad.size} such rows)"
                )

    def joint_action_name(self, ja: int) -> str:
        parts = self.split_action(np.array(ja)).reshape(-1)
        return " ".join(self.actions[i][int(u)] for i, u in enumerate(parts))


def _to_joint(parts: np.ndarray, radices: tuple[int, ...]) -> np.ndarray:
    out = np.zeros(parts.shape[:-1], dtype=np.int64)
    for i, r in enumerate(radices):
        out = out * r + parts[..., i]
    return out


def _from_joint(joint: np.ndarray, radices: tuple[int, ...]) -> np.ndarray:
    joint = joint.astype(np.int64)
    out = np.zeros(joint.shape + (len(radices),), dtype=np.int64)
    for i in range(len(radices) - 1, -1, -1):
        out[..., i] = joint % radices[i]
        joint = joint // radices[i]
    return out


def coo_sorted(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A coordinate list sorted by ``(a, b, c)`` with zero entries dropped."""
    a, b, c = (np.asarray(x, dtype=np.int64) for x in (a, b, c))
    p = np.asarray(p, dtype=np.float64)
    keep = p != 0
    a, b, c, p = a[keep], b[keep], c[keep], p[keep]
    order = np.lexsort((c, b, a))
    return a[order], b[order], c[order], p[order]


def models_equal(x: DecPOMDP, y: DecPOMDP, atol: float = 1e-12) -> bool:
    """True if two models have the same names, discount, start, ``T``, ``O`` and ``R``."""
    same_names = (
        x.agents == y.agents
        and x.states == y.states
        and x.actions == y.actions
        and x.observations == y.observations
    )
    if not same_names or abs(x.discount - y.discount) > atol:
        return False
    if not np.allclose(x.start, y.start, atol=atol, rtol=0):
        return False
    for u, v in ((x.trans, y.trans), (x.obs, y.obs)):
        if u[0].shape != v[0].shape:
            return False
        if not all(np.array_equal(p, q) for p, q in zip(u[:3], v[:3])):
            return False
        if not np.allclose(u[3], v[3], atol=atol, rtol=0):
            return False
    return bool(np.allclose(x.reward, y.reward, atol=atol, rtol=0))


# -- DecTiger (Nair et al. 2003) ------------------------------------------------------


def dectiger() -> DecPOMDP:
    """The DecTiger problem as published by Nair, Tambe, Yokoo, Pynadath and Marsella (2003).

    Two states (tiger behind the left or the right door), two agents with actions
    ``listen, open-left, open-right`` and observations ``hear-left, hear-right``.
    Listening costs 1 per agent (joint listen: -2); each agent hears the tiger's side
    correctly with probability 0.85, independently. Any door opening resets the problem
    (the tiger is placed uniformly at random, and observations are uninformative).
    Both open the tiger's door: -50; both open the treasure door: +20; different doors:
    -100; one opens the tiger's door while the other listens: -101; one opens the treasure
    door while the other listens: +9. Start uniform, discount 1.
    """
    states = ("tiger-left", "tiger-right")
    acts = ("listen", "open-left", "open-right")
    obsn = ("hear-left", "hear-right")
    listen, open_left, open_right = 0, 1, 2
    tiger_door = {0: open_left, 1: open_right}
    trans_rows, obs_rows, reward = [], [], np.zeros((9, 2))
    for a0, a1 in itertools.product(range(3), repeat=2):
        ja = 3 * a0 + a1
        for s in range(2):
            if a0 == listen and a1 == listen:
                trans_rows.append((ja, s, s, 1.0))
            else:
                trans_rows += [(ja, s, 0, 0.5), (ja, s, 1, 0.5)]
            for o0, o1 in itertools.product(range(2), repeat=2):
                if a0 == listen and a1 == listen:
                    p = (0.85 if o0 == s else 0.15) * (0.85 if o1 == s else 0.15)
                else:
                    p = 0.25
                obs_rows.append((ja, s, 2 * o0 + o1, p))
            opened = [a for a in (a0, a1) if a != listen]
            if not opened:
                r = -2.0
            elif len(opened) == 2 and a0 == a1:
                r = -50.0 if a0 == tiger_door[s] else 20.0
            elif len(opened) == 2:
                r = -100.0
            else:
                r = -101.0 if opened[0] == tiger_door[s] else 9.0
            reward[ja, s] = r
    t = np.array(trans_rows).T
    o = np.array(obs_rows).T
    return DecPOMDP(
        agents=("0", "1"),
        states=states,
        actions=(acts, acts),
        observations=(obsn, obsn),
        discount=1.0,
        start=np.full(2, 0.5),
        trans=coo_sorted(t[0], t[1], t[2], t[3]),
        obs=coo_sorted(o[0], o[1], o[2], o[3]),
        reward=reward,
        name="DecTiger",
    )


# -- shape formation ------------------------------------------------------------------

SHAPE_ACTION_NAMES = ("up", "right", "down", "left", "wait")


def observation_name(code: int) -> str:
    """The name a simulator observation code gets in a model and its ``.dpomdp`` file."""
    return f"y{code}"


def state_name(positions: tuple[tuple[int, int], ...]) -> str:
    return "_".join(f"r{r}c{c}" for r, c in positions)


MAX_MODEL_PAIRS = 4_000_000
"""The most (state, joint action) pairs ``shape_formation_model`` builds: a few hundred MB
and about a minute of stepping in Python."""


def shape_formation_model(world, shape, *, symmetric: bool = False) -> DecPOMDP:
    """The explicit Dec-POMDP of ``shape`` formed in ``world`` (ALGORITHMS.md section 6).

    States: ordered tuples of ``n = shape.n`` distinct free cells (agent ``i`` at
    ``state[i]``), in lexicographic order of the free cells' row-major indices. Joint
    actions: ``5**n``, each agent ``0 up, 1 right, 2 down, 3 left, 4 wait``. Transitions:
    deterministic, by ``shapeform.reference.step``. Observations: each agent's 8-neighbour
    code (``shapeform.reference.observe``) of the *new* state; only codes that occur are
    enumerated, in increasing order, and ``observation_codes`` keeps the code of each.
    Reward ``R(s, ja) = 1`` if the reached state is a goal (``reference.is_goal``), else 0.
    No reset; start uniform over all states; discount 1.
    """
    n = shape.n
    if n > world.n_free:
        raise ShapeformError(f"{shape.name}: {n} agents do not fit in {world.name}")
    states = math.perm(world.n_free, n)
    if states * 5**n > MAX_MODEL_PAIRS:
        raise ShapeformError(
            f"{shape.name} in {world.name}: the explicit model has {states:,} states x "
            f"{5**n:,} joint actions = {states * 5**n:,} pairs, more than the "
            f"{MAX_MODEL_PAIRS:,} it builds (each is stepped in Python)")
    free = world.free_cells()
    configs = list(itertools.permutations(free, n))
    index = {c: k for k, c in enumerate(configs)}
    S = len(configs)
    joint_actions = list(itertools.product(range(5), repeat=n))
    JA = len(joint_actions)
    next_state = np.zeros((JA, S), dtype=np.int64)
    goal = np.zeros(S, dtype=bool)
    codes = np.zeros((S, n), dtype=np.int64)
    for k, config in enumerate(configs):
        codes[k] = reference.observe(world, list(config))
        goal[k] = bool(reference.is_goal(world, shape, list(config), symmetric=symmetric))
    for k, config in enumerate(configs):
        for ja, acts in enumerate(joint_actions):
            new = tuple(tuple(p) for p in reference.step(world, list(config), list(acts)))
            next_state[ja, k] = index[new]
    # Only the codes of reached states are observations; with "wait" every state is reached.
    reached = np.unique(next_state)
    obs_codes = tuple(np.unique(codes[reached, i]) for i in range(n))
    obs_index = np.stack(
        [np.searchsorted(obs_codes[i], codes[:, i]) for i in range(n)], axis=1
    )
    n_obs = tuple(len(c) for c in obs_codes)
    state_jo = _to_joint(obs_index, n_obs)
    ja_grid = np.repeat(np.arange(JA), S)
    s_grid = np.tile(np.arange(S), JA)
    trans = coo_sorted(ja_grid, s_grid, next_state.reshape(-1), np.ones(JA * S))
    obs = coo_sorted(ja_grid, s_grid, state_jo[s_grid], np.ones(JA * S))
    reward = goal[next_state].astype(np.float64)
    return DecPOMDP(
        agents=tuple(str(i) for i in range(n)),
        states=tuple(state_name(c) for c in configs),
        actions=tuple(SHAPE_ACTION_NAMES for _ in range(n)),
        observations=tuple(tuple(observation_name(int(c)) for c in oc) for oc in obs_codes),
        discount=1.0,
        start=np.full(S, 1.0 / S),
        trans=trans,
        obs=obs,
        reward=reward,
        name=f"{shape.name}-in-{world.name}",
        observation_codes=obs_codes,
    )
