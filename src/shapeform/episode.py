"""One recorded episode, for display: ``shapeform show``, filmstrips and animations.

``record_episode(task, policy, seed, max_steps)`` runs one episode of the group from a
random start, as an evaluation episode (SEMANTICS.md, "Evaluation"): it stops on the first
configuration that is a goal (at once if the start already is one) or after ``max_steps``
steps. Its random numbers are the stream ``(SHOW,)`` of ``seed`` (``shapeform.seeding``),
run by ``kernels.record_episode``; so a seed gives the same frames on every machine, the
same as ``shapeform show --seed``, and the same as the plain-Python twin
``reference.record_episode``.

The kernel records the actions it drew beside the positions (``Episode.actions``), so a
filmstrip or an animation shows the chosen actions without running the episode again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shapeform import kernels
from shapeform.evaluate import policy_arrays
from shapeform.kernels.rules import goal_of
from shapeform.policy import Policy
from shapeform.seeding import SHOW, stream_state
from shapeform.task import Task


@dataclass(frozen=True, eq=False)
class Episode:
    """The frames of one episode (read-only arrays).

    positions: int64[steps + 1, n], row ``t`` the agents' padded flat cells (the kernels'
               ``Task`` indexing) after ``t`` steps; row 0 is the random start.
    cells:     int64[steps + 1, n, 2], the same as world cells ``(row, col)``.
    actions:   int64[steps, n], row ``t`` the actions the agents drew at step ``t``
               (``task.ACTION_NAMES`` order), which took frame ``t`` to frame ``t + 1``.
    steps:     the number of steps taken.
    reached:   True if the last frame is a goal; if False, ``steps == max_steps``.
    max_steps: the step cap the episode ran under.
    """

    positions: np.ndarray
    cells: np.ndarray
    actions: np.ndarray
    steps: int
    reached: bool
    max_steps: int

    def frame(self, t: int) -> list[tuple[int, int]]:
        """The agents' world cells ``(row, col)`` after ``t`` steps, in agent order."""
        return [(int(r), int(c)) for r, c in self.cells[t]]

    def frames(self) -> list[list[tuple[int, int]]]:
        """Every frame, ``frame(0)`` to ``frame(steps)``."""
        return [self.frame(t) for t in range(self.steps + 1)]


def record_episode(task: Task, policy: Policy | None, seed: int, max_steps: int,
                   greedy: bool = False) -> Episode:
    """One episode of ``policy`` (None: the uniform random policy) on ``task``, from the
    random start and stream of ``seed``, capped at ``max_steps`` steps. ``greedy`` makes a
    Q policy act greedily (``Policy.probabilities``)."""
    cum, uniform = policy_arrays(policy, greedy)
    out = np.zeros((max_steps + 1, task.n_agents), dtype=np.int64)
    drawn = np.zeros((max_steps, task.n_agents), dtype=np.int64)
    kernel_task = task.kernel()
    steps = int(kernels.record_episode(kernel_task, cum, uniform, max_steps,
                                       stream_state(seed, SHOW), out, drawn,
                                       task.perturbations.kernel()))
    positions = out[: steps + 1].copy()
    actions = drawn[:steps].copy()
    grid = task.grid0.copy()
    grid[positions[-1]] = 1
    reached = goal_of(kernel_task, grid, positions[-1])
    rows, cols = np.divmod(positions, task.padded_width)
    cells = np.stack([rows - 1, cols - 1], axis=-1)
    for array in (positions, cells, actions):
        array.setflags(write=False)
    return Episode(positions, cells, actions, steps, reached, int(max_steps))
