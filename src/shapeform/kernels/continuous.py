"""Continuous execution (the paper's Problem 3.1): robots in R² running a grid policy
through a lattice controller, compiled with numba.

The model is ``shapeform.continuous``'s (its module docstring is the documentation, and
docs/continuous.md the study); this module is its hot loop. Coordinates: a point is
``(x, y)`` with ``x`` along the columns and ``y`` along the rows (down), so cell
``(row, col)`` is the unit square ``[col, col+1] x [row, row+1]`` and its centre is
``(col + 0.5, row + 0.5)``. A robot's *lattice cell* is the cell holding its centre, as a
padded flat index of the task's grid (``shapeform.task``).

``Motion`` holds the model's numbers. The random draws, in order, all from the one
SplitMix64 stream of ``kernels.simulator``:

- an episode's start: ``simulator.random_start``'s draws (the grid's random start; the
  robots then sit at the centres of those cells);
- each control period: one draw per robot, in robot order, for its action (as the grid's
  step 1);
- each integration step of a period, robot after robot: with ``sigma > 0`` two draws
  ``u1, u2`` turned into two standard normals by Box-Muller (``normal_pair``); none with
  ``sigma = 0``.

The twin is ``shapeform.reference.continuous`` (robots as Python floats on the world's
cells, the contract's goal test), held equal on seeded runs by tests/test_continuous.py.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from shapeform.kernels.agents import sample_action, uniform01
from shapeform.kernels.rules import is_goal
from shapeform.kernels.simulator import random_start

Motion = namedtuple("Motion", ["radius", "sensing", "eps", "sigma", "period", "substeps",
                               "max_periods"])
Motion.__doc__ = """The continuous model's numbers (``shapeform.continuous.Model`` checks
them): ``radius`` of a robot's disc (below 0.5), ``sensing`` the radius ``r`` of paper eq.
2 (Euclidean, rho = 2), ``eps`` the goal tolerance (below 0.5), ``sigma`` the actuation
noise (standard deviation of the position noise per axis per unit time), ``period`` a
control period's length in time units, ``substeps`` its integration steps (``dt = period /
substeps``) and ``max_periods`` the cap in control periods. Five floats and two ints:
always built by ``motion`` below, so that numba compiles one type."""


def motion(radius, sensing, eps, sigma, substeps, max_periods, period=1.0):
    """A ``Motion`` of exactly the kernels' types (unchecked)."""
    return Motion(float(radius), float(sensing), float(eps), float(sigma), float(period),
                  int(substeps), int(max_periods))

BISECTIONS = 20
"""Halvings of a step that is cut short (the stop lies within ``dt / 2**20`` of
contact)."""


@njit(cache=True)
def normal_pair(state):
    """Two independent standard normals from two draws (Box-Muller; ``1 - u1`` is in
    ``(0, 1]``, so the logarithm is finite)."""
    u1 = 1.0 - uniform01(state)
    u2 = uniform01(state)
    rad = math.sqrt(-2.0 * math.log(u1))
    angle = 2.0 * math.pi * u2
    return rad * math.cos(angle), rad * math.sin(angle)


@njit(cache=True)
def lattice_cell(wp, x, y):
    """The padded flat index of the cell holding the point ``(x, y)``."""
    return (np.int64(math.floor(y)) + 1) * wp + np.int64(math.floor(x)) + 1


@njit(cache=True)
def centre_of(q, wp):
    """The centre ``(x, y)`` of padded cell ``q``."""
    return q % wp - 1 + 0.5, q // wp - 1 + 0.5


@njit(cache=True)
def clear_of_walls(grid0, wp, width, height, radius, x, y):
    """True if a disc of ``radius`` at ``(x, y)`` lies in the box ``[0, W] x [0, H]`` and
    overlaps no blocked cell (touching is allowed). A disc of radius below 0.5 can only
    reach the 8 cells around the one holding its centre, so only those are tested."""
    if x < radius or x > width - radius or y < radius or y > height - radius:
        return False
    c = math.floor(x)
    r = math.floor(y)
    r2 = radius * radius
    for dr in range(-1, 2):
        for dc in range(-1, 2):
            q = (np.int64(r) + 1 + dr) * wp + np.int64(c) + 1 + dc
            if grid0[q] != 2:
                continue
            qx = min(max(x, c + dc), c + dc + 1.0)
            qy = min(max(y, r + dr), r + dr + 1.0)
            if (x - qx) * (x - qx) + (y - qy) * (y - qy) < r2:
                return False
    return True


@njit(cache=True)
def clear_of_robots(pos, i, x, y, gap2):
    """True if robot ``i`` at ``(x, y)`` is at least ``sqrt(gap2)`` (a diameter) from
    every other robot."""
    for j in range(pos.shape[0]):
        if j != i:
            dx = x - pos[j, 0]
            dy = y - pos[j, 1]
            if dx * dx + dy * dy < gap2:
                return False
    return True


