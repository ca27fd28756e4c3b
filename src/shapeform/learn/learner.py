"""The ``Learner`` protocol every training method implements, and the method registry.

``shapeform.learn.run`` drives a learner: it calls ``iterate`` until a budget is reached or
the learner has ``converged``, evaluates ``policy()`` after every iteration, and checkpoints
``state_arrays()`` (plain arrays, no pickle) so that ``load_state_arrays`` can resume.
"""

from __future__ import annotations

import importlib
from typing import Protocol

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.learn.config import TrainConfig
from shapeform.policy import Policy
from shapeform.task import Task


class Learner(Protocol):
    def __init__(self, task: Task, config: TrainConfig, executor: object = None) -> None:
        """``executor``: a ``shapeform.parallel`` executor the learner may map its
        independent work over (it must not change any number); None runs it here."""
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


LEARNERS: dict[str, tuple[str, str]] = {
    "gpomdp": ("shapeform.learn.gsearch", "MaGradAscent"),
    "hql": ("shapeform.learn.hql", "HQLLearner"),
}
"""Method name -> (module, class), imported only when the method is used, so that a
missing or broken module does not break the others."""


def learner_class(method: str) -> type:
    """The class that implements ``method``."""
    if method not in LEARNERS:
        raise ShapeformError(f"unknown method {method!r} (use {'|'.join(LEARNERS)})")
    module_name, class_name = LEARNERS[method]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ShapeformError(f"method {method!r} is not available ({exc})") from None
    return getattr(module, class_name)
