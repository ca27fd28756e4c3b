"""The environments' hot loops: one instance's start and step, and many instances in one call.

``shapeform.env.ShapeFormationEnv`` steps its one instance with ``start_instance`` and
``step_instance``; ``shapeform.vector.VectorEnv`` steps ``G`` independent instances with
``reset_instances`` and ``step_instances``, which run the same two functions instance by
instance, so an instance of the vector environment is the single environment, draw for
draw. The twin is
``shapeform.reference.vector``.

Arrays, for ``G`` instances of ``n`` agents on a task (``shapeform.task.Task``) with ``L``
padded cells and ``m`` free cells:

- ``grids``  int8[G, L]: each instance's padded grid (0 empty, 1 agent, 2 blocked);
- ``pos``    int64[G, n]: the agents' padded cells, in agent order;
- ``free``   int64[G, m]: each instance's free cells, shuffled in place by its random starts
  (``kernels.simulator.random_start``); a seeded reset puts them back in row-major order;
- ``states`` uint64[G]: one SplitMix64 stream per instance (its starts and, under
  perturbations, their draws);
- ``start_goal`` bool[G]: the instance's current start is already a goal (only where every
  start is one, see below);
- ``cycles`` int64[G]: steps since the instance's start;
- ``goal_starts`` int64[G]: how many starts of the instance were already a goal and were
  drawn again (the environments' episodes never start formed: ``instance_start``);
- ``frozen`` int64[G, n]: the agents' stall counters (``noise.step_agents``), zeroed at
  every start.

A start is drawn again while it already is a goal, up to ``GOAL_REDRAWS`` times in a row:
such a start is an episode of 0 steps (SEMANTICS.md's evaluation), which an environment
cannot hand over (``reset`` returns no ``terminated``), so the environment counts it in
``goal_starts`` instead and its episodes are the others, each of at least one step. Only a
task in which (nearly) every start is a goal, a single agent say, still starts formed
after ``GOAL_REDRAWS`` draws; then ``start_goal`` is set and that episode ends after one
step without reward.

Perturbations (every entry point's ``perturb``, a ``rules.Perturbations`` as a plain
tuple): the moves are ``noise.step_agents``'s and every observation the environment
returns is ``noise.sense``'s reading, so an instance's draws, in order, are: at a
start, the start's (with its redraws), then each agent's reading (agent order); at a step,
the moves' (agent order), then each agent's reading, then, if the instance ended, its
restart's as at a start.

One step of an instance (``ShapeFormationEnv``'s contract): the moves, then the observations
and the goal test; ``done = start_goal or formed``; reward 1.0 iff formed and the start was
not a goal; truncated iff not done and ``cycles >= max_cycles``. In ``step_instances`` an instance
that is done or truncated is put at a fresh random start at once (its last observation is
saved in ``final_obs`` first).

The per-instance functions take the ``[G, ...]`` arrays and an instance index ``g`` rather than
row slices where they loop over agents (a slice costs a reference-count pair per call);
the goal test is ``rules.is_goal`` on the instance's rows and the outcome
``rules.episode_outcome``, the rules every kernel shares.

The instances' arrays travel as one ``InstanceArrays`` value and a step's outputs as one
``StepOut``; the task as a ``rules.KernelTask`` (``Task.kernel()``); from Python, as plain
tuples of them (see the entry points).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, typeof

from shapeform.kernels.noise import sense, step_agents
from shapeform.kernels.rules import KernelTask, acts_noise, episode_outcome, is_goal, senses_noise
from shapeform.kernels.simulator import random_start

InstanceArrays = namedtuple("InstanceArrays", ["grids", "pos", "free", "states",
                                               "start_goal", "cycles", "goal_starts", "frozen"])
InstanceArrays.__doc__ = """The ``G`` instances' state (see the module docstring): ``grids``
int8[G, L], ``pos`` int64[G, n], ``free`` int64[G, m], ``states`` uint64[G],
``start_goal`` bool[G], ``cycles`` int64[G], ``goal_starts`` int64[G], ``frozen``
int64[G, n]."""

GOAL_REDRAWS = 1000
"""Goal starts drawn again in a row before one is kept (see the module docstring): a task
with a start that is not a goal keeps a goal start with a probability of at most about
``(1 - 1/C(m, n)) ** 1000``."""


def plain_task(task: KernelTask) -> tuple:
    """``task`` as the entry points take it: a plain tuple."""
    return tuple(task)

StepOut = namedtuple("StepOut", ["obs", "rewards", "terminated", "truncated", "final_obs"])
StepOut.__doc__ = """What a step writes: ``obs`` int64[G, n], ``rewards`` float64[G],
``terminated`` and ``truncated`` bool[G], ``final_obs`` int64[G, n] (the last observation
of an instance that ended, before its restart)."""


@njit(cache=True)
def move_instance(grids, pos, actions, g, moves):
    """Instance ``g``'s actions carried out one agent at a time, in agent order: an agent moves
    iff its target cell is empty at that moment (branch-free, as ``apply_actions``)."""
    for i in range(pos.shape[1]):
        p = pos[g, i]
        q = p + moves[actions[g, i]]
        free = np.int8(grids[g, q] == 0)
        grids[g, p] = 1 - free
        grids[g, q] = grids[g, q] | free
        pos[g, i] = p + free * (q - p)


@njit(cache=True)
def observe_instance(grids, pos, g, nbr, obs):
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
def sense_instance(grids, pos, g, nbr, perturb, states, obs):
    """``obs[g, i]``: agent ``i``'s reading with sensor errors (``noise.sense``, from
    the instance's stream ``states[g]``), agent after agent."""
    for i in range(pos.shape[1]):
        obs[g, i] = sense(grids[g], pos[g, i], nbr, perturb, states[g:g + 1])


