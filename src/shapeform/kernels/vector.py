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
row slices where they loop over agents (a slice costs a reference-count pair per call);
the goal test is ``rules.is_goal`` on the group's rows and the outcome
``rules.episode_outcome``, the rules every kernel shares.

The groups' arrays travel as one ``GroupArrays`` value and a step's outputs as one
``StepOut``; the task as a ``rules.KernelTask`` (``Task.kernel()``); from Python, as plain
tuples of them (see the entry points).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from shapeform.kernels.rules import KernelTask, episode_outcome, is_goal
from shapeform.kernels.simulator import random_start

GroupArrays = namedtuple("GroupArrays", ["grids", "pos", "free", "states", "start_goal",
                                         "cycles"])
GroupArrays.__doc__ = """The ``G`` groups' state (see the module docstring): ``grids``
int8[G, L], ``pos`` int64[G, n], ``free`` int64[G, m], ``states`` uint64[G],
``start_goal`` bool[G], ``cycles`` int64[G]."""

StepOut = namedtuple("StepOut", ["obs", "rewards", "terminated", "truncated", "final_obs"])
StepOut.__doc__ = """What a step writes: ``obs`` int64[G, n], ``rewards`` float64[G],
``terminated`` and ``truncated`` bool[G], ``final_obs`` int64[G, n] (the last observation
of a group that ended, before its restart)."""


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
            code += np.int64(grids[g, p + nbr[k]]) * weight
            weight *= 3
        obs[g, i] = code


@njit(cache=True)
def group_start(task, groups, g, obs):
    """A fresh random start for group ``g`` (of the ``GroupArrays`` value ``groups``) from
    its stream ``states[g]``, observed into ``obs[g]``; ``start_goal[g]`` and
    ``cycles[g]`` are set. Returns whether the start is already a goal."""
    grids, pos = groups.grids, groups.pos
    random_start(grids[g], pos[g], groups.free[g], groups.states[g:g + 1])
    observe_group(grids, pos, g, task.nbr, obs)
    formed = is_goal(grids[g], pos[g], task.goal_offsets, task.goal_info, task.wp,
                     task.width, task.height)
    groups.start_goal[g] = formed
    groups.cycles[g] = 0
    return formed


# The entry points below are called once per environment step, from Python. They take the
# task, the groups and the outputs as plain tuples (``tuple(value)``) and name them inside:
# numba's dispatcher types a namedtuple argument in Python, about 5 us a call (measured),
# which would cost a single environment a third of its speed; a plain tuple takes its
# fast path. In their loops they read the arrays out of the values once, before the
# loop: an array read out of a tuple costs a reference-count pair each time.

@njit(cache=True)
def start_group(task, groups, g, obs):
    """``group_start`` for group ``g`` (``task``: ``tuple(KernelTask)``, ``groups``:
    ``tuple(GroupArrays)``)."""
    return group_start(KernelTask(*task), GroupArrays(*groups), g, obs)


@njit(cache=True)
def step_group(task, groups, actions, g, max_cycles, obs):
    """One time step of group ``g`` without the restart (the single environment's): the
    moves, every agent's new observation into ``obs[g]``, then the goal test. Returns
    ``rules.episode_outcome``'s ``(reward, terminated, truncated)``."""
    task, groups = KernelTask(*task), GroupArrays(*groups)
    grids, pos, cycles = groups.grids, groups.pos, groups.cycles
    move_group(grids, pos, actions, g, task.moves)
    observe_group(grids, pos, g, task.nbr, obs)
    formed = is_goal(grids[g], pos[g], task.goal_offsets, task.goal_info, task.wp,
                     task.width, task.height)
    cycles[g] += 1
    return episode_outcome(formed, groups.start_goal[g], cycles[g], max_cycles)


@njit(cache=True)
def reset_groups(task, groups, obs):
    """A fresh random start for every group, each from its own stream; ``obs[g]`` gets
    group ``g``'s observations (the arguments as ``start_group``'s)."""
    task, groups = KernelTask(*task), GroupArrays(*groups)
    for g in range(groups.grids.shape[0]):
        group_start(task, groups, g, obs)


@njit(cache=True)
def step_groups(task, groups, actions, max_cycles, out):
    """One step of every group (``actions``: int64[G, n], already checked), with the
    same-step autoreset: each group's step is ``step_group``'s, and a group that ends is
    restarted at once: ``out.obs[g]`` is its new start, ``out.final_obs[g]`` its last
    observation (rows of groups that go on are left as they were); ``out``:
    ``tuple(StepOut)``, the other arguments as ``step_group``'s. Returns the number of
    groups that ended."""
    named, groups = KernelTask(*task), GroupArrays(*groups)
    grids, pos, start_goal, cycles = groups.grids, groups.pos, groups.start_goal, \
        groups.cycles
    obs, rewards, terminated, truncated, final_obs = out
    _, _, _, nbr, moves, goal_offsets, goal_info, _, _, wp, width, height = task
    ended = 0
    for g in range(grids.shape[0]):
        # step_group's body (a call, with the arrays it needs, cost 2.5x the step)
        move_group(grids, pos, actions, g, moves)
        observe_group(grids, pos, g, nbr, obs)
        formed = is_goal(grids[g], pos[g], goal_offsets, goal_info, wp, width, height)
        cycles[g] += 1
        reward, done, cut = episode_outcome(formed, start_goal[g], cycles[g], max_cycles)
        rewards[g] = reward
        terminated[g] = done
        truncated[g] = cut
        if done or cut:
            for i in range(pos.shape[1]):
                final_obs[g, i] = obs[g, i]
            group_start(named, groups, g, obs)
            ended += 1
    return ended
