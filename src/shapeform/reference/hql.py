"""Plain-Python reading of ``shapeform.kernels.hql``: hysteretic Q-learning, written as
ALGORITHMS.md section 5 states it, on the contract's cells (``reference.simulator``'s runs:
its ``observe``, ``step`` and ``is_goal``), drawing the same SplitMix64 numbers in the same
order.
"""

from __future__ import annotations

import numpy as np

from shapeform.reference.simulator import _Run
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
                 reward: str = "goal", frozen: list[int] | None = None
                 ) -> tuple[int, list[int], list[int], int, int]:
    """The reading of ``kernels.hql.hysteretic_q``: updates ``q`` in place and returns
    ``(goals, pos, free, final state, since)`` (padded cells, as the kernel's arrays);
    pass ``pos``, ``free`` and ``since`` back to continue, and ``frozen`` (the stall
    counters, a list updated in place) under ``task.perturbations``. ``reward="per-step"``:
    a rewarded step ends nothing (no fresh start, no terminal update) and a fresh start
    comes every ``reset_after`` steps of a start. Each observation is a reading of the
    agent's sensor, the one acted on and the one bootstrapped from."""
    per_step = reward == "per-step"
    run = _Run(task, state, free)
    if frozen is not None:
        run.frozen = frozen
    if pos is None:
        run.random_start()
    else:
        run.cells = [task.to_cell(int(p)) for p in pos]
    goals = 0
    n = task.n_agents
    for _ in range(n_steps):
        obs, actions = [], []
        for i in range(n):
            obs.append(run.read(i))
            actions.append(epsilon_greedy(q[i, obs[i]], epsilon, run.rng.uniform01(),
                                          lowest_ties))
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
        after = [0] * n if end else [run.read(i) for i in range(n)]
        for i in range(len(obs)):
            hysteretic_update(q, i, obs[i], actions[i], r, after[i], alpha, beta_h, gamma, end)
        if not restarted and since == reset_after:
            run.random_start()
            since = 0
    return goals, run.flats(), [task.to_flat(c) for c in run.free], run.rng.state, since
