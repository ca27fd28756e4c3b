"""The warm-up: a training run's kernels compiled before its training clock starts.

numba compiles a kernel at its first call with each tuple of argument types, or loads it
from its on-disk cache (``*.nbi`` / ``*.nbc`` under ``__pycache__``); on a cold cache that
is tens of CPU seconds (docs/deeprl/compile-off-the-clock.txt). Paid inside the first
iteration, it would count against ``time_limit`` on either ``time_clock`` and leave the
best-so-far curve empty for its first seconds, a cost a peer's clock does not carry.
``warm_up`` pays it first: ``Run.step`` calls it (through ``Run.warm_up``) once per
process, before its first iteration's clock starts, and records its seconds
(``summary.json``'s ``warmup_seconds`` and ``warmup_cpu_seconds``, a line in
``events.log``), so the cost is shown, not hidden.
"""

from __future__ import annotations

import time

import numpy as np

from shapeform.evaluate import steps_to_goal, steps_to_hold
from shapeform.learn.learner import Learner
from shapeform.learn.mixture import evaluate_tasks
from shapeform.policy import Policy
from shapeform.seeding import WARMUP, stream_state
from shapeform.task import Task
from shapeform.taskset import TaskSet


def warm_up(learner: Learner, policy: Policy, task: Task, training: Task | TaskSet,
            seed: int, hold: int) -> tuple[float, float]:
    """Compile (or load from numba's cache) every kernel a run calls, here (never on an
    executor's workers: they warm up by themselves, ``Executor.ready``): the learner's
    (``Learner.warm_up``: its own calls, one step long, so with the argument types of
    training: the same dtypes, perturbations, reward and kernels) and the evaluations'
    (one episode of at most one step of ``policy``, the learner's current policy labelled
    with the run's world, on ``task`` with the per-iteration evaluation's ``hold``, and
    for a task set ``training`` on each of its tasks).

    Changes nothing of the learner and draws no stream of the run: every draw is from a
    stream of the run's ``seed`` and the key ``WARMUP``, thrown away (a stream is a pure
    function of its seed and key), so a seeded run warmed up gives the numbers it gives
    without. Returns the warm-up's wall and CPU seconds (``time.perf_counter``,
    ``time.process_time``)."""
    start, cpu = time.perf_counter(), time.process_time()
    learner.warm_up()
    eval_seed = int(stream_state(seed, WARMUP)[0] >> np.uint64(1))
    steps_to_hold(task, policy, 1, eval_seed, hold, 1)
    steps_to_goal(task, policy, 1, eval_seed, 1)
    if isinstance(training, TaskSet):
        evaluate_tasks(training, policy, 1, eval_seed, 1)
    return time.perf_counter() - start, time.process_time() - cpu
