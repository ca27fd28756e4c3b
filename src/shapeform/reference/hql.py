"""Plain-Python twin of ``shapeform.kernels.hql``: hysteretic Q-learning, written as
ALGORITHMS.md section 5 states it, drawing the same SplitMix64 numbers in the same order.
"""

from __future__ import annotations

import numpy as np

from shapeform.reference.simulator import (
    SplitMix64,
    _apply,
    _is_goal,
    _observe,
    _random_start,
)
from shapeform.task import N_ACTIONS, Task


def epsilon_greedy(row: np.ndarray, epsilon: float, u: float,
                   lowest_ties: bool = False) -> int:
    """With probability epsilon a uniform action, else uniform among the tied best (or
    the lowest-numbered of them), both read off the one draw ``u``."""
    if u < epsilon:
        return min(int(N_ACTIONS * u / epsilon), N_ACTIONS - 1)
    best = max(row)
    tied = [a for a in range(N_ACTIONS) if row[a] == best]
    if lowest_ties:
        return tied[0]
    v = (u - epsilon) / (1.0 - epsilon)
    return tied[min(int(v * len(tied)), len(tied) - 1)]


def hysteretic_update(q: np.ndarray, i: int, y: int, u: int, r: float, y_next: int,
                      alpha: float, beta_h: float, gamma: float, terminal: bool) -> float:
    """``delta = r + gamma max_a Q_i[y', a] - Q_i[y, u]`` (no bootstrap if terminal);
    ``Q_i[y, u] += (alpha if delta >= 0 else beta_h) * delta``. Returns delta."""
    future = 0.0 if terminal else gamma * max(q[i, y_next])
    delta = r + future - q[i, y, u]
    q[i, y, u] += (alpha if delta >= 0 else beta_h) * delta
    return delta


def hysteretic_q(task: Task, q: np.ndarray, n_steps: int, alpha: float, beta_h: float,
                 gamma: float, epsilon: float, terminal: bool, state: int,
                 pos: list[int] | None = None, free: list[int] | None = None,
                 lowest_ties: bool = False, reset_after: int = 0, since: int = 0
                 ) -> tuple[int, list[int], list[int], int, int]:
    """Twin of ``kernels.hql.hysteretic_q``: updates ``q`` in place and returns
    ``(goals, pos, free, final state, since)``; pass ``pos``, ``free`` and ``since`` back
    to continue."""
    rng = SplitMix64(state)
    grid = [int(x) for x in task.grid0]
    free = [int(x) for x in task.free_idx] if free is None else list(free)
    if pos is None:
        pos = [-1] * task.n_agents
        _random_start(task, grid, pos, free, rng)
    else:
        pos = list(pos)
        for p in pos:
            grid[p] = 1
    goals = 0
    for _ in range(n_steps):
        obs = [_observe(task, grid, p) for p in pos]
        actions = [epsilon_greedy(q[i, obs[i]], epsilon, rng.uniform01(), lowest_ties)
                   for i in range(len(pos))]
        _apply(task, grid, pos, actions)
        since += 1
        reached = _is_goal(task, grid, pos)
        r = 1.0 if reached else 0.0
        if reached:
            goals += 1
            _random_start(task, grid, pos, free, rng)
            since = 0
        for i in range(len(pos)):
            end = reached and terminal
            y_next = 0 if end else _observe(task, grid, pos[i])
            hysteretic_update(q, i, obs[i], actions[i], r, y_next, alpha, beta_h, gamma, end)
        if not reached and since == reset_after:
            _random_start(task, grid, pos, free, rng)
            since = 0
    return goals, pos, free, rng.state, since
