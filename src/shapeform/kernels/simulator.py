"""The simulator's hot loops, compiled with numba: random starts, rollouts, the training
run (the agents' step is ``kernels.agents``, the perturbed one ``kernels.noise``).

Every top-level kernel takes the task as one value, a ``rules.KernelTask`` (see
``shapeform.task.Task`` for its arrays' layout), and its goal and reward come from
``rules``; the tests hold each kernel to the contract's independent reading in
``shapeform.reference``, draw for draw. All randomness comes from one SplitMix64 stream
whose 64-bit state lives in a ``uint64[1]`` array that the kernel advances; the reference
runs the same stream, so a seeded run gives the same trajectory in both, on any machine
and any backend.

Random draws, in order, per call:
- a random start: on a world set of ``K > 1`` worlds, first one draw ``w = floor(u K)``
  for the world (none on one world); then for ``i = 0 .. n-1`` one draw
  ``j = i + floor(u * (m - i))`` (a partial Fisher-Yates shuffle of that world's free
  cells, kept in place in ``free_idx``);
- a near-goal start (``near_goal_start``, a training option): the world draw as above,
  one draw for the goal placement, ``d`` draws choosing the displaced agents (a partial
  Fisher-Yates shuffle of the agents), then for each displaced agent draws of a free cell
  until one is empty (rejection);
- a time step: one draw ``u`` per agent, in agent order, mapped to an action through the
  cumulative policy row of that agent's observation.

Under perturbations (a ``rules.Perturbations``: the ``perturb`` argument of the rollouts,
``Training.perturb`` of the training run) a time step draws, in this order, each only when
its perturbation is on (all off: no draw more, so a seeded run is today's, bit for bit):

1. step 1, agent after agent: with sensor errors and a policy that reads observations, 2
   draws of 64 bits for its reading, cut into 16-bit numbers, the lowest first, one per
   cell ``k = 0..7`` (``noise.read_cells``: misread iff below
   ``rules.sensor_thresholds``), then its action draw ``u`` as above;
2. step 2, agent after agent (``noise.act_agents``), with one of stalls, activation and
   slips on: a frozen agent waits, no draw; else one draw if ``stall > 0`` (below
   ``stall``: it freezes for ``stall_steps`` steps, this one included), then one if
   ``activation < 1`` (at or above: it waits), then, for a move, one if ``slip > 0``
   (below: the move fails); then the contract's move. With two or more on
   (``noise.act_fields``): one draw for every agent, frozen or not, cut into 21-bit
   fields, the lowest first: the stall test (a frozen agent's is not read), the
   activation test, the slip test (a stay that slips stays), each against its
   probability times ``2**21``, rounded up (``noise.below21``). The stall counters are
   zero at every start.

The GPOMDP counts and HQL's update see the action the agent chose, also when it had to
wait: the perturbation is the environment's noise. Under perturbations every kernel steps
through ``noise.choose_perturbed`` and ``noise.act_agents`` (their settings and their
*kind*, ``noise.kind_of``, worked out once a call); without, through ``choose_actions`` and
``apply_actions``: the loop as it was before perturbations existed. (One helper holding
that choice for the three loops left an atomic reference count per array per step in
them: numba could not prune the counts across its branch, measured; so the choice stays in
each loop.) The training run, the benchmarked one, goes further: ``training_steps`` picks
once a call a loop compiled for its kind (``_training_loop``: slips, stalls, activation,
sensor errors at one rate; any other kind, and none, in the loop for any kind), so no test
of a perturbation that is off is left in those.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shapeform.kernels.agents import (
    apply_actions,
    choose_actions,
    uniform01,
)
from shapeform.kernels.noise import (
    FAST,
    IDLES,
    READS,
    SLIPS,
    STALLS,
    act_agents,
    act_setting,
    choose_perturbed,
    kind_of,
    sensor_setting,
)
from shapeform.kernels.rules import (
    is_goal,
    moved_counts,
    placement_counts,
    placement_index,
    training_restart,
)


@njit(cache=True)
def random_start(grid, pos, free_idx, state):
    """Clear the agents at ``pos`` from ``grid`` and place them on distinct random free
    cells, uniformly over ordered placements (partial Fisher-Yates on ``free_idx``)."""
    n = pos.shape[0]
    m = free_idx.shape[0]
    for i in range(n):
        if pos[i] >= 0:
            grid[pos[i]] = 0
    for i in range(n):
        j = i + np.int64(uniform01(state) * (m - i))
        tmp = free_idx[i]
        free_idx[i] = free_idx[j]
        free_idx[j] = tmp
        pos[i] = free_idx[i]
        grid[pos[i]] = 1


@njit(cache=True)
def draw_world(bounds, state):
    """The world of a start in a world set (``bounds``: int64[K+1], see
    ``random_start_in``): one draw ``w = floor(u K)`` with ``K > 1`` worlds, else 0 and no
    draw."""
    k = bounds.shape[0] - 1
    return np.int64(uniform01(state) * k) if k > 1 else 0


@njit(cache=True)
def random_start_in(grid, pos, free_idx, bounds, state):
    """A random start in one world of a world set (``shapeform.task``): with ``K > 1``
    worlds (``bounds``: int64[K+1], world ``w``'s free cells are
    ``free_idx[bounds[w]:bounds[w+1]]``) one draw ``w = floor(u K)`` picks the world, then
    ``random_start`` places the agents on its free cells. With one world there is no
    extra draw: exactly ``random_start``."""
    w = draw_world(bounds, state)
    random_start(grid, pos, free_idx[bounds[w]:bounds[w + 1]], state)


@njit(cache=True)
def near_goal_start(grid, pos, task, displaced, state):
    """A start near the goal (a training option): clear the agents, draw a world of the set
    (as ``random_start_in``) and one of its goal placements (``task.placements[p]``, the
    padded cells of placement ``p``; world ``w``'s are ``pbounds[w]:pbounds[w+1]``), put
    the agents on it, then move ``displaced`` agents, chosen uniformly, to uniformly random
    empty free cells of that world, one after the other. With ``displaced >= n`` the
    start has the distribution of ``random_start_in``'s (not its draws)."""
    free_idx, bounds, placements, pbounds = (task.free_idx, task.bounds, task.placements,
                                             task.pbounds)
    n = pos.shape[0]
    for i in range(n):
        if pos[i] >= 0:
            grid[pos[i]] = 0
    w = draw_world(bounds, state)
    lo = pbounds[w]
    p = lo + np.int64(uniform01(state) * (pbounds[w + 1] - lo))
    for i in range(n):
        pos[i] = placements[p, i]
        grid[pos[i]] = 1
    d = min(displaced, n)
    for i in range(d):
        j = i + np.int64(uniform01(state) * (n - i))
        tmp = pos[i]
        pos[i] = pos[j]
        pos[j] = tmp
    for i in range(d):
        grid[pos[i]] = 0
    f0 = bounds[w]
    m = bounds[w + 1] - f0
    for i in range(d):
        c = free_idx[f0 + np.int64(uniform01(state) * m)]
        while grid[c] != 0:
            c = free_idx[f0 + np.int64(uniform01(state) * m)]
        pos[i] = c
        grid[c] = 1


@njit(cache=True)
def training_start(grid, pos, task, near_goal, state):
    """A start of the training run: ``near_goal_start`` with ``near_goal`` displaced
    agents if ``near_goal > 0``, else ``random_start_in`` (the contract's run)."""
    if near_goal > 0:
        near_goal_start(grid, pos, task, near_goal, state)
    else:
        random_start_in(grid, pos, task.free_idx, task.bounds, state)

@njit(cache=True)
def steps_to_goal(task, cum, uniform, episodes, max_steps, state, steps_out, final_out,
                  perturb):
    """Run ``episodes`` episodes on ``task`` (a ``rules.KernelTask``), each from a fresh
    random start.

    ``steps_out[e]`` gets the number of steps until the configuration is a goal (0 if the
    start already is one); an episode still short of the goal after ``max_steps`` steps is
    censored and stored as ``-1 - max_steps``. If ``final_out`` has rows (int64[episodes,
    n]; pass ``n`` columns and 0 rows for none), ``final_out[e]`` gets the agents' padded
    cells when episode ``e`` ended, at its goal or at the cap (the corner report).
    Returns the number of censored episodes.
    """
    grid0, free_idx, bounds, nbr, moves, goal_offsets, goal_info, _, _, wp, width, height = task
    n_agents = goal_offsets.shape[1]
    grid = grid0.copy()
    pos = np.full(n_agents, -1, dtype=np.int64)
    obs = np.zeros(n_agents, dtype=np.int64)
    actions = np.zeros(n_agents, dtype=np.int64)
    frozen = np.zeros(n_agents, dtype=np.int64)
    sensing, acting = sensor_setting(perturb, uniform), act_setting(perturb)
    kind = kind_of(sensing, acting)
    censored = 0
    for e in range(episodes):
        random_start_in(grid, pos, free_idx, bounds, state)
        frozen[:] = 0
        t = 0
        done = is_goal(grid, pos, goal_offsets, goal_info, wp, width, height)
        while not done and t < max_steps:
            if kind != 0:
                choose_perturbed(grid, pos, nbr, cum, uniform, state, obs, actions, sensing, kind)
                act_agents(grid, pos, actions, moves, frozen, state, acting, kind)
            else:
                choose_actions(grid, pos, nbr, cum, uniform, state, obs, actions)
                apply_actions(grid, pos, actions, moves)
            t += 1
            done = is_goal(grid, pos, goal_offsets, goal_info, wp, width, height)
        if done:
            steps_out[e] = t
        else:
            steps_out[e] = -1 - t
            censored += 1
        if final_out.shape[0] > 0:
            for i in range(n_agents):
                final_out[e, i] = pos[i]
    return censored


@njit(cache=True)
def group_arrays(task):
    """A group's arrays before its first start: ``(grid, pos, obs, actions, frozen)``, the
    task's empty grid (a copy), the agents unplaced (``pos`` all -1) and their stall
    counters zero."""
    n_agents = task.goal_offsets.shape[1]
    return (task.grid0.copy(), np.full(n_agents, -1, dtype=np.int64),
            np.zeros(n_agents, dtype=np.int64), np.zeros(n_agents, dtype=np.int64),
            np.zeros(n_agents, dtype=np.int64))


@njit(cache=True)
def steps_to_hold(task, cum, uniform, episodes, max_steps, hold, state, steps_out, first_out,
                  perturb):
    """Run ``episodes`` episodes on ``task``, each from a fresh random start, until the
    shape is *held*: a goal at ``hold + 1`` consecutive observation times, ``t_G`` to
    ``t_G + hold`` (the paper's Problem 3.2, ``x^t`` in ``X_G`` for ``t >= t_G``, over a
    window of ``hold`` steps).

    ``steps_out[e]`` gets ``t_G``, the step at which the formation that then held first
    appeared (0 if the start is a goal that holds); the episode itself ends at
    ``t_G + hold``. A formation that appears at a step ``<= max_steps`` is followed to its
    end (up to ``hold`` steps past the cap); an episode with no held formation appearing by
    ``max_steps`` is censored and stored as ``-1 - max_steps``. ``first_out[e]`` gets the
    step of the episode's first formation (-1 if none), so the first formation held iff
    ``first_out[e] == steps_out[e]``. With ``hold = 0`` the episodes, the draws and
    ``steps_out`` are exactly ``steps_to_goal``'s. Returns the number of censored
    episodes.
    """
    _, free_idx, bounds, nbr, moves, goal_offsets, goal_info, _, _, wp, width, height = task
    grid, pos, obs, actions, frozen = group_arrays(task)
    sensing, acting = sensor_setting(perturb, uniform), act_setting(perturb)
    kind = kind_of(sensing, acting)
    censored = 0
    for e in range(episodes):
        random_start_in(grid, pos, free_idx, bounds, state)
        frozen[:] = 0
        t = 0
        run = 0 if is_goal(grid, pos, goal_offsets, goal_info, wp, width, height) else -1
        first = run
        while (run < 0 and t < max_steps) or (run >= 0 and t - run < hold):
            if kind != 0:
                choose_perturbed(grid, pos, nbr, cum, uniform, state, obs, actions, sensing, kind)
                act_agents(grid, pos, actions, moves, frozen, state, acting, kind)
            else:
                choose_actions(grid, pos, nbr, cum, uniform, state, obs, actions)
                apply_actions(grid, pos, actions, moves)
            t += 1
            if is_goal(grid, pos, goal_offsets, goal_info, wp, width, height):
                if run < 0:
                    run = t
                    if first < 0:
                        first = t
            else:
                run = -1
        if run >= 0:
            steps_out[e] = run
        else:
            steps_out[e] = -1 - max_steps
            censored += 1
        first_out[e] = first
    return censored


@njit(cache=True)
def training_walk(task, n_agents, near_goal, state):
    """A training run's first state, ``(grid, pos, obs, actions, frozen)``: a start."""
    grid = task.grid0.copy()
    pos = np.full(n_agents, -1, dtype=np.int64)
    training_start(grid, pos, task, near_goal, state)
    return (grid, pos, np.zeros(n_agents, dtype=np.int64), np.zeros(n_agents, dtype=np.int64),
            np.zeros(n_agents, dtype=np.int64))


ANY = -1
"""A training loop compiled for any kind of perturbations (``_training_loop``)."""


def _training_loop(kind: int):
    """``training_steps``'s loop compiled for one kind of perturbations (``noise.kind_of``;
    ``ANY``: for every kind, worked out at the call). A constant kind leaves no test of a
    perturbation that is off in the loop: measured faster than the loop for any kind
    (docs/benchmarks.md, "Perturbations"). The unperturbed run (kind 0) takes the loop for
    any kind, its perturbed steps skipped by one test a step: a loop of its own for it was
    measured 3-4 % slower (an unrelated difference in the code LLVM made). The same steps
    and draws for every kind; numba caches each (a closure's constant is part of its cache
    key)."""

    @njit(cache=True)
    def loop(task, walk, since, cum, uniform, training, state, m, rec_cells, rec_reward):
        _, _, _, nbr, moves, goal_offsets, goal_info, placements, _, wp, width, height = task
        grid, pos, obs, actions, frozen = walk
        reset_after, near_goal, slack, reward, perturb = training
        sensing, acting = sensor_setting(perturb, uniform), act_setting(perturb)
        on = kind_of(sensing, acting) if kind == ANY else kind
        n_agents = pos.shape[0]
        record = rec_cells.shape[0] > 0
        goals = 0
        # the intermediate goal, kept as counts of the agents on each placement (rules.near_shape's
        # answer, at the cost of the placements the moving agents join or leave)
        tables = placement_index(placements if slack > 0 else placements[:0], grid.shape[0], moves)
        cover, gain = tables
        counts = np.zeros(placements.shape[0], dtype=np.int64)
        before = pos.copy()
        need = n_agents - slack
        held = placement_counts(pos, cover, counts, need) if slack > 0 else 0
        for t in range(m):
            if slack > 0:
                before[:] = pos
            if on != 0:
                choose_perturbed(grid, pos, nbr, cum, uniform, state, obs, actions, sensing, on)
                act_agents(grid, pos, actions, moves, frozen, state, acting, on)
            else:
                choose_actions(grid, pos, nbr, cum, uniform, state, obs, actions)
                apply_actions(grid, pos, actions, moves)
            since += 1
            if slack > 0:
                held = moved_counts(pos, before, moves, gain, counts, need, held)
                reached = held > 0
            else:
                reached = is_goal(grid, pos, goal_offsets, goal_info, wp, width, height)
            if record:
                for i in range(n_agents):
                    rec_cells[t, i] = 5 * obs[i] + actions[i]
                rec_reward[t] = 1 if reached else 0
            if reached:
                goals += 1
            if training_restart(reached, since, reset_after, reward):
                training_start(grid, pos, task, near_goal, state)
                frozen[:] = 0
                since = 0
                if slack > 0:
                    held = placement_counts(pos, cover, counts, need)
        return goals, since

    return loop


_STEPS_SLIP = _training_loop(SLIPS)
_STEPS_STALL = _training_loop(STALLS)
_STEPS_IDLE = _training_loop(IDLES)
_STEPS_SENSOR = _training_loop(READS + FAST)
_STEPS_ALL = _training_loop(READS + FAST + STALLS + IDLES + SLIPS)
_STEPS_ANY = _training_loop(ANY)


@njit(cache=True)
def training_steps(task, walk, since, cum, uniform, training, state, m, rec_cells,
                   rec_reward):
    """The training run's rule, in its one place (SEMANTICS.md, "Starting states and
    resets", and the training options of ``rules.Training``): ``m`` steps from ``walk``
    (``training_walk``'s, carried on), ``since`` steps after its start; a step is rewarded,
    1, iff it reaches the goal (``rules.is_goal``), or with ``slack > 0`` all but ``slack`` agents fill a goal
    placement (``rules.near_shape``); a rewarded step, or the ``reset_after``-th step of a
    start (``reset_after > 0``), is followed by a fresh training start before the next
    observation; with ``training.reward`` per-step (``rules.training_restart``) a
    rewarded step is not followed by a fresh start, and every start lasts
    ``reset_after`` steps. If ``rec_cells`` has rows, ``rec_cells[t, i] = 5 * y + u`` (agent ``i``'s
    observation code and action at step ``t``) and ``rec_reward[t]`` step ``t``'s reward.
    Returns ``(rewarded steps, since)``, ``since`` as it stands after the ``m`` steps.

    The steps run in the loop compiled for the run's kind of perturbations
    (``_training_loop``), chosen here once a call. (The goal is chosen in the loop, at the
    call, rather than through one function that holds the choice: that call cost a quarter
    of the run's speed, measured.)"""
    # plain types (a literal 0 or False is a type of its own in numba): one compile of each
    # loop serves every caller
    args = (task, walk, np.int64(since), cum, bool(uniform), training, state, m, rec_cells,
            rec_reward)
    kind = kind_of(sensor_setting(training.perturb, uniform), act_setting(training.perturb))
    if kind == SLIPS:
        return _STEPS_SLIP(*args)
    if kind == STALLS:
        return _STEPS_STALL(*args)
    if kind == IDLES:
        return _STEPS_IDLE(*args)
    if kind == READS + FAST:
        return _STEPS_SENSOR(*args)
    if kind == READS + FAST + STALLS + IDLES + SLIPS:
        return _STEPS_ALL(*args)
    return _STEPS_ANY(*args)


@njit(cache=True)
def continuing_run(task, cum, uniform, n_steps, training, state, rec_cells, rec_reward):
    """The training run on ``task`` (a ``rules.KernelTask``) with ``training``'s options (a
    ``rules.Training``; all 0: the contract's run): a training start, then ``n_steps``
    steps of ``training_steps`` (which see, for the rule and the recording). Returns the
    number of rewarded steps.
    """
    walk = training_walk(task, task.goal_offsets.shape[1], training[1], state)
    return training_steps(task, walk, np.int64(0), cum, uniform, training, state, n_steps,
                          rec_cells, rec_reward)[0]


@njit(cache=True)
def record_episode(task, cum, uniform, max_steps, state, pos_out, act_out, perturb):
    """One episode on ``task`` from a random start; ``pos_out[t]`` (int64[max_steps + 1,
    n]) gets the positions after ``t`` steps and ``act_out[t]`` (int64[max_steps, n]) the
    actions the agents drew at step ``t`` (from frame ``t`` to frame ``t + 1``). Returns
    the number of steps taken (the episode stops at a goal or the cap)."""
    grid0, free_idx, bounds, nbr, moves, goal_offsets, goal_info, _, _, wp, width, height = task
    n_agents = goal_offsets.shape[1]
    grid = grid0.copy()
    pos = np.full(n_agents, -1, dtype=np.int64)
    obs = np.zeros(n_agents, dtype=np.int64)
    actions = np.zeros(n_agents, dtype=np.int64)
    frozen = np.zeros(n_agents, dtype=np.int64)
    sensing, acting = sensor_setting(perturb, uniform), act_setting(perturb)
    kind = kind_of(sensing, acting)
    random_start_in(grid, pos, free_idx, bounds, state)
    pos_out[0] = pos
    t = 0
    while t < max_steps and not is_goal(grid, pos, goal_offsets, goal_info, wp, width, height):
        if kind != 0:
            choose_perturbed(grid, pos, nbr, cum, uniform, state, obs, actions, sensing, kind)
        else:
            choose_actions(grid, pos, nbr, cum, uniform, state, obs, actions)
        act_out[t] = actions
        act_agents(grid, pos, actions, moves, frozen, state, acting, kind)
        t += 1
        pos_out[t] = pos
    return t
