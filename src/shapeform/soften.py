"""A trained table softened off the shape: uniform probability mixed into the rows of the
observations that are not views of the formed shape.

Why (docs/requirements/hold.md): a group trained to hold its shape (``--reward per-step``,
``--theta-range 0``) must be certain on the views its agents have in the formed shape, or
the shape breaks; but a table certain everywhere can deadlock, every agent waiting or
pushing into a wall or another agent in a configuration that is not the goal, and a
memoryless group never leaves it. Mixing ``mix`` of the uniform policy into every row that
is *not* a goal view keeps the formed shape exactly as the table held it and gives every
other configuration a way out. A few configurations other than the goal show only goal
views (square16's 16 agents as a 2 x 8 block along a wall: every agent sees what an
agent of the formed square sees); ``goal_mix``, a far smaller mix into the goal views' rows
(default none), leaves those too.

The *goal views* of a task (``goal_views``) are the observation codes of every agent in
every placement of the shape in the world (``task.placements``: every translate, and with
``symmetric`` every variant, so the walls and obstacles next to a placement are read as an
agent there reads them). They are computed from the shape and the world, not from the
table. The result is a softmax table again (``theta = log p``, every probability positive
where a mix was added): the paper's agent model, the same actions, only other numbers; a
row with no mix keeps its ``theta`` unchanged, bit for bit. The file records the mixes
(``Policy.off_goal_mix``, ``Policy.goal_mix``); softening a softened table composes them
(``a + b - ab``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.exact.chain import observation_codes
from shapeform.policy import Policy, softmax
from shapeform.task import N_ACTIONS, N_OBS, Task


def goal_views(task: Task) -> np.ndarray:
    """int64[k], increasing: the observation codes an agent has in some placement of the
    task's shape (on a world set, in any of its worlds)."""
    return np.unique(observation_codes(task, task.placements))


def _checked_mix(value: float, name: str) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ShapeformError(f"{name} must be in [0, 1], got {value:g}")
    return value


def mixed_rows(theta: np.ndarray, rows: np.ndarray, mix: float) -> np.ndarray:
    """``theta`` with the ``rows`` (a boolean mask over the observation codes) of every
    table replaced by the log of ``(1 - mix) softmax + mix / 5``; the others unchanged."""
    out = theta.copy()
    if mix > 0.0 and rows.any():
        probs = (1.0 - mix) * softmax(theta[:, rows]) + mix / N_ACTIONS
        out[:, rows] = np.log(probs)
    return out


def soften(policy: Policy, task: Task, mix: float, goal_mix: float = 0.0) -> Policy:
    """``policy`` with ``mix`` of the uniform policy mixed into every row that is not a
    goal view of ``task`` and ``goal_mix`` into those that are (see the module docstring).
    Refuses a Q table (its rows are values, not a softmax) and mixes outside [0, 1]."""
    mix = _checked_mix(mix, "--mix")
    goal_mix = _checked_mix(goal_mix, "--goal-mix")
    if policy.kind != "softmax":
        raise ShapeformError(f"only a softmax policy can be softened, not a {policy.kind} "
                             "table")
    goal = np.zeros(N_OBS, dtype=bool)
    goal[goal_views(task)] = True
    theta = mixed_rows(mixed_rows(policy.theta, ~goal, mix), goal, goal_mix)
    return dataclasses.replace(
        policy, theta=theta,
        off_goal_mix=_composed(policy.off_goal_mix, mix),
        goal_mix=_composed(policy.goal_mix, goal_mix))


def _composed(first: float, second: float) -> float:
    """The one mix that two in turn make: ``1 - (1 - a)(1 - b)`` (exact for ``a = 0``)."""
    return first + second - first * second
