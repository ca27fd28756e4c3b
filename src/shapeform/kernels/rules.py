"""The simulation's rules, in one place for every kernel: the task value, the goal test,
the training run's goal, the episode's reward and termination, and the perturbations.

``KernelTask`` is a compiled task (``shapeform.task.Task.kernel()``) as one value: a
namedtuple of its arrays and sizes, which numba passes to a kernel as one argument (a
struct: reading a field costs what reading an argument does). ``Training`` holds the
training run's options. Every kernel that needs the goal calls ``is_goal`` (or, for the
training run's intermediate goal, ``near_shape``, which the training run keeps as counts of
the agents on each placement, updated as agents move: ``placement_index``,
``placement_counts``, ``moved_counts``); every episode step of the environments
ends with ``episode_outcome``, and every training run steps through
``simulator.training_steps``, the training reward's one place. A new goal or episode
reward is written here, a new training reward there (their independent oracle:
``shapeform.reference``).

Perturbations (slips, sensor errors, asynchrony, stalls; issue 23) travel as one value, a
``Perturbations``: a kernel's own argument (``perturb``), or for the training run a field
of ``Training``; it is not part of ``KernelTask`` (a nested tuple in the task value cost
the unperturbed rollout a quarter of its speed, measured). What they are and how a cell is
misread (``misread``) is here; the draws that carry them out are
``noise.step_agents`` and ``noise.sense`` (through ``choose_perturbed``), which
every kernel that steps agents calls under perturbations (their order:
``kernels.simulator``'s module docstring).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

KernelTask = namedtuple("KernelTask", [
    "grid0", "free_idx", "bounds", "nbr", "moves", "goal_offsets", "goal_info",
    "placements", "pbounds", "wp", "width", "height"])
KernelTask.__doc__ = """A compiled task (``shapeform.task.Task`` gives the arrays' layout):
``grid0`` int8[L], ``free_idx`` int64[m] (shuffled in place by the random starts: each
value from ``Task.kernel()`` holds a fresh copy), ``bounds`` int64[K+1], ``nbr`` int64[8],
``moves`` int64[5], ``goal_offsets`` int64[V, n], ``goal_info`` int64[V, 3],
``placements`` int64[P, n], ``pbounds`` int64[K+1]; ``wp`` the padded width, ``width``
and ``height`` the world's (all int). The number of agents is ``goal_offsets.shape[1]``."""

Perturbations = namedtuple("Perturbations", [
    "slip", "miss", "ghost", "wall_miss", "activation", "stall", "stall_steps"])
Perturbations.__doc__ = """The run's perturbations (``shapeform.perturbations`` builds and
checks them; all off is ``NO_PERTURBATIONS``): ``slip`` the probability that a chosen move
fails (the agent stays); ``miss``, ``ghost``, ``wall_miss`` the probabilities that an
observed cell holding an agent is read as empty, an empty one as holding an agent, a
blocked one as empty (each of the 8 cells, independently per agent and step);
``activation`` the probability that an agent acts at a step (else it waits); ``stall`` the
probability per step that an agent not frozen freezes, for ``stall_steps`` steps (this one
included; it is still seen by the others). Six floats and an int: always built through
``perturbations`` below, so that numba compiles one type. The random draws they take are
listed in ``kernels.simulator``'s module docstring."""


def perturbations(slip=0.0, miss=0.0, ghost=0.0, wall_miss=0.0, activation=1.0, stall=0.0,
                  stall_steps=1):
    """A ``Perturbations`` of exactly the kernels' types (unchecked: see
    ``shapeform.perturbations`` for the checked value)."""
    return Perturbations(float(slip), float(miss), float(ghost), float(wall_miss),
                         float(activation), float(stall), int(stall_steps))


NO_PERTURBATIONS = perturbations()


@njit(cache=True)
def senses_noise(perturb):
    """True if an observation takes random draws (a sensor error is possible)."""
    return perturb[1] > 0.0 or perturb[2] > 0.0 or perturb[3] > 0.0


@njit(cache=True)
def acts_noise(perturb):
    """True if carrying out the actions takes random draws (slips, activation, stalls)."""
    return perturb[0] > 0.0 or perturb[4] < 1.0 or perturb[5] > 0.0


@njit(cache=True)
def perturbed(perturb):
    """True if any perturbation is on (the kernels then step through
    ``noise.choose_perturbed`` and ``noise.step_agents``)."""
    return senses_noise(perturb) or acts_noise(perturb)


SENSOR_LEVELS = 65536
"""A sensor error's probability is applied in steps of ``1 / SENSOR_LEVELS`` (the kernels
draw 16 random bits per cell: 0.1 acts as 6554 / 65536 = 0.1000061)."""


@njit(cache=True)
def sensor_thresholds(perturb):
    """``(ghost, miss, wall_miss)`` as thresholds on a cell's 16 random bits (a cell of
    content ``c`` is misread iff its number is below ``thresholds[c]``): each probability
    times ``SENSOR_LEVELS``, rounded to the nearest whole number."""
    return (np.int64(perturb[2] * SENSOR_LEVELS + 0.5), np.int64(perturb[1] * SENSOR_LEVELS + 0.5),
            np.int64(perturb[3] * SENSOR_LEVELS + 0.5))


@njit(cache=True, inline="always")
def misread(content, number, thresholds):
    """What a sensor reads of a cell of ``content`` (0 empty, 1 agent, 2 blocked) for its
    16-bit random ``number``: if ``number < thresholds[content]`` (``sensor_thresholds``)
    the cell is misread, an empty cell as an agent (a ghost), an agent or a wall as empty
    (a miss), else it is read as it is. Branch-free: the draws make branches
    unpredictable."""
    c = np.int64(content)
    limit = (thresholds[0] * np.int64(c == 0) + thresholds[1] * np.int64(c == 1)
             + thresholds[2] * np.int64(c == 2))
    flip = np.int64(number < limit)
    return c + flip * (np.int64(c == 0) - c)


REWARD_GOAL = 0
REWARD_PER_STEP = 1
REWARDS = ("goal", "per-step")
"""The training rewards by name (``--reward``), their codes the index here:
``goal`` (``REWARD_GOAL``, the paper's run: 1 for the step that reaches the goal, then a
fresh start) and ``per-step`` (``REWARD_PER_STEP``, the Dec-POMDP reward of the paper's
section III: 1 for every step that ends in the goal, and no reset there)."""

Training = namedtuple("Training", ["reset_after", "near_goal", "slack", "reward", "perturb"],
                      defaults=(REWARD_GOAL, NO_PERTURBATIONS))
Training.__doc__ = """The training run's options (ints; all 0 is the contract's run):
``reset_after > 0`` gives up a start still short of the goal after that many steps (with
the per-step reward: every start lasts that many steps, ``training_restart``);
``near_goal > 0`` starts with that many agents displaced from a goal placement;
``slack > 0`` also rewards all but ``slack`` agents on one goal placement; ``reward`` is a
code of ``REWARDS`` (default ``REWARD_GOAL``); ``perturb`` the run's ``Perturbations``
(default ``NO_PERTURBATIONS``)."""


def reward_code(name: str) -> int:
    """The kernels' code of the training reward named ``name`` (one of ``REWARDS``)."""
    return REWARDS.index(name)


@njit(cache=True)
def training_restart(reached, since, reset_after, reward):
    """Whether the training run goes to a fresh training start after a step (the
    training reward's one rule; ``since``: the steps since the start, this one included).

    ``REWARD_GOAL`` (the contract's run): after a rewarded step, or after the
    ``reset_after``-th step of a start (``reset_after > 0``). ``REWARD_PER_STEP``: never
    at the goal, so the group is rewarded for staying; every start lasts ``reset_after``
    steps (``> 0``; a start that never reaches the goal is abandoned then, and one that
    formed and held its shape is restarted so that forming is practised too), or, with
    ``reset_after = 0``, the run never restarts."""
    if reward == REWARD_PER_STEP:
        return since == reset_after
    return reached or since == reset_after


@njit(cache=True)
def is_goal(grid, pos, goal_offsets, goal_info, wp, width, height):
    """True if the occupied cells equal some goal variant translated inside the grid: the
    anchor test of ``shapeform.task`` (the agent first in row-major order on the variant's
    first cell, every cell occupied, the placement inside the grid). The task's goal
    comes as its arrays (``KernelTask``'s fields of those names; ``goal_of`` takes the
    value), since reading an array out of a namedtuple costs a reference count in numba,
    which the hot loops pay once per call, not once per step.

    The occupancy test comes first; the (rarely needed) bounds test then rules out
    offsets that wrapped around a row of the flat grid."""
    first = pos[0]
    for i in range(1, pos.shape[0]):
        first = min(first, pos[i])
    for v in range(goal_offsets.shape[0]):
        ok = True
        for k in range(1, goal_offsets.shape[1]):
            if grid[first + goal_offsets[v, k]] != 1:
                ok = False
                break
        if ok:
            r = first // wp - 1
            c0 = first % wp - 1 - goal_info[v, 0]
            if c0 >= 0 and c0 + goal_info[v, 1] <= width and r + goal_info[v, 2] <= height:
                return True
    return False


def goal_of(task, grid, pos):
    """``is_goal`` for a ``KernelTask`` (from Python: one recorded state at a time)."""
    return bool(is_goal(grid, pos, task.goal_offsets, task.goal_info, task.wp, task.width,
                        task.height))


@njit(cache=True)
def near_shape(grid, placements, slack):
    """The intermediate goal (a training option): all but at most ``slack`` agents on the
    cells of one goal placement (``placements``: ``KernelTask.placements``; one world)."""
    n = placements.shape[1]
    for p in range(placements.shape[0]):
        miss = 0
        for i in range(n):
            if grid[placements[p, i]] != 1:
                miss += 1
                if miss > slack:
                    break
        if miss <= slack:
            return True
    return False


@njit(cache=True)
def placement_index(placements, n_cells, moves):
    """The intermediate goal's tables for keeping count of the agents on every goal
    placement as they move (``placement_counts``, ``moved_counts``): ``(cover, gain)``,
    two int64 arrays, each a list of lists stored in one array (list ``k`` is
    ``a[a[k]:a[k + 1]]``; the offsets are absolute, so the first list starts after them).

    ``cover``: list ``c`` (``c < n_cells``, the padded cells) holds the placements with a
    cell at ``c``. ``gain``: list ``4 c + d`` holds the placements with a cell at
    ``c + moves[d]`` and none at ``c`` (``d < 4``): those an agent joins when it moves
    from ``c`` by action ``d``; it leaves those of list ``4 (c + moves[d]) + (d + 2) % 4``
    (the opposite move back). A compact shape of ``n`` cells has about ``sqrt(n)``
    placements in a ``gain`` list, against ``n`` in a ``cover`` list. Built in
    ``O(P n)``."""
    n_p, n = placements.shape
    cover = np.zeros(n_cells + 1 + n_p * n, dtype=np.int64)
    sizes = np.zeros(4 * n_cells, dtype=np.int64)
    stamp = np.full(n_cells, -1, dtype=np.int64)
    for p in range(n_p):
        for i in range(n):
            cover[placements[p, i] + 1] += 1
            stamp[placements[p, i]] = p
        for i in range(n):
            for d in range(4):
                c = placements[p, i] - moves[d]
                if stamp[c] != p:
                    sizes[4 * c + d] += 1
    cover[0] = n_cells + 1
    for c in range(n_cells):
        cover[c + 1] += cover[c]
    gain = np.zeros(4 * n_cells + 1 + sizes.sum(), dtype=np.int64)
    gain[0] = 4 * n_cells + 1
    for k in range(4 * n_cells):
        gain[k + 1] = gain[k] + sizes[k]
    fill_c = cover[:n_cells].copy()
    fill_g = gain[:4 * n_cells].copy()
    stamp[:] = -1
    for p in range(n_p):
        for i in range(n):
            c = placements[p, i]
            cover[fill_c[c]] = p
            fill_c[c] += 1
            stamp[c] = p
        for i in range(n):
            for d in range(4):
                c = placements[p, i] - moves[d]
                if stamp[c] != p:
                    gain[fill_g[4 * c + d]] = p
                    fill_g[4 * c + d] += 1
    return cover, gain


@njit(cache=True)
def placement_counts(pos, cover, counts, need):
    """Count the agents (at padded cells ``pos``) on every goal placement into
    ``counts`` (int64[P]; ``cover``: ``placement_index``'s) and return how many
    placements hold at least ``need`` agents (all ``P`` if ``need <= 0``). The
    intermediate goal of slack ``k`` (``near_shape``) holds iff that number is positive
    for ``need = n - k``."""
    counts[:] = 0
    held = counts.shape[0] if need <= 0 else 0
    for i in range(pos.shape[0]):
        c = pos[i]
        for j in range(cover[c], cover[c + 1]):
            p = cover[j]
            counts[p] += 1
            held += np.int64(counts[p] == need)
    return held


@njit(cache=True)
def moved_counts(pos, before, moves, gain, counts, need, held):
    """``placement_counts``'s ``counts`` and count ``held`` carried on after a step, the
    agents' cells ``before`` it and ``pos`` after (each agent moved by at most one of
    ``moves[0:4]``): only the placements an agent joined or left change (``gain``:
    ``placement_index``'s), so a step costs about ``sqrt(n)`` per moving agent, not a
    test of every placement. Returns the new ``held``."""
    for i in range(pos.shape[0]):
        a = before[i]
        b = pos[i]
        if a != b:
            delta = b - a
            d = (np.int64(delta == moves[1]) + 2 * np.int64(delta == moves[2])
                 + 3 * np.int64(delta == moves[3]))
            k = 4 * a + d
            for j in range(gain[k], gain[k + 1]):
                p = gain[j]
                counts[p] += 1
                held += np.int64(counts[p] == need)
            k = 4 * b + (d + 2) % 4
            for j in range(gain[k], gain[k + 1]):
                p = gain[j]
                counts[p] -= 1
                held -= np.int64(counts[p] == need - 1)
    return held


@njit(cache=True)
def episode_outcome(formed, start_goal, cycles, max_cycles):
    """``(reward, terminated, truncated)`` of an episode's step (the environments'
    contract): terminated iff the shape is formed or the start already was a goal; reward
    1.0 iff formed from a start that was not; truncated iff not terminated and
    ``cycles >= max_cycles``."""
    done = start_goal or formed
    reward = 1.0 if formed and not start_goal else 0.0
    return reward, done, (not done) and cycles >= max_cycles
