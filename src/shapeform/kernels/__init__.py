"""The numba hot loops, all in this package; each has a plain-Python twin in
``shapeform.reference`` that the tests hold it equal to.

- ``simulator``: the random stream, observe, step, goal test, random starts, rollouts.
- ``gpomdp``: the all-agents GPOMDP gradient estimate (paper eq. 5-6).
- ``hql``: hysteretic Q-learning.
- ``vector``: the environments' steps: one group (``ShapeFormationEnv``) or many in one
  call (``VectorEnv``), with the same-step autoreset.
"""

from shapeform.kernels.simulator import (
    apply_actions,
    choose_actions,
    continuing_run,
    draw_world,
    is_goal,
    near_goal_start,
    near_shape,
    next_u64,
    observe,
    random_start,
    random_start_in,
    record_episode,
    sample_action,
    steps_to_goal,
    training_start,
    uniform01,
)

__all__ = [
    "apply_actions", "choose_actions", "continuing_run", "draw_world", "is_goal",
    "near_goal_start", "near_shape", "next_u64", "observe", "random_start",
    "random_start_in", "record_episode", "sample_action", "steps_to_goal", "training_start",
    "uniform01",
]
