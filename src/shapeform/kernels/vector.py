"""The environments' hot loops: one group's start and step, and many groups in one call.

``shapeform.env.ShapeFormationEnv`` steps its one group with ``start_group`` and
``step_group``; ``shapeform.vector.VectorEnv`` steps ``G`` independent groups with
``reset_groups`` and ``step_groups``, which run the same two functions group by group, so a
group of the vector environment is the single environment, draw for draw. The twin is
``shapeform.reference.vector``.

Arrays, for ``G`` groups of ``n`` agents on a task (``shapeform.task.Task``) with ``L``
padded cells and ``m`` free cells:

- ``grids``  int8[G, L]: each group's padded grid (0 empty, 1 agent, 2 blocked);
- ``pos``    int64[G, n]: the agents' padded cells, in agent order;
- ``free``   int64[G, m]: each group's free cells, shuffled in place by its random starts
  (``kernels.simulator.random_start``); a seeded reset puts them back in row-major order;
- ``states`` uint64[G]: one SplitMix64 stream per group (its only randomness: the starts);
- ``start_goal`` bool[G]: the group's current start is already a goal;
- ``cycles`` int64[G]: steps since the group's start.

One step of a group (``ShapeFormationEnv``'s contract): the moves, then the observations
and the goal test; ``done = start_goal or formed``; reward 1.0 iff formed and the start was
not a goal; truncated iff not done and ``cycles >= max_cycles``. In ``step_groups`` a group
that is done or truncated is put at a fresh random start at once (its last observation is
saved in ``final_obs`` first).

The per-group functions take the ``[G, ...]`` arrays and a group index ``g`` rather than
row slices: a slice costs a reference-count pair per call, and slicing four rows a step
halved the throughput. So ``move_group`` and ``goal_group`` are ``simulator``'s
``apply_actions`` and ``is_goal`` written for row ``g`` (the twin and the tests hold them
to the contract's ``step`` and ``is_goal``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shapeform.kernels.simulator import random_start


@njit(cache=True)
def move_group(grids, pos, actions, g, moves):
    """Group ``g``'s actions carried out one agent at a time, in agent order: an agent moves
    iff its target cell is empty at that moment (branch-free, as ``apply_actions``)."""
    for i in range(pos.shape[1]):
        p = pos[g, i]
        q = p + moves[actions[g, i]]
        free = np.int8(grids[g, q] == 0)
        grids[g, p] = 1 - free
        grids[g, q] = grids[g, q] | free
        pos[g, i] = p + free * (q - p)


@njit(cache=True)
def observe_group(grids, pos, g, nbr, obs):
    """``obs[g, i]``: the observation code ``sum_k grid[p + nbr[k]] 3**k`` of agent ``i``."""
    for i in range(pos.shape[1]):
        p = pos[g, i]
        code = 0
        weight = 1
        for k in range(8):
            code += grids[g, p + nbr[k]] * weight
            weight *= 3
        obs[g, i] = code


@njit(cache=True)
def goal_group(grids, pos, g, goal_offsets, goal_info, wp, width, height):
    """True if group ``g``'s occupied cells equal a goal variant translated inside the grid
    (the anchor test of ``shapeform.task``: occupancy first, then the bounds)."""
    first = pos[g, 0]
    for i in range(1, pos.shape[1]):
        first = min(first, pos[g, i])
    for v in range(goal_offsets.shape[0]):
        ok = True
        for k in range(1, goal_offsets.shape[1]):
            if grids[g, first + goal_offsets[v, k]] != 1:
                ok = False
                break
        if ok:
            r = first // wp - 1
            c0 = first % wp - 1 - goal_info[v, 0]
            if c0 >= 0 and c0 + goal_info[v, 1] <= width and r + goal_info[v, 2] <= height:
                return True
    return False


@njit(cache=True)
def start_group(grids, pos, free, states, g, nbr, goal_offsets, goal_info, wp, width, height,
                obs):
    """A fresh random start for group ``g`` from its stream ``states[g]``, observed into
    ``obs[g]``. Returns whether the start is already a goal."""
    random_start(grids[g], pos[g], free[g], states[g:g + 1])
    observe_group(grids, pos, g, nbr, obs)
    return goal_group(grids, pos, g, goal_offsets, goal_info, wp, width, height)


@njit(cache=True)
def step_group(grids, pos, actions, g, nbr, moves, goal_offsets, goal_info, wp, width, height,
               obs):
    """One time step of group ``g``: the moves, then every agent's new observation into
    ``obs[g]``. Returns whether the agents now form the shape."""
    move_group(grids, pos, actions, g, moves)
    observe_group(grids, pos, g, nbr, obs)
    return goal_group(grids, pos, g, goal_offsets, goal_info, wp, width, height)


@njit(cache=True)
def reset_groups(grids, pos, free, states, start_goal, cycles, nbr, goal_offsets, goal_info,
                 wp, width, height, obs):
    """A fresh random start for every group, each from its own stream; ``obs[g]`` gets
    group ``g``'s observations."""
    for g in range(grids.shape[0]):
        start_goal[g] = start_group(grids, pos, free, states, g, nbr, goal_offsets, goal_info,
                                    wp, width, height, obs)
        cycles[g] = 0


@njit(cache=True)
def step_groups(grids, pos, free, states, start_goal, cycles, actions, max_cycles, nbr, moves,
                goal_offsets, goal_info, wp, width, height, obs, rewards, terminated,
                truncated, final_obs):
    """One step of every group (``actions``: int64[G, n], already checked), with the
    same-step autoreset: a group that ends is restarted at once and ``obs[g]`` is its new
    start, ``final_obs[g]`` its last observation (rows of groups that go on are left as
    they were). Writes ``rewards`` float64[G], ``terminated``, ``truncated`` bool[G];
    returns the number of groups that ended."""
    ended = 0
    for g in range(grids.shape[0]):
        # step_group's body: calling it, with its dozen arguments, cost 2.5x the step
        move_group(grids, pos, actions, g, moves)
        observe_group(grids, pos, g, nbr, obs)
        formed = goal_group(grids, pos, g, goal_offsets, goal_info, wp, width, height)
        cycles[g] += 1
        was_goal = start_goal[g]
        done = was_goal or formed
        rewards[g] = 1.0 if formed and not was_goal else 0.0
        terminated[g] = done
        cut = (not done) and cycles[g] >= max_cycles
        truncated[g] = cut
        if done or cut:
            for i in range(pos.shape[1]):
                final_obs[g, i] = obs[g, i]
            start_goal[g] = start_group(grids, pos, free, states, g, nbr, goal_offsets,
                                        goal_info, wp, width, height, obs)
            cycles[g] = 0
            ended += 1
    return ended