@njit(cache=True)
def act_instance(grids, pos, actions, g, moves, instances, perturb):
    """Instance ``g``'s moves: ``move_instance``, or under perturbations that act on moves
    ``noise.step_agents`` on its rows (its stall counters and stream)."""
    if acts_noise(perturb):
        step_agents(grids[g], pos[g], actions[g], moves, perturb, instances.frozen[g],
                    instances.states[g:g + 1])
    else:
        move_instance(grids, pos, actions, g, moves)


@njit(cache=True)
def look_instance(grids, pos, g, nbr, perturb, states, obs):
    """Instance ``g``'s observations: ``observe_instance``, or ``sense_instance`` under
    sensor errors."""
    if senses_noise(perturb):
        sense_instance(grids, pos, g, nbr, perturb, states, obs)
    else:
        observe_instance(grids, pos, g, nbr, obs)


@njit(cache=True)
def instance_start(task, instances, g, obs, perturb):
    """A fresh random start for instance ``g`` (of the ``InstanceArrays`` value ``instances``) from
    its stream ``states[g]``, drawn again while it already is a goal (at most
    ``GOAL_REDRAWS`` times; each counted in ``goal_starts[g]``), observed into ``obs[g]``
    (a reading under ``perturb``); ``start_goal[g]`` and ``cycles[g]`` are set, the stall
    counters zeroed. Returns whether the start is a goal."""
    grids, pos = instances.grids, instances.pos
    redraws = 0
    while True:
        random_start(grids[g], pos[g], instances.free[g], instances.states[g:g + 1])
        formed = is_goal(grids[g], pos[g], task.goal_offsets, task.goal_info, task.wp,
                         task.width, task.height)
        if not formed or redraws == GOAL_REDRAWS:
            break
        redraws += 1
    instances.goal_starts[g] += redraws
    instances.frozen[g] = 0
    look_instance(grids, pos, g, task.nbr, perturb, instances.states, obs)
    instances.start_goal[g] = formed
    instances.cycles[g] = 0
    return formed


# The entry points below are called once per environment step, from Python. They take the
# task, the instances and the outputs as plain tuples (``tuple(value)``) and name them inside:
# numba's dispatcher types a namedtuple argument in Python, about 5 us a call (measured),
# which would cost a single environment a third of its speed; a plain tuple takes its
# fast path. In their loops they read the arrays out of the values once, before the
# loop: an array read out of a tuple costs a reference-count pair each time.

