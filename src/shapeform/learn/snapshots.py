"""Held policies: the policy a run would return if it stopped at a given training time.

A run's best-so-far curve read off its per-iteration evaluations (200 random starts) is
too coarse to compare two learners whose policies differ by a fraction of a step, and a
curve that takes the lowest of many noisy evaluations is biased low. ``snapshot_at``
("10,30,60,300,900": seconds on the run's ``time_clock``) writes instead, for every mark
``t``, the policy the run holds at ``t`` (its best choice among the iterations finished by
``t``) to ``snapshots/at-<t>s.npz``; a mark after the run's end gets the returned policy.
Those files can then be measured on as many starts as one likes, or exactly
(``shapeform exact``), by the same measure for every learner (``benchmarks.deeprl``'s PPO
networks are written the same way).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from shapeform import schema
from shapeform.errors import ShapeformError
from shapeform.policy import Policy, save_policy

SNAPSHOTS = "snapshots"
"""The run folder's subfolder of held policies."""
MAX_MARKS = 100


def parse_marks(text: str) -> tuple[float, ...]:
    """``snapshot_at``: positive seconds, comma-separated, increasing ('': none)."""
    if not text.strip():
        return ()
    items = [x.strip() for x in text.split(",")]
    if len(items) > MAX_MARKS:
        raise ShapeformError(f"snapshot_at: {len(items)} marks, at most {MAX_MARKS}")
    marks = tuple(schema.real(x, "snapshot_at", "a time in seconds", 0.0, 1e9) for x in items)
    if not all(m > 0 for m in marks):  # schema.real refused the non-finite
        raise ShapeformError(f"snapshot_at {text[:60]!r}: every time must be positive")
    if any(b <= a for a, b in itertools.pairwise(marks)):
        raise ShapeformError(f"snapshot_at {text[:60]!r}: the times must increase")
    return marks


def snapshot_path(folder: str | Path, mark: float) -> Path:
    """Where the policy held at training time ``mark`` is written."""
    return Path(folder) / SNAPSHOTS / f"at-{mark:g}s.npz"


def read_snapshots(folder: str | Path) -> dict[float, Path]:
    """Mark -> file of the held policies written in ``folder`` (none: empty)."""
    found: dict[float, Path] = {}
    for path in (Path(folder) / SNAPSHOTS).glob("at-*s.npz"):
        try:
            found[float(path.name[3:-5])] = path
        except ValueError:
            continue
    return dict(sorted(found.items()))


class Marks:
    """The marks still to pass. ``passed(now, held)`` is called after every iteration or
    checkpoint that ended at training time ``now``, *before* that iteration's policy
    counts: every mark before ``now`` (and before ``budget``) gets ``held()``, the policy
    held before it (nothing is written if there is none: no iteration had finished by that
    mark). ``finish(held)`` gives every mark left the returned policy: so a mark at or after
    the run's budget gets what a run of that budget returns, the iteration that crossed the
    budget included. ``write(mark, policy)`` stores one; marks before ``now`` at the start
    (a resumed run's) were passed before and are left out."""

    def __init__(self, marks: tuple[float, ...], write: Callable[[float, Policy], None],
                 now: float = 0.0, budget: float = math.inf) -> None:
        self.pending = [m for m in marks if m >= now]
        self.write = write
        self.budget = budget

    def passed(self, now: float, held: Callable[[], Policy | None]) -> None:
        while self.pending and self.pending[0] < min(now, self.budget):
            mark = self.pending.pop(0)
            policy = held()
            if policy is not None:
                self.write(mark, policy)

    def finish(self, held: Callable[[], Policy | None]) -> None:
        self.budget = math.inf
        self.passed(math.inf, held)


def folder_writer(folder: str | Path) -> Callable[[float, Policy], None]:
    """``Marks``' writer into ``folder``'s ``snapshots/`` (atomic, as every policy file)."""

    def write(mark: float, policy: Policy) -> None:
        path = snapshot_path(folder, mark)
        path.parent.mkdir(parents=True, exist_ok=True)
        save_policy(path, policy)

    return write


def run_marks(config: Any, folder: str | Path, now: float) -> Marks:
    """A run's marks (``config``: a ``TrainConfig``; its ``eval.snapshot_at``, its
    ``time_limit`` the budget) into ``folder``, from training time ``now`` (a resumed
    run's marks before its checkpoint were passed before)."""
    limit = config.time_limit
    return Marks(parse_marks(config.eval.snapshot_at), folder_writer(folder), now,
                 limit if limit > 0 else math.inf)
