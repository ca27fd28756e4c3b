"""Task sets: several (shape, world) tasks that one shared table trains on at once.

A task set is named by a *spec*, as ``shapeform train --tasks SPEC`` takes it: a comma
list of ``SHAPE@WORLD`` items, each a shape (a built-in name or an ASCII file) and a world
(``WxH``, a built-in name or an ASCII file), for example
``square4@7x7,benchmarks/shapes/square9.txt@10x10``. The tasks may hold groups of
different sizes: a shared table is indexed by observation, not by agent, so the same table
runs 4 agents and 25. The run's own ``--shape`` and ``--world`` must be one of the tasks
(the *home* task: the policy file is labelled with it and the per-iteration evaluation
runs in it).

How the tasks are mixed (``shapeform.learn.mixture``): every GPOMDP estimate is one
estimate per task, each from its own share of the estimate's steps (``--task-shares``, by
default equal) on its own random streams, combined into one gradient with the weighting
``--task-weighting`` names (``WEIGHTINGS``). The recorded form of a set (a run's
``config.json`` ``sources``) is each task's shape and world as ASCII art, so a run resumes
and reruns without the files it was named by.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

from shapeform import schema
from shapeform.errors import ShapeformError
from shapeform.task import Task, make_task
from shapeform.world import load_shape, load_world, parse_shape, parse_world

SEPARATOR = "@"
MAX_TASKS = 64
"""The most tasks a set may hold (each estimate runs every one)."""
MAX_TASK_SPEC = 10_000
"""The longest spec read (characters)."""
WEIGHTINGS = ("per-goal", "equal")
"""How a task set's estimates are combined: ``per-goal``, each task's gradient times its
training steps per goal (the gradient of the mean over the tasks of the log goal rate: a
task's relative improvement counts the same whatever its group's size), or ``equal``, the
plain mean of the gradients (the gradient of the mean goal rate, which the tasks with
frequent goals dominate)."""


def parse_task_spec(spec: str) -> list[tuple[str, str]]:
    """The ``(shape, world)`` names of a spec (see the module docstring), not yet read;
    one ``ShapeformError`` line for a malformed one."""
    if not isinstance(spec, str) or not spec.strip():
        raise ShapeformError(f"tasks {spec!r}: expected SHAPE@WORLD,... (one task or more)")
    if len(spec) > MAX_TASK_SPEC:
        raise ShapeformError(f"{spec[:40]}...: the task spec is {len(spec):,} characters "
                             f"long, more than the {MAX_TASK_SPEC:,} allowed")
    items = [x.strip() for x in spec.split(",")]
    if len(items) > MAX_TASKS:
        raise ShapeformError(f"{spec[:60]}: {len(items)} tasks, at most {MAX_TASKS}")
    out = []
    for item in items:
        shape, sep, world = item.partition(SEPARATOR)
        if not sep or not shape.strip() or not world.strip() or SEPARATOR in world:
            raise ShapeformError(f"tasks {spec[:60]}: expected SHAPE@WORLD, got {item[:40]!r}")
        out.append((shape.strip(), world.strip()))
    if len(set(out)) < len(out):
        raise ShapeformError(f"tasks {spec[:60]}: a task is named twice")
    return out


def parse_shares(text: str, count: int) -> tuple[float, ...]:
    """``--task-shares``: ``count`` positive numbers, comma-separated ('' : all equal)."""
    if not text.strip():
        return (1.0,) * count
    items = [x.strip() for x in text.split(",")]
    if len(items) != count:
        raise ShapeformError(f"task_shares {text[:60]!r}: {len(items)} shares for {count} tasks")
    shares = tuple(schema.real(x, "task_shares", "a share", 0.0, 1e9) for x in items)
    if not all(s > 0 and math.isfinite(s) for s in shares):
        raise ShapeformError(f"task_shares {text[:60]!r}: every share must be positive")
    return shares


def allot(n_steps: int, shares: Sequence[float]) -> list[int]:
    """An estimate's ``n_steps`` cut into the tasks' shares: ``floor(n_steps * s / sum)``
    each (at least 1), the steps left over one each to the first tasks."""
    total = float(sum(shares))
    parts = [max(1, math.floor(n_steps * s / total)) for s in shares]
    for j in range(max(0, int(n_steps) - sum(parts))):
        parts[j % len(parts)] += 1
    return parts


@dataclass(frozen=True, eq=False)
class TaskSet:
    """The compiled tasks of a set, its home task (one of them: the run's ``task_of``),
    the shares of an estimate's steps and the weighting (``WEIGHTINGS``)."""

    home: Task
    tasks: tuple[Task, ...]
    shares: tuple[float, ...]
    weighting: str = "per-goal"

    @property
    def n_agents(self) -> int:
        return self.home.n_agents

    @property
    def n_worlds(self) -> int:
        return len(self.tasks)

    def record(self) -> str:
        """The set as ``config.json`` records it: JSON, ``[shape name, shape art, world
        name, world art]`` per task."""
        return json.dumps([[t.shape.name, t.shape.to_ascii(), t.world.name, t.world.to_ascii()]
                           for t in self.tasks])


def home_index(names: list[tuple[str, str]], home: tuple[str, str], spec: str) -> int:
    """Where the run's ``home`` ``(shape, world)`` is among a spec's ``names``; refused in
    one line if it is none of them."""
    if home not in names:
        raise ShapeformError(f"tasks {spec[:60]}: the run's shape and world "
                             f"({home[0]}@{home[1]}) must be one of the tasks (give --shape "
                             "and --world)")
    return names.index(home)


def load_task_set(spec: str, home: tuple[str, str], symmetric: bool = False,
                  shares: str = "", weighting: str = "per-goal",
                  record: str = "") -> tuple[TaskSet, int]:
    """The task set ``spec`` names, each task compiled (and checked: the shape must fit
    its world), and the index of the ``home`` ``(shape, world)`` among them; with a
    ``record`` (``TaskSet.record``'s text), its tasks from their recorded art (no file
    is read). The home task is ``tasks[index]``; a caller that has its own home task
    replaces it (``with_home``)."""
    names = parse_task_spec(spec)
    index = home_index(names, home, spec)
    if record:
        rows = json.loads(record)
        if len(rows) != len(names):
            raise ShapeformError(f"tasks {spec[:60]}: the record holds {len(rows)} tasks, "
                                 f"the spec {len(names)}")
        tasks = [make_task(parse_world(w_art, source=w), parse_shape(s_art, source=s), symmetric)
                 for s, s_art, w, w_art in rows]
    else:
        tasks = [make_task(load_world(w), load_shape(s), symmetric) for s, w in names]
    if weighting not in WEIGHTINGS:
        raise ShapeformError(f"unknown task_weighting {weighting!r} (use {'|'.join(WEIGHTINGS)})")
    task_set = TaskSet(tasks[index], tuple(tasks), parse_shares(shares, len(tasks)), weighting)
    return task_set, index


def with_home(task_set: TaskSet, index: int, home: Task) -> TaskSet:
    """``task_set`` with task ``index`` replaced by ``home`` (the run's own task value, so
    that the home task is the one it evaluates in), every task under ``home``'s
    perturbations."""
    tasks = [home if j == index else t.perturbed(home.perturbations)
             for j, t in enumerate(task_set.tasks)]
    return TaskSet(home, tuple(tasks), task_set.shares, task_set.weighting)