@njit(cache=True)
def start_instance(task, instances, g, obs, perturb):
    """``instance_start`` for instance ``g`` (``task``: ``plain_task(KernelTask)``, ``instances``:
    ``tuple(InstanceArrays)``, ``perturb``: ``tuple(rules.Perturbations)``)."""
    return instance_start(KernelTask(*task), InstanceArrays(*instances), g, obs, perturb)


@njit(cache=True)
def step_instance(task, instances, actions, g, max_cycles, obs, perturb):
    """One time step of instance ``g`` without the restart (the single environment's): the
    moves, every agent's new observation into ``obs[g]``, then the goal test. Returns
    ``rules.episode_outcome``'s ``(reward, terminated, truncated)``."""
    task, instances = KernelTask(*task), InstanceArrays(*instances)
    grids, pos, cycles = instances.grids, instances.pos, instances.cycles
    act_instance(grids, pos, actions, g, task.moves, instances, perturb)
    look_instance(grids, pos, g, task.nbr, perturb, instances.states, obs)
    formed = is_goal(grids[g], pos[g], task.goal_offsets, task.goal_info, task.wp,
                     task.width, task.height)
    cycles[g] += 1
    return episode_outcome(formed, instances.start_goal[g], cycles[g], max_cycles)


@njit(cache=True)
def reset_instances(task, instances, obs, perturb):
    """A fresh random start for every instance, each from its own stream; ``obs[g]`` gets
    instance ``g``'s observations (the arguments as ``start_instance``'s)."""
    task, instances = KernelTask(*task), InstanceArrays(*instances)
    for g in range(instances.grids.shape[0]):
        instance_start(task, instances, g, obs, perturb)


@njit(cache=True)
def step_instances(task, instances, actions, max_cycles, out, perturb):
    """One step of every instance (``actions``: int64[G, n], already checked), with the
    same-step autoreset: each instance's step is ``step_instance``'s, and an instance that ends is
    restarted at once: ``out.obs[g]`` is its new start, ``out.final_obs[g]`` its last
    observation (rows of instances that go on are left as they were); ``out``:
    ``tuple(StepOut)``, the other arguments as ``step_instance``'s. Returns the number of
    instances that ended."""
    named, instances = KernelTask(*task), InstanceArrays(*instances)
    grids, pos, start_goal, cycles = instances.grids, instances.pos, instances.start_goal, \
        instances.cycles
    states = instances.states
    obs, rewards, terminated, truncated, final_obs = out
    _, _, _, nbr, moves, goal_offsets, goal_info, _, _, wp, width, height = task
    acting, sensing = acts_noise(perturb), senses_noise(perturb)
    ended = 0
    for g in range(grids.shape[0]):
        # step_instance's body (a call, with the arrays it needs, cost 2.5x the step)
        if acting:
            act_instance(grids, pos, actions, g, moves, instances, perturb)
        else:
            move_instance(grids, pos, actions, g, moves)
        if sensing:
            sense_instance(grids, pos, g, nbr, perturb, states, obs)
        else:
            observe_instance(grids, pos, g, nbr, obs)
        formed = is_goal(grids[g], pos[g], goal_offsets, goal_info, wp, width, height)
        cycles[g] += 1
        reward, done, cut = episode_outcome(formed, start_goal[g], cycles[g], max_cycles)
        rewards[g] = reward
        terminated[g] = done
        truncated[g] = cut
        if done or cut:
            for i in range(pos.shape[1]):
                final_obs[g, i] = obs[g, i]
            instance_start(named, instances, g, obs, perturb)
            ended += 1
    return ended


def compiled(kernel, *args):
    """``kernel``'s compiled specialisation for the types of ``args`` (an example call):
    a callable that skips the dispatcher's typing of the arguments on every call. Typing
    two tuples of arrays costs about as much as a single environment's step itself
    (measured: benchmarks/peers.py), so ``ShapeFormationEnv`` binds its step once. The
    callable takes arguments of exactly those types; without JIT (``NUMBA_DISABLE_JIT=1``)
    it is ``kernel`` itself."""
    if not hasattr(kernel, "compile"):
        return kernel
    return kernel.compile(tuple(typeof(a) for a in args))
