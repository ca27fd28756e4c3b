"""Parallel execution: executors (serial, local processes, Ray) and the ``sweep`` command.

- ``executors``: ``make_executor(backend, workers)`` and the three executors behind
  ``executor.map(fn, items) -> list`` (results in the order of ``items``).
- ``sweep``: ``shapeform sweep FILE.toml --out DIR``, a grid of training runs.

Every heavy command takes ``--backend serial|processes|ray --workers N``
(``add_executor_arguments``); the backend and the worker count never change a result.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TypeVar

from shapeform.parallel.executors import (
    BACKENDS,
    Executor,
    ProcessExecutor,
    RayExecutor,
    SerialExecutor,
    default_workers,
    make_executor,
)

__all__ = ["BACKENDS", "Executor", "ProcessExecutor", "RayExecutor", "SerialExecutor",
           "add_executor_arguments", "default_workers", "executor_from_args", "make_executor",
           "split"]

T = TypeVar("T")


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


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--backend`` and ``--workers`` (execution settings: they change no number)."""
    parser.add_argument("--backend", choices=BACKENDS, default="serial",
                        help="where the work runs: serial (here), processes (local worker "
                             "processes) or ray (RAY_ADDRESS's cluster, or a local one); "
                             "results are the same with each (default: serial)")
    parser.add_argument("--workers", type=int, default=0, metavar="N",
                        help="worker processes or Ray CPUs (0: one per core / all)")


def executor_from_args(args: argparse.Namespace) -> Executor:
    return make_executor(getattr(args, "backend", "serial"), getattr(args, "workers", 0))
