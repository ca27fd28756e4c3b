"""Plain-Python reading of ``shapeform.kernels.hql``: hysteretic Q-learning, written as
ALGORITHMS.md section 5 states it, on the contract's cells (``reference.simulator``'s runs:
its ``observe``, ``step`` and ``is_goal``), drawing the same SplitMix64 numbers in the same
order.
"""

from __future__ import annotations

import numpy as np

from shapeform.reference.simulator import _Run, observe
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
                 lowest_ties: bool = False, reset_after: int = 0, since: int = 0,
                 reward: str = "goal") -> tuple[int, list[int], list[int], int, int]:
    """The reading of ``kernels.hql.hysteretic_q``: updates ``q`` in place and returns
    ``(goals, pos, free, final state, since)`` (padded cells, as the kernel's arrays);
    pass ``pos``, ``free`` and ``since`` back to continue. ``reward="per-step"``: a
    rewarded step ends nothing (no fresh start, no terminal update) and a fresh start comes
    every ``reset_after`` steps of a start."""
    per_step = reward == "per-step"
    run = _Run(task, state, free)
    if pos is None:
        run.random_start()
    else:
        run.cells = [task.to_cell(int(p)) for p in pos]
    goals = 0
    for _ in range(n_steps):
        obs = observe(task.world, run.cells)
        actions = [epsilon_greedy(q[i, obs[i]], epsilon, run.rng.uniform01(), lowest_ties)
                   for i in range(len(obs))]
        run.step(actions)
        since += 1
        reached = run.formed()
        r = 1.0 if reached else 0.0
        goals += int(reached)
        restarted = reached and not per_step
        if restarted:
            run.random_start()
            since = 0
        end = restarted and terminal
        after = [0] * len(obs) if end else observe(task.world, run.cells)
        for i in range(len(obs)):
            hysteretic_update(q, i, obs[i], actions[i], r, after[i], alpha, beta_h, gamma, end)
        if not restarted and since == reset_after:
            run.random_start()
            since = 0
    return goals, run.flats(), [task.to_flat(c) for c in run.free], run.rng.state, since
