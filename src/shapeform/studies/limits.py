"""The limit of a task: the best memoryless policy's exact steps to goal, where it can be
computed (``shapeform.exact``), for reports to set learned groups beside.

``limit(shape, world, shared)`` runs ``exact.optimize`` (``RESTARTS`` starting tables,
the uniform policy and random ones, seed ``SEED``, the exact module's default bound and
continuation) if the task's chain fits in ``exact.MAX_SIZE``, else returns None. A result
is kept in ``cache`` (a folder) as ``limit-<shape>-<world>-<tables>.json`` with the policy
beside it, so a report run again reads it instead of optimising again; the cached value
names the restarts, seed, bound and continuation it came from, and a cache made with other
settings (a file without bound and continuation: the direct descent at bound 4 of before
2026-12-17) is recomputed.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from shapeform.atomic import write_json_atomic
from shapeform.exact import MAX_SIZE, build_chain, chain_size, exact_steps, optimize
from shapeform.exact.optimize import DEFAULT_BOUND
from shapeform.policy import Policy, save_policy
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

RESTARTS = 5
"""Starting tables of a limit: the uniform policy and 4 random ones, each a continuation
(on line2 in 5x5 all 20 of `python -m benchmarks exact`'s continuation restarts reached
the same 3.1633, so 5 spend a quarter of the time on the same value)."""
SEED = 0


@dataclass(frozen=True)
class Limit:
    """The best memoryless policy found for a task (exact values, steps)."""

    shape: str
    world: str
    shared: bool
    value: float
    """The best restart's exact expected steps to goal."""
    median: float
    worst: float
    restarts: int
    seed: int
    seconds: float
    bound: float = 4.0
    """The box on every parameter (a file without it: version 0.2's 4)."""
    continuation: bool = False
    """Whether each restart widened its box (a file without it: it did not)."""


def cache_name(shape: str, world: str, shared: bool) -> str:
    tables = "shared" if shared else "per-agent"
    return f"limit-{Path(shape).stem}-{Path(world).stem}-{tables}"


def limit(shape: str, world: str, shared: bool = True,
          cache: str | Path | None = None) -> Limit | None:
    """The limit of ``shape`` in ``world`` with one shared table (or one per agent); None
    if the task's chain is over ``exact.MAX_SIZE``."""
    task = make_task(load_world(world), load_shape(shape))
    if chain_size(task).size > MAX_SIZE:
        return None
    path = Path(cache) / f"{cache_name(shape, world, shared)}.json" if cache else None
    if path is not None and path.is_file():
        found = Limit(**json.loads(path.read_text(encoding="utf-8")))
        if ((found.restarts, found.seed, found.bound, found.continuation)
                == (RESTARTS, SEED, DEFAULT_BOUND, True)):
            return found
    with threadpool_limits(limits=1):
        result = optimize(task, restarts=RESTARTS, seed=SEED, shared=shared,
                          chain=build_chain(task))
    values = np.sort(result.values)
    found = Limit(shape, world, shared, result.value, float(np.median(values)),
                  float(values[-1]), RESTARTS, SEED, result.seconds, result.bound, True)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_policy(path.with_suffix(".npz"), result.policy)
        write_json_atomic(path, asdict(found))
    return found


def exact_value(shape: str, world: str, policy: Policy) -> float:
    """``policy``'s exact expected steps to goal for ``shape`` in ``world`` (a task whose
    limit is known: its chain fits)."""
    with threadpool_limits(limits=1):
        return exact_steps(make_task(load_world(world), load_shape(shape)), policy)


def gap(steps: float, best: Limit | None) -> float | None:
    """How far ``steps`` is above the limit, as a fraction of it (None: no limit)."""
    return None if best is None else steps / best.value - 1.0
