"""Hysteretic Q-learning (Matignon, Laurent & Le Fort-Piat 2007; ALGORITHMS.md section 5),
compiled with numba.

Each agent ``i`` keeps its own table ``q[i, y, u]`` over observation codes and actions and
never sees the others' actions. After every step of the group, each agent updates the
entry of the observation it acted on and the action it took::

    delta = r + gamma * max_a q[i, y', a] - q[i, y, u]
    q[i, y, u] += (alpha if delta >= 0 else beta_h) * delta

(the paper's section V-B form, ``Q <- (1-a) Q + a (r + gamma max Q')``, is the same update).

The run is the continuing training run of SEMANTICS.md: whenever a step is rewarded the
group restarts at a fresh random start before the next observation. ``terminal`` decides
what the rewarded step bootstraps from: with ``terminal`` (the default) it is the end of
an episode and ``delta = r - q[i, y, u]``; without, ``y'`` is the agent's observation at
the fresh start.

Action choice: epsilon-greedy from one random draw ``u`` per agent, in agent order (the
same count and order of draws as ``agents.choose_actions``): if ``u < epsilon`` the
action is ``floor(5 u / epsilon)`` (uniform over the 5 actions), otherwise it is uniform
among the actions tied at the row's maximum, the ``floor(k v)``-th of the ``k`` tied ones
with ``v = (u - epsilon) / (1 - epsilon)``. So an action is taken with probability
``epsilon / 5 + (1 - epsilon) / k`` if it is one of ``k`` tied best, else ``epsilon / 5``:
exactly ``Policy.probabilities`` of a ``q`` policy (ties split evenly), so evaluating the
saved table samples the same distribution the learner trained with. Ties are exact float
equality; they matter mostly at the start, when every row is all zeros and the learner
therefore walks at random instead of always taking action 0. (``lowest_ties`` takes the
lowest-numbered tied action instead: an unseen observation then always means "up".)
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from shapeform.kernels.agents import apply_actions, observe, uniform01
from shapeform.kernels.noise import sense, step_agents
from shapeform.kernels.rules import (
    REWARD_PER_STEP,
    acts_noise,
    is_goal,
    senses_noise,
    training_restart,
)
from shapeform.kernels.simulator import random_start_in

HqlParams = namedtuple("HqlParams", ["alpha", "beta_h", "gamma", "epsilon", "terminal",
                                     "lowest_ties"])
HqlParams.__doc__ = """HQL's constants: the learning rates ``alpha`` (delta >= 0) and
``beta_h`` (delta < 0), the discount ``gamma``, the exploration ``epsilon`` (floats), and
``terminal``, ``lowest_ties`` (bools, see ``hysteretic_q``)."""


@njit(cache=True, inline="always")
def row_max(q, i, y):
    """``max_a q[i, y, a]``."""
    best = q[i, y, 0]
    for a in range(1, 5):
        best = max(best, q[i, y, a])
    return best


@njit(cache=True, inline="always")
def epsilon_greedy(q, i, y, epsilon, u, lowest_ties):
    """Agent ``i``'s action in observation ``y`` for the uniform draw ``u`` (see above);
    ``lowest_ties``: the lowest-numbered of the tied best instead of a uniform one."""
    if u < epsilon:
        a = np.int64(5.0 * u / epsilon)
        return a if a < 5 else 4
    best = row_max(q, i, y)
    if lowest_ties:
        for a in range(5):
            if q[i, y, a] == best:
                return a
    ties = 0
    for a in range(5):
        if q[i, y, a] == best:
            ties += 1
    v = (u - epsilon) / (1.0 - epsilon)
    k = np.int64(v * ties)
    if k >= ties:
        k = ties - 1
    for a in range(5):
        if q[i, y, a] == best:
            if k == 0:
                return a
            k -= 1
    return 4


@njit(cache=True)
def hysteretic_update(q, i, y, u, r, y_next, alpha, beta_h, gamma, terminal):
    """One agent's update of ``q[i, y, u]`` for reward ``r`` and next observation
    ``y_next`` (ignored when ``terminal``). Returns ``delta``."""
    target = r if terminal else r + gamma * row_max(q, i, y_next)
    delta = target - q[i, y, u]
    if delta >= 0.0:
        q[i, y, u] += alpha * delta
    else:
        q[i, y, u] += beta_h * delta
    return delta


@njit(cache=True)
def hysteretic_q(task, q, n_steps, reset_after, reward, params, run, scratch, perturb):
    """Take ``n_steps`` steps of the continuing HQL training run on ``task`` (a
    ``rules.KernelTask``), updating ``q`` in place with ``params`` (an ``HqlParams``).

    The run's state is carried in arrays so that consecutive calls continue one run:
    ``run = (grid, pos, since, state, frozen)``: ``grid`` (padded, with the agents marked),
    ``pos`` (the agents' padded cells; if ``pos[0] < 0`` the run first goes to a random
    start), ``since`` (int64[1]: steps since the last start), ``state`` (the SplitMix64
    stream) and ``frozen`` (int64[n], the stall counters of ``perturb``, zeroed at
    every start); and ``task.free_idx`` (its order is the random-start shuffle's state: pass
    the run's own array, ``Task.kernel(free_idx)``). ``scratch``: ``(obs, actions)``,
    int64[n]. ``reset_after > 0``: a start short of the goal after that many steps is given
    up, unrewarded and not terminal (the step's update bootstraps from where the agents
    are), for a fresh random start. A step is rewarded, 1, iff it reaches the goal
    (``rules.is_goal``). ``reward``: a code of ``rules.REWARDS``; with the per-step reward
    a rewarded step is neither terminal nor followed by a fresh start (the update
    bootstraps from where the agents are) and every start lasts ``reset_after`` steps
    (``rules.training_restart``). ``lowest_ties`` breaks greedy ties by the lowest action number
    instead of at random (an experiment, see ``learn/hql.py``). Under ``perturb`` (a
    ``rules.Perturbations``) the
    moves are ``noise.step_agents``'s and every observation (the one acted on and the
    one bootstrapped from, each a reading of its own) is ``noise.sense``'s, agent after
    agent: an agent's reading, then its action's draw. Returns the number of rewarded steps.
    """
    grid, pos, since, state, frozen = run
    obs, actions = scratch
    alpha, beta_h, gamma, epsilon, terminal, lowest_ties = params
    _, free_idx, bounds, nbr, moves, goal_offsets, goal_info, _, _, wp, width, height = task
    noisy = senses_noise(perturb)
    acting = acts_noise(perturb)
    n = pos.shape[0]
    if pos[0] < 0:
        random_start_in(grid, pos, free_idx, bounds, state)
        frozen[:] = 0
    goals = 0
    for _ in range(n_steps):
        for i in range(n):
            y = sense(grid, pos[i], nbr, perturb, state) if noisy else observe(grid, pos[i], nbr)
            obs[i] = y
            actions[i] = epsilon_greedy(q, i, y, epsilon, uniform01(state), lowest_ties)
        if acting:
            step_agents(grid, pos, actions, moves, perturb, frozen, state)
        else:
            apply_actions(grid, pos, actions, moves)
        since[0] += 1
        reached = is_goal(grid, pos, goal_offsets, goal_info, wp, width, height)
        r = 1.0 if reached else 0.0
        ends = reached and reward != REWARD_PER_STEP
        if reached:
            goals += 1
        if ends:
            random_start_in(grid, pos, free_idx, bounds, state)
            frozen[:] = 0
            since[0] = 0
        for i in range(n):
            if ends and terminal:
                y_next = 0
            elif noisy:
                y_next = sense(grid, pos[i], nbr, perturb, state)
            else:
                y_next = observe(grid, pos[i], nbr)
            hysteretic_update(q, i, obs[i], actions[i], r, y_next, alpha, beta_h,
                              gamma, ends and terminal)
        if not ends and training_restart(reached, since[0], reset_after, reward):
            random_start_in(grid, pos, free_idx, bounds, state)
            frozen[:] = 0
            since[0] = 0
    return goals
