"""The numba hot loops, all in this package; the tests hold each to the contract's
independent reading in ``shapeform.reference`` (see docs/architecture.md, "Twins").

- ``rules``: the task as one value (``KernelTask``), the goal test, the training run's
  reward, an episode's reward and termination: the rules every kernel calls.
- ``agents``: the random stream, an observation, an action draw, a move: the agents' step.
- ``noise``: the perturbed step (sensor errors, stalls, asynchrony, slips); for a kernel
  stepping one group at a time, ``sense`` and ``step_agents``.
- ``simulator``: random starts, rollouts, the training run.
- ``gpomdp``: the all-agents GPOMDP gradient estimate (paper eq. 5-6).
- ``hql``: hysteretic Q-learning.
- ``vector``: the environments' steps: one group (``ShapeFormationEnv``) or many in one
  call (``VectorEnv``), with the same-step autoreset;
- ``continuous``: continuous execution, robots in R² running a grid policy through a
  lattice controller (``shapeform.continuous``).
"""

from shapeform.kernels.agents import (
    apply_actions,
    choose_actions,
    next_u64,
    observe,
    sample_action,
    uniform01,
)
from shapeform.kernels.noise import sense, step_agents
from shapeform.kernels.rules import (
    NO_PERTURBATIONS,
    REWARDS,
    KernelTask,
    Perturbations,
    Training,
    episode_outcome,
    goal_of,
    is_goal,
    near_shape,
    reward_code,
    training_restart,
)
from shapeform.kernels.simulator import (
    continuing_run,
    draw_world,
    near_goal_start,
    random_start,
    random_start_in,
    record_episode,
    steps_to_goal,
    steps_to_hold,
    training_start,
    training_steps,
    training_walk,
)

__all__ = [
    "NO_PERTURBATIONS", "REWARDS", "KernelTask", "Perturbations", "Training", "apply_actions",
    "choose_actions", "continuing_run", "draw_world", "episode_outcome", "goal_of", "is_goal",
    "near_goal_start", "near_shape", "next_u64", "observe", "random_start", "random_start_in",
    "record_episode", "reward_code", "sample_action", "sense", "step_agents", "steps_to_goal",
    "steps_to_hold", "training_restart", "training_start", "training_steps", "training_walk",
    "uniform01",
]