@njit(cache=True)
def sensed_code(grid0, nbr, pos, cells, i, sensing2):
    """Robot ``i``'s 8-cell view of its lattice cell ``cells[i]`` (the grid's code,
    ``sum_k c_k 3**k``): a blocked cell (outside the box or an obstacle) reads 2; a free
    one 1 if some other robot within the sensing radius (``|x_j - x_i|_2 < r``, paper eq.
    2) has its centre in it, else 0. Robots sharing robot ``i``'s own cell are not seen
    (the view has no centre cell)."""
    code = 0
    weight = 1
    for k in range(8):
        q = cells[i] + nbr[k]
        content = 2 if grid0[q] == 2 else 0
        if content == 0:
            for j in range(pos.shape[0]):
                if j != i and cells[j] == q:
                    dx = pos[j, 0] - pos[i, 0]
                    dy = pos[j, 1] - pos[i, 1]
                    if dx * dx + dy * dy < sensing2:
                        content = 1
                        break
        code += content * weight
        weight *= 3
    return code


@njit(cache=True)
def choose_targets(task, cum, uniform, pos, cells, sensing2, state, targets, clear):
    """Every robot snaps to its lattice cell (``cells``), reads its view and draws its
    action from the grid policy (one draw each, in robot order, as the grid's step 1); its
    target is the neighbouring cell the action names, or its own cell for ``wait`` or a
    move into a blocked cell (the grid's failed move). ``clear[i]``: robot ``i`` moves
    into a cell its view reads empty (a move the grid would carry out unless another
    agent takes the cell first)."""
    grid0, nbr, moves, wp = task.grid0, task.nbr, task.moves, task.wp
    n = pos.shape[0]
    for i in range(n):
        cells[i] = lattice_cell(wp, pos[i, 0], pos[i, 1])
    shared = cum.shape[0] == 1
    for i in range(n):
        u = uniform01(state)
        y = sensed_code(grid0, nbr, pos, cells, i, sensing2)
        a = sample_action(cum, 0 if shared or uniform else i, 0 if uniform else y, u)
        q = cells[i] + moves[a]
        targets[i] = cells[i] if grid0[q] == 2 else q
        # the view's digit of the cell moved into: up N (k 1), right E (3), down S (5),
        # left W (7)
        clear[i] = a < 4 and (y // 3 ** (2 * a + 1)) % 3 == 0


@njit(cache=True)
def drive(grid0, wp, width, height, pos, i, tx, ty, model, state):
    """One integration step of robot ``i`` towards ``(tx, ty)``: the commanded step goes
    straight there at speed 1 (at most ``dt``, less to stop on it), plus Gaussian noise of
    standard deviation ``sigma sqrt(dt)`` per axis; the sum is saturated at length ``dt``
    (speed 1). A step that would overlap a wall or another robot is cut short: bisection
    (``BISECTIONS`` halvings) for the largest fraction of it whose end is clear (a step of
    at most ``dt`` cannot jump over an obstacle or a robot). Returns True if another robot
    was in the way (the lattice controller then turns back)."""
    dt = model.period / model.substeps
    x = pos[i, 0]
    y = pos[i, 1]
    dx = tx - x
    dy = ty - y
    dist = math.sqrt(dx * dx + dy * dy)
    if dist > dt:
        dx = dx * (dt / dist)
        dy = dy * (dt / dist)
    if model.sigma > 0.0:
        zx, zy = normal_pair(state)
        scale = model.sigma * math.sqrt(dt)
        dx += scale * zx
        dy += scale * zy
        length = math.sqrt(dx * dx + dy * dy)
        if length > dt:
            dx = dx * (dt / length)
            dy = dy * (dt / length)
    gap2 = 4.0 * model.radius * model.radius
    radius = model.radius
    hit = not clear_of_robots(pos, i, x + dx, y + dy, gap2)
    if not hit and clear_of_walls(grid0, wp, width, height, radius, x + dx, y + dy):
        pos[i, 0] = x + dx
        pos[i, 1] = y + dy
        return False
    lo = 0.0
    hi = 1.0
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        mx = x + mid * dx
        my = y + mid * dy
        if clear_of_robots(pos, i, mx, my, gap2) and clear_of_walls(
                grid0, wp, width, height, radius, mx, my):
            lo = mid
        else:
            hi = mid
    if lo > 0.0:
        pos[i, 0] = x + lo * dx
        pos[i, 1] = y + lo * dy
    return hit


@njit(cache=True)
def formed(task, pos, eps2, grid, qpos):
    """True if some placement of the shape has a robot within ``eps`` of each of its cell
    centres. With ``eps < 0.5`` a robot is near at most one centre (its lattice cell's), so
    this holds iff every robot is within ``eps`` of its own cell's centre, no two share a
    cell, and those cells are a goal of the grid (``rules.is_goal``). ``grid`` (a copy of
    ``grid0``) and ``qpos`` (int64[n]) are scratch; ``grid`` is left as it was."""
    n = pos.shape[0]
    wp = task.wp
    for i in range(n):
        q = lattice_cell(wp, pos[i, 0], pos[i, 1])
        cx, cy = centre_of(q, wp)
        ex = pos[i, 0] - cx
        ey = pos[i, 1] - cy
        if ex * ex + ey * ey > eps2:
            return False
        qpos[i] = q
    ok = True
    for i in range(n):
        if grid[qpos[i]] != 0:
            ok = False
        grid[qpos[i]] = 1
    if ok:
        ok = is_goal(grid, qpos, task.goal_offsets, task.goal_info, wp, task.width,
                     task.height)
    for i in range(n):
        grid[qpos[i]] = task.grid0[qpos[i]]
    return ok


@njit(cache=True)
def run_period(task, cum, uniform, model, pos, state, scratch, trace, t0, rows):
    """One control period: targets, then ``substeps`` integration steps, robot after robot
    (a robot that met another heads back to its lattice cell's centre for the rest of the
    period), the goal tested after each. ``scratch``: ``(cells, targets, turned, grid,
    qpos, clear)``. Rows ``t0 + s + 1`` of ``trace`` (float64[R, n, 2]) get the positions after
    step ``s`` while they are below ``rows``. Returns the step (1-based) at which the
    shape formed, or 0."""
    cells, targets, turned, grid, qpos, clear = scratch
    n = pos.shape[0]
    choose_targets(task, cum, uniform, pos, cells, model.sensing * model.sensing, state,
                   targets, clear)
    turned[:] = False
    eps2 = model.eps * model.eps
    for s in range(model.substeps):
        for i in range(n):
            aim = cells[i] if turned[i] else targets[i]
            tx, ty = centre_of(aim, task.wp)
            if drive(task.grid0, task.wp, task.width, task.height, pos, i, tx, ty, model,
                     state) and targets[i] != cells[i]:
                turned[i] = True
        if t0 + s + 1 < rows:
            trace[t0 + s + 1] = pos
        if formed(task, pos, eps2, grid, qpos):
            return s + 1
    return 0


@njit(cache=True)
def continuous_episodes(task, cum, uniform, model, episodes, state, out, trace):
    """Run ``episodes`` episodes, each from the grid's random start with the robots on
    their cells' centres.

    ``out`` (int64[episodes, 4]) gets per episode: the integration steps until the shape
    formed (0 if the start is a goal; ``-1 - cap`` if not within ``max_periods`` periods,
    cap = ``max_periods * substeps``), then over the control periods that ran to their
    end: the clear moves (into a cell the robot's view reads empty), how many of them were
    completed (the robot's lattice cell at the period's end is its target) and the drifts
    (a robot whose target was its own cell ends the period in another). ``trace`` (float64[R, n, 2]):
    the first episode's positions, row 0 its start, row ``t`` after integration step
    ``t``, while rows last (R = 0: none). Returns the number of censored episodes."""
    n = task.goal_offsets.shape[1]
    start_grid = task.grid0.copy()
    cells0 = np.full(n, -1, dtype=np.int64)
    pos = np.zeros((n, 2))
    scratch = (np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
               np.zeros(n, dtype=np.bool_), task.grid0.copy(), np.zeros(n, dtype=np.int64),
               np.zeros(n, dtype=np.bool_))
    cells, targets, clear = scratch[0], scratch[1], scratch[5]
    cap = model.max_periods * model.substeps
    censored = 0
    for e in range(episodes):
        random_start(start_grid, cells0, task.free_idx, state)
        for i in range(n):
            pos[i, 0], pos[i, 1] = centre_of(cells0[i], task.wp)
        rows = trace.shape[0] if e == 0 else 0
        if rows > 0:
            trace[0] = pos
        t = 0
        counts = np.zeros(3, dtype=np.int64)
        done = formed(task, pos, model.eps * model.eps, scratch[3], scratch[4])
        while not done and t < cap:
            at = run_period(task, cum, uniform, model, pos, state, scratch, trace, t, rows)
            if at > 0:
                t += at
                done = True
                break
            t += model.substeps
            for i in range(n):
                end = lattice_cell(task.wp, pos[i, 0], pos[i, 1])
                if clear[i]:
                    counts[0] += 1
                    counts[1] += end == targets[i]
                elif targets[i] == cells[i]:
                    counts[2] += end != cells[i]
        out[e, 0] = t if done else -1 - t
        censored += not done
        out[e, 1:] = counts
    return censored
