"""The centralised lower bound (``shapeform.lower_bound``) against brute force on tiny
tasks: every placement, every assignment of agents to its cells."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import examples, tasks
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform import lower_bound
from shapeform.errors import ShapeformError
from shapeform.world import load_shape, load_world, placements

pytestmark = pytest.mark.unit


def brute(world, shape, cells, symmetric=False) -> int:
    return min(max(abs(a[0] - b[0]) + abs(a[1] - b[1]) for a, b in zip(cells, order))
               for p in placements(world, shape, symmetric)
               for order in itertools.permutations(p))


@settings(max_examples=examples(150), deadline=None)
@given(task=tasks(max_side=5, max_agents=5), seed=st.integers(0, 2**32 - 1))
def test_the_bound_is_the_brute_force_minimum(task, seed):
    free = task.world.free_cells()
    rng = np.random.default_rng(seed)
    cells = [free[i] for i in rng.choice(len(free), task.n_agents, replace=False)]
    targets = lower_bound.placement_cells(task.world, task.shape, task.symmetric)
    assert lower_bound.start_bound(np.array(cells), targets) == brute(
        task.world, task.shape, cells, task.symmetric)


def test_the_bottleneck_of_a_known_matrix():
    d = np.array([[1, 9, 9], [9, 2, 3], [9, 3, 9]])
    assert lower_bound.bottleneck(d) == 3          # 0-0, 1-2, 2-1: max(1, 3, 3)
    assert lower_bound.bottleneck(d, below=3) is None
    assert lower_bound.bottleneck(d, below=4) == 3


def test_expected_bound_of_a_formed_world():
    """In a world that is the shape, every start is a goal: the bound is 0."""
    mean, sem = lower_bound.expected_bound(load_world("2x2"), load_shape("square4"), 5)
    assert (mean, sem) == (0.0, 0.0)
    mean, sem = lower_bound.expected_bound(load_world("7x7"), load_shape("square4"), 200)
    assert 1.0 < mean < 6.0 and sem > 0.0
    with pytest.raises(ShapeformError):
        lower_bound.expected_bound(load_world("7x7"), load_shape("square4"), 0)
