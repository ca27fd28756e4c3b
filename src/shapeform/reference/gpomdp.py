"""Plain-Python twins of ``shapeform.kernels.gpomdp``, and GPOMDP as the spec writes it.

- ``naive_gpomdp``: ALGORITHMS.md section 1 line by line, on a recorded run, with dense
  traces ``z`` (one full table per agent, updated every step): the meaning of the estimate.
- ``gpomdp_counts``: the twin of the kernel, replaying the same random stream through
  ``reference.continuing_run`` and folding the whole run in one backward pass (no blocks).
- ``combine``: the twin of the kernel's final step.
"""

from __future__ import annotations

import numpy as np

from shapeform.policy import softmax
from shapeform.reference.simulator import continuing_run
from shapeform.task import N_ACTIONS, N_OBS, Task


def naive_gpomdp(theta: np.ndarray, beta: float, cells: list[list[int]],
                 rewards: list[int]) -> np.ndarray:
    """The estimate of every agent's own table from a recorded run (``cells[t][i] = 5y+u``,
    ``rewards[t]`` the reward of the state step ``t`` reached), computed densely:

        z = beta z + grad log mu_{u_t}(theta, y_t)       (paper eq. 5)
        Delta = Delta + (r_t z - Delta) / (t + 1)

    ``theta``: float64[n_agents, N_OBS, 5]. Returns ``Delta`` of the same shape.
    """
    probs = softmax(theta)
    n_agents = theta.shape[0]
    z = np.zeros_like(theta)
    delta = np.zeros_like(theta)
    for t, (row, r) in enumerate(zip(cells, rewards)):
        for i in range(n_agents):
            y, u = divmod(row[i], N_ACTIONS)
            z[i] *= beta
            z[i, y] -= probs[i, y]
            z[i, y, u] += 1.0
        delta += (r * z - delta) / (t + 1)
    return delta


def gpomdp_counts(task: Task, cum: np.ndarray, n_steps: int, beta: float,
                  state: int, reset_after: int = 0,
                  near_goal: int = 0, slack: int = 0,
                  reward: str = "goal") -> tuple[np.ndarray, int, int]:
    """Twin of ``kernels.gpomdp_counts`` (no direction): ``(counts, goals, final state)``
    with ``counts[i, 5y+u] = sum of F(t) over agent i's visits of (y, u)``."""
    cells, rewards, final = continuing_run(task, cum, False, n_steps, state, reset_after,
                                           near_goal, slack, reward)
    counts = np.zeros((task.n_agents, N_OBS * N_ACTIONS))
    f = 0.0
    for t in range(n_steps - 1, -1, -1):
        f = rewards[t] + beta * f
        for i, c in enumerate(cells[t]):
            counts[i, c] += f
    return counts, sum(rewards), final


def combine(counts: np.ndarray, probs: np.ndarray, shared: bool, n_steps: int) -> np.ndarray:
    """Twin of ``kernels.gpomdp.combine``: the estimate from the counts."""
    grad = np.zeros(probs.shape)
    for i in range(counts.shape[0]):
        k = 0 if shared else i
        c = counts[i].reshape(N_OBS, N_ACTIONS)
        grad[k] += (c - probs[k] * c.sum(axis=1, keepdims=True)) / n_steps
    return grad
