"""A lower bound on the steps to the shape from a start: what a centralised planner that
knows every position could not beat (issue 24, the cost law).

An agent moves at most one cell a step, so a group at ``cells`` needs at least as many
steps as the largest Manhattan distance one of its agents must cover to reach its cell of
the goal placement. The planner chooses the placement and which agent takes which cell:
the bound is ``min over placements p of min over bijections s of max_i |x_i - p_s(i)|_1``,
a *bottleneck assignment* for each placement. It ignores everything that makes the task
hard for the agents: collisions, obstacles (a detour only lengthens a path) and the
agents' partial views, so the paper's measure (mean steps to the goal from random starts)
is at least its expectation over random starts, ``expected_bound``.

A bottleneck assignment is solved by thresholding: the smallest distance ``t`` among the
matrix's values for which a perfect matching uses only pairs at distance ``<= t``
(``scipy.optimize.linear_sum_assignment`` on the 0/1 matrix ``[d > t]`` finds one iff its
cost is 0), found by bisection over the sorted values.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from shapeform.errors import ShapeformError
from shapeform.world import Shape, World, placements


def distances(cells: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Manhattan distances ``d[..., i, j] = |cells[i] - targets[..., j]|_1`` (int64;
    ``cells`` int[n, 2], ``targets`` int[..., n, 2], (row, column) pairs)."""
    diff = np.abs(cells[:, None, :] - targets[..., None, :, :])
    return diff.sum(axis=-1)


def perfect_within(d: np.ndarray, t: int) -> bool:
    """True if some bijection of rows to columns uses only entries ``<= t``."""
    over = (d > t).astype(np.int64)
    rows, cols = linear_sum_assignment(over)
    return int(over[rows, cols].sum()) == 0


def bottleneck(d: np.ndarray, below: int | None = None) -> int | None:
    """The bottleneck assignment's value of the square matrix ``d``: the least ``t`` such
    that a bijection of rows to columns has every entry ``<= t``. With ``below``, ``None``
    if that value is not below it (a caller's best so far: the bisection stops early)."""
    values = np.unique(d)
    lo = max(int(d.min(axis=1).max()), int(d.min(axis=0).max()))  # each row and column
    values = values[values >= lo]
    if below is not None:
        values = values[values < below]
        if len(values) == 0 or not perfect_within(d, int(values[-1])):
            return None
    hi = len(values) - 1     # values[hi] is feasible (the largest value always is)
    low = 0
    while low < hi:
        mid = (low + hi) // 2
        if perfect_within(d, int(values[mid])):
            hi = mid
        else:
            low = mid + 1
    return int(values[hi])


def placement_cells(world: World, shape: Shape, symmetric: bool = False) -> np.ndarray:
    """int64[P, n, 2]: the (row, column) cells of every goal placement in ``world``."""
    cells = placements(world, shape, symmetric)
    if not cells:
        raise ShapeformError(f"{shape.name}: no placement in world {world.name}")
    return np.array(cells, dtype=np.int64).reshape(len(cells), shape.n, 2)


def start_bound(cells: np.ndarray, targets: np.ndarray) -> int:
    """The bound for one start: ``cells`` int[n, 2] the agents' cells, ``targets``
    (``placement_cells``) the placements; the least bottleneck over them. Placements are
    tried in the order of a cheap bound on each (every agent must reach some cell of it,
    every cell must be reached), and skipped once that bound reaches the best so far."""
    d = distances(np.asarray(cells, dtype=np.int64), targets)
    cheap = np.maximum(d.min(axis=2).max(axis=1), d.min(axis=1).max(axis=1))
    best: int | None = None
    for p in np.argsort(cheap, kind="stable"):
        if best is not None and cheap[p] >= best:
            break
        value = bottleneck(d[p], below=best)
        if value is not None:
            best = value
    assert best is not None
    return best


def expected_bound(world: World, shape: Shape, samples: int, seed: int = 0,
                   symmetric: bool = False) -> tuple[float, float]:
    """``(mean, standard error)`` of ``start_bound`` over ``samples`` uniformly random
    starts (``n`` distinct free cells, numpy's generator seeded with ``seed``)."""
    if samples < 1:
        raise ShapeformError("the bound needs at least one sample")
    targets = placement_cells(world, shape, symmetric)
    free = np.array(world.free_cells(), dtype=np.int64)
    rng = np.random.default_rng(seed)
    values = np.array([start_bound(free[rng.choice(len(free), shape.n, replace=False)],
                                   targets) for _ in range(samples)], dtype=np.float64)
    sem = float(values.std(ddof=1) / np.sqrt(samples)) if samples > 1 else 0.0
    return float(values.mean()), sem
