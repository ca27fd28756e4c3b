"""Plain-Python twin of ``shapeform.kernels.formation``."""

from __future__ import annotations

import numpy as np

from shapeform.reference.simulator import (
    SplitMix64,
    _apply,
    _choose,
    _is_goal,
    _random_start,
)
from shapeform.task import Task


def final_positions(task: Task, cum: np.ndarray, uniform: bool, episodes: int,
                    max_steps: int, state: int) -> tuple[list[int], list[list[int]], int]:
    """Twin of ``kernels.formation.final_positions``: ``(steps, final padded cells per
    episode, final random state)``."""
    rng = SplitMix64(state)
    grid = [int(x) for x in task.grid0]
    free = [int(x) for x in task.free_idx]
    pos = [-1] * task.n_agents
    steps, finals = [], []
    for _ in range(episodes):
        _random_start(task, grid, pos, free, rng)
        t = 0
        done = _is_goal(task, grid, pos)
        while not done and t < max_steps:
            _, actions = _choose(task, grid, pos, cum, uniform, rng)
            _apply(task, grid, pos, actions)
            t += 1
            done = _is_goal(task, grid, pos)
        steps.append(t if done else -1 - t)
        finals.append(list(pos))
    return steps, finals, rng.state
