"""Parallel execution: the executors (serial, local processes, Ray).

- ``executors``: ``make_executor(backend, workers)`` and the three executors behind
  ``executor.map(fn, items) -> list`` (results in the order of ``items``).

This package sits below everything that uses it (it imports only shapeform.errors): the
backend and the worker count never change a result (every job is seeded by its own
numbers). The command line's ``--backend``/``--workers`` flags are ``shapeform.cli.common``'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

from shapeform.parallel.executors import (
    BACKENDS,
    Executor,
    ProcessExecutor,
    RayExecutor,
    SerialExecutor,
    Shared,
    default_workers,
    make_executor,
)

__all__ = ["BACKENDS", "PARALLEL_MIN_STEPS", "Executor", "ProcessExecutor", "RayExecutor", "SerialExecutor",
           "Shared", "default_workers", "make_executor", "split"]

T = TypeVar("T")

PARALLEL_MIN_STEPS = 1_000_000
"""The fewest simulated steps a piece of work (an estimate, the rest of an evaluation) must
hold for an executor's workers to gain on it on this 2-core machine: shorter work runs
in the caller's process, as it would serially (the same numbers either way). Below it the
crossing to a worker and back, and the second core's lower speed when both are busy, cost
more than the second core gives (``python -m benchmarks parallel``). Read at call time,
so a test can lower it."""


def split(items: Sequence[T], parts: int) -> list[list[T]]:
    """``items`` cut into at most ``parts`` contiguous, nearly equal, non-empty lists (so
    that what every piece needs, a policy table say, travels once per piece)."""
    parts = max(1, min(int(parts), len(items)))
    base, extra = divmod(len(items), parts)
    out, start = [], 0
    for p in range(parts):
        stop = start + base + (1 if p < extra else 0)
        out.append(list(items[start:stop]))
        start = stop
    return out
