"""GPOMDP over a task set (``shapeform.taskset``): one estimate per task, combined.

One shared table ``theta`` is trained on tasks ``j = 1..K`` (shapes and worlds, groups of
any size). The objective is the mean over the tasks,

    J(theta) = (1/K) sum_j f(eta_j(theta)),

``eta_j`` task ``j``'s goal rate (goals per training step, what GPOMDP's ``Delta_j``
estimates the gradient of). ``--task-weighting per-goal`` (the default) takes
``f = log``: ``grad J = (1/K) sum_j grad eta_j / eta_j``, each task's estimate times its
training steps per goal ``steps_j / goals_j`` in that same estimate. A task's relative
improvement then counts the same whatever its group's size, which is what a target of
"within 2x of each task's own policy" asks for; with ``equal`` (``f`` the identity) the
tasks with frequent goals, the small groups, would dominate: 4 agents in 3x3 reach their
square about every 5 steps, 25 agents in 18x18 about every 90.

Each task's estimate draws its own streams: the chains of key ``(*key, j)``, so the
numbers do not depend on the order in which the tasks run or on the executor, and its
steps are its share of the estimate's (``taskset.allot``); it runs on the executor's
workers when the whole estimate is long enough (``parallel_share``). The combined estimate's
``steps_per_goal`` (what the T schedule, the rate guard and ``select_by = train`` read) is
the geometric mean of the tasks' (a task with no goal counts as one), and its goal rate is
0 if any task saw no goal, so a line-search point at which one group never forms its
square counts as overshot.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from shapeform import parallel
from shapeform.evaluate import steps_to_goal
from shapeform.learn.gpomdp import Estimate, GpomdpEstimator
from shapeform.parallel import Executor
from shapeform.policy import Policy, for_group
from shapeform.taskset import TaskSet, allot


def counted_steps_per_goal(part: Estimate) -> float:
    """A task's training steps per goal in its estimate, a task with no goal counting as
    one (so that the geometric mean and the weights stay finite)."""
    return part.steps / max(part.goals, 1)


@dataclass(frozen=True)
class MixedEstimate(Estimate):
    """A task set's estimate: ``grad``, ``p`` and ``p_se`` combined, ``steps`` and
    ``goals`` summed over ``parts`` (each task's own estimate)."""

    parts: tuple[Estimate, ...] = ()

    @property
    def steps_per_goal(self) -> float:
        logs = [math.log(counted_steps_per_goal(p)) for p in self.parts]
        return math.exp(sum(logs) / len(logs))

    @property
    def rate(self) -> float:
        if any(p.goals == 0 for p in self.parts):
            return 0.0
        return 1.0 / self.steps_per_goal

    def columns(self) -> dict[str, float]:
        """Each task's training steps per goal (history.csv's ``task<j>_steps_per_goal``)."""
        return {f"task{j}_steps_per_goal": p.steps_per_goal
                for j, p in enumerate(self.parts, start=1)}


def weights(parts: list[Estimate], weighting: str) -> list[float]:
    """Each task's factor in the combined gradient (see the module docstring)."""
    k = len(parts)
    if weighting == "equal":
        return [1.0 / k] * k
    return [counted_steps_per_goal(p) / k for p in parts]


def mix(parts: list[Estimate], weighting: str, seconds: float) -> MixedEstimate:
    """The tasks' estimates combined, in task order (the same bits on every backend)."""
    w = weights(parts, weighting)
    grad = np.zeros_like(parts[0].grad)
    for wj, part in zip(w, parts):
        grad += wj * part.grad
    p = sum(wj * part.p for wj, part in zip(w, parts))
    p_se = math.sqrt(sum((wj * part.p_se) ** 2 for wj, part in zip(w, parts)))
    return MixedEstimate(grad, sum(x.steps for x in parts), sum(x.goals for x in parts),
                         p, p_se, seconds, tuple(parts))


def parallel_share(fraction: float) -> int:
    """The least steps of a task's estimate that go to the workers: its share of
    ``parallel.PARALLEL_MIN_STEPS``, so that a task set's estimate is spread over the
    workers when the whole of it would be (a task's share alone is often below it)."""
    return max(1, math.floor(parallel.PARALLEL_MIN_STEPS * fraction))


class TaskSetEstimator:
    """``GpomdpEstimator``'s ``estimate`` over a ``TaskSet``: one estimator per task (the
    same settings, one shared table), their estimates mixed (``mix``)."""

    def __init__(self, task_set: TaskSet, beta: float, seed: int, executor: Executor | None,
                 **options) -> None:
        self.task_set = task_set
        self.tables = 1
        total = sum(task_set.shares)
        self.estimators = [GpomdpEstimator(t, beta, seed, shared=True, executor=executor,
                                           parallel_min=parallel_share(share / total),
                                           **options)
                           for t, share in zip(task_set.tasks, task_set.shares)]

    def warm_up(self, theta: np.ndarray) -> None:
        """``GpomdpEstimator.warm_up`` for every task (each its own argument types)."""
        for estimator in self.estimators:
            estimator.warm_up(theta)

    def estimate(self, theta: np.ndarray, n_steps: int, key: tuple[int, ...],
                 direction: np.ndarray | None = None) -> MixedEstimate:
        """The mixed estimate at ``theta`` from ``n_steps`` steps, task ``j``'s share on
        the chains of key ``(*key, j)``."""
        start = time.perf_counter()
        lengths = allot(n_steps, self.task_set.shares)
        parts = [e.estimate(theta, n, (*key, j), direction)
                 for j, (e, n) in enumerate(zip(self.estimators, lengths))]
        return mix(parts, self.task_set.weighting, time.perf_counter() - start)


def evaluate_tasks(task_set: TaskSet, policy: Policy, episodes: int, seed: int,
                   max_steps: int, executor: Executor | None = None) -> list[dict]:
    """``policy``'s table on every task of the set (its agents set to each task's group),
    ``episodes`` random starts each from ``seed``: a summary's ``tasks`` rows."""
    rows = []
    for task in task_set.tasks:
        result = steps_to_goal(task, for_group(policy, task), episodes, seed, max_steps,
                               executor=executor)
        rows.append({"shape": task.shape.name, "world": task.world.name,
                     "agents": task.n_agents, "steps_to_goal_mean": result.mean,
                     "steps_to_goal_sem": result.sem, "steps_to_goal_median": result.median,
                     "censored": result.censored, "episodes": result.episodes})
    return rows
