"""Shared test helpers: random worlds and shapes for property tests, the shared/ folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.policy import load_policy
from shapeform.task import Task, make_task, make_world_set_task
from shapeform.world import Shape, World, _normalise, validate_world

SHARED = Path(__file__).resolve().parents[2] / "shared"

TIMING_COLUMNS = {"wall_seconds"}
"""history.csv columns that measure time (they differ between any two runs)."""


def run_numbers(folder: Path) -> tuple[np.ndarray, list[dict]]:
    """A finished run's policy tables and history rows without the timing columns: what
    two runs of one configuration must share, whatever backend ran them."""
    history = [{k: v for k, v in row.items() if k not in TIMING_COLUMNS}
               for row in rundir.read_history(folder)]
    return load_policy(folder / rundir.POLICY).theta, history


@st.composite
def tasks(draw, max_side: int = 7, max_agents: int = 6) -> Task:
    """A random valid task: a connected world with obstacles and a shape that fits."""
    height = draw(st.integers(1, max_side))
    width = draw(st.integers(2 if height == 1 else 1, max_side))
    density = draw(st.sampled_from([0.0, 0.1, 0.25]))
    bits = draw(st.lists(st.floats(0, 1), min_size=height * width, max_size=height * width))
    blocked = np.array(bits).reshape(height, width) < density
    try:
        world = validate_world(World(blocked=blocked, name="random"))
    except ShapeformError:
        assume(False)
    n = draw(st.integers(1, min(max_agents, world.n_free)))
    cells = draw(st.lists(st.tuples(st.integers(0, 2), st.integers(0, 3)), min_size=n,
                          max_size=n, unique=True))
    shape = Shape(cells=_normalise(cells), name="random")
    symmetric = draw(st.booleans())
    try:
        return make_task(world, shape, symmetric)
    except ShapeformError:
        assume(False)
        raise


@st.composite
def world_sets(draw, max_side: int = 6, max_worlds: int = 4) -> Task:
    """A random world set (2 to ``max_worlds`` worlds) and a shape that fits each."""
    first = draw(tasks(max_side=max_side, max_agents=4))
    worlds = [first.world]
    for _ in range(draw(st.integers(1, max_worlds - 1))):
        height = draw(st.integers(1, max_side))
        width = draw(st.integers(2 if height == 1 else 1, max_side))
        bits = draw(st.lists(st.floats(0, 1), min_size=height * width,
                             max_size=height * width))
        blocked = np.array(bits).reshape(height, width) < draw(st.sampled_from([0.0, 0.2]))
        try:
            worlds.append(validate_world(World(blocked=blocked, name="random")))
        except ShapeformError:
            assume(False)
    try:
        return make_world_set_task(worlds, first.shape, first.symmetric)
    except ShapeformError:
        assume(False)
        raise


def random_cum(rng: np.random.Generator, tables: int) -> np.ndarray:
    """A random softmax policy's cumulative table (``tables`` x 6561 x 5)."""
    from shapeform.policy import cumulative, softmax

    return cumulative(softmax(rng.normal(0, 2, size=(tables, 3**8, 5))))
