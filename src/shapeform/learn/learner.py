"""The ``Learner`` protocol every training method implements, and the methods by name.

``shapeform.learn.run`` drives a learner: it calls ``warm_up`` once, before its training
clock starts, then ``iterate`` until a budget is reached or the learner has ``converged``,
evaluates ``policy()`` after every iteration, and checkpoints ``state_arrays()`` (plain
arrays, no pickle) so that ``load_state_arrays`` can resume.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.learn.ascent import MaGradAscent
from shapeform.learn.config import METHODS, TrainConfig
from shapeform.learn.hql import HQLLearner
from shapeform.parallel import Executor
from shapeform.policy import Policy
from shapeform.task import Task


class Learner(Protocol):
    def __init__(self, task: Task, config: TrainConfig,
                 executor: Executor | None = None) -> None:
        """``executor``: a ``shapeform.parallel`` executor the learner may map its
        independent work over (it must not change any number); None runs it here."""
        ...

    def warm_up(self) -> None:
        """Compile (or load from numba's on-disk cache) every kernel ``iterate`` calls, by
        calling it on a one-step problem of the arguments' types (this task, its
        perturbations and reward), so that the first ``iterate`` pays no compilation.
        Changes no state and consumes no random stream of the run: a run warmed up or not
        gives the same numbers."""
        ...

    def iterate(self) -> dict[str, float]:
        """One iteration; returns its history.csv columns (``simulated_steps``, the total
        so far, among them)."""
        ...

    def policy(self) -> Policy:
        """The current policy."""
        ...

    def converged(self) -> bool:
        """The learner's own stopping rule."""
        ...

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything needed to resume (plain arrays)."""
        ...

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None: ...


LEARNERS: dict[str, type] = {"gpomdp": MaGradAscent, "hql": HQLLearner}
"""Method name (``TrainConfig.method``) -> the class that implements it."""
assert tuple(LEARNERS) == METHODS


def make_learner(task: Task, config: TrainConfig,
                 executor: Executor | None = None) -> Learner:
    """The learner ``config.method`` names, for ``task``."""
    if config.method not in LEARNERS:
        raise ShapeformError(f"unknown method {config.method!r} (use {'|'.join(LEARNERS)})")
    return LEARNERS[config.method](task, config, executor=executor)
