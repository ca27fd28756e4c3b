"""Evaluation blocks stepped in lockstep, the actions chosen outside the kernels.

``shapeform.evaluate.evaluate_policy`` measures any policy, a network say, exactly as
``simulator.steps_to_goal`` measures a table: a *slot* runs the episodes of one evaluation
block one after another, from the block's own stream, with the same random starts
(``random_start_in`` on the slot's own copy of the free cells), the same goal test, cap
and censoring, and the same draws: before each step, one uniform per agent, in agent
order, exactly the draws ``agents.choose_actions`` makes. They are handed out
(``draw_uniforms``), so a policy that samples with them reproduces a table draw for draw,
and a policy that ignores them still sees the table's starts whenever its episodes last
as long. The actions come back from Python; ``advance`` carries them out in every active
slot at once.

Under perturbations (``perturb``, a ``tuple(rules.Perturbations)``) a slot draws what a
table's perturbed step draws, in the same order (``kernels.simulator``'s docstring): in
``draw_uniforms``, agent after agent, its reading with sensor errors (``noise.sense``, 2
draws; the policy is handed that reading) and then its action draw; in ``advance``, the
moves through ``noise.step_agents`` with the slot's stall counters. So a table sampled
from the handed-out draws gives, draw for draw, ``steps_to_goal``'s numbers for a policy
that reads (the uniform policy's kernel run reads no sensor, so there they differ).

Arrays, for ``S`` slots of ``n`` agents on a task with ``L`` padded cells and ``m`` free
cells, blocks of at most ``B`` episodes (one ``Slots`` value, a plain tuple from Python):

- ``grids`` int8[S, L], ``pos`` int64[S, n], ``free`` int64[S, m], ``states`` uint64[S]:
  each slot's run, as ``steps_to_goal`` keeps it (``pos`` -1 before the first start);
- ``steps`` int64[S]: steps of the slot's current episode;
- ``done`` int64[S]: episodes of the block finished; ``sizes`` int64[S]: episodes in it;
- ``active`` bool[S]: the slot has an episode under way (``done < sizes``);
- ``results`` int64[S, B]: episode ``e``'s steps (0 for a start that already is a goal;
  ``-1 - max_steps`` for a censored one), as ``steps_to_goal`` writes them;
- ``frozen`` int64[S, n]: the agents' stall counters, zero at every start.

The twin is ``shapeform.reference.lockstep``.
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from shapeform.kernels.agents import observe, uniform01
from shapeform.kernels.noise import sense, step_agents
from shapeform.kernels.rules import KernelTask, is_goal, senses_noise
from shapeform.kernels.simulator import random_start_in

Slots = namedtuple("Slots", ["grids", "pos", "free", "states", "steps", "done", "sizes",
                             "active", "results", "frozen"])
Slots.__doc__ = """The slots' state (see the module docstring)."""


@njit(cache=True)
def next_start(task, slots, s, obs):
    """Slot ``s``'s next episode: random starts, each one that already is a goal recorded
    as 0 steps, until one is not (observed into ``obs[s]``) or the block is finished.
    Sets ``active[s]``."""
    grids, pos, free, states = slots.grids, slots.pos, slots.free, slots.states
    while slots.done[s] < slots.sizes[s]:
        random_start_in(grids[s], pos[s], free[s], task.bounds, states[s:s + 1])
        slots.steps[s] = 0
        slots.frozen[s] = 0
        if not is_goal(grids[s], pos[s], task.goal_offsets, task.goal_info, task.wp,
                       task.width, task.height):
            for i in range(pos.shape[1]):
                obs[s, i] = observe(grids[s], pos[s, i], task.nbr)
            slots.active[s] = True
            return
        slots.results[s, slots.done[s]] = 0
        slots.done[s] += 1
    slots.active[s] = False


@njit(cache=True)
def start_slots(task, slots, obs):
    """Every slot's first episode (``task``: ``tuple(KernelTask)``, ``slots``:
    ``tuple(Slots)``; ``obs`` int64[S, n])."""
    task, slots = KernelTask(*task), Slots(*slots)
    for s in range(slots.grids.shape[0]):
        next_start(task, slots, s, obs)


@njit(cache=True)
def draw_uniforms(task, slots, u, obs, perturb):
    """``u[s, i]``: the draw ``choose_actions`` makes for agent ``i`` of every active slot's
    next step, from the slot's stream (rows of inactive slots are left as they were); with
    sensor errors in ``perturb``, first agent ``i``'s reading into ``obs[s, i]``."""
    task, slots = KernelTask(*task), Slots(*slots)
    states = slots.states
    reads = senses_noise(perturb)
    for s in range(states.shape[0]):
        if slots.active[s]:
            for i in range(u.shape[1]):
                if reads:
                    obs[s, i] = sense(slots.grids[s], slots.pos[s, i], task.nbr, perturb,
                                      states[s:s + 1])
                u[s, i] = uniform01(states[s:s + 1])


@njit(cache=True)
def advance(task, slots, actions, max_steps, obs, perturb):
    """One step of every active slot with ``actions[s]`` (int64[S, n], already checked):
    the moves (``noise.step_agents`` under ``perturb``), then the goal test; an episode that reaches the goal or ``max_steps``
    steps is recorded and the slot's next one started (``next_start``); ``obs[s]`` gets
    the active slots' observations. Returns the number of episodes recorded."""
    task, slots = KernelTask(*task), Slots(*slots)
    grids, pos, steps, done = slots.grids, slots.pos, slots.steps, slots.done
    recorded = 0
    for s in range(grids.shape[0]):
        if not slots.active[s]:
            continue
        step_agents(grids[s], pos[s], actions[s], task.moves, perturb, slots.frozen[s],
                    slots.states[s:s + 1])
        steps[s] += 1
        formed = is_goal(grids[s], pos[s], task.goal_offsets, task.goal_info, task.wp,
                         task.width, task.height)
        if formed or steps[s] >= max_steps:
            before = done[s]
            slots.results[s, done[s]] = steps[s] if formed else -1 - steps[s]
            done[s] += 1
            next_start(task, slots, s, obs)
            recorded += done[s] - before
        else:
            for i in range(pos.shape[1]):
                obs[s, i] = observe(grids[s], pos[s, i], task.nbr)
    return recorded
