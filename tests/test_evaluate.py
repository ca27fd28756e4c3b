"""Steps-to-goal evaluation: statistics, determinism, the reference figures."""

from __future__ import annotations

import numpy as np
import pytest

from shapeform.evaluate import EVAL_BLOCK, episode_steps, steps_to_goal, summarise
from shapeform.policy import uniform_policy
from shapeform.task import make_task
from shapeform.world import load_shape, load_world


def task_of(shape, world):
    return make_task(load_world(world), load_shape(shape))


def test_uniform_line2_matches_the_reference_table():
    """SEMANTICS.md: 27.4 +- 0.2 steps for line2 in 5x5; within 3 combined standard errors."""
    stats = steps_to_goal(task_of("line2", "5x5"), None, 20_000, seed=11)
    combined = np.hypot(0.2, stats.sem)
    assert abs(stats.mean - 27.4) < 3 * combined, stats


def test_evaluation_is_deterministic_for_a_seed_and_varies_with_it():
    task = task_of("line2", "5x5")
    a = episode_steps(task, None, 600, seed=3)
    assert np.array_equal(a, episode_steps(task, None, 600, seed=3))
    assert not np.array_equal(a, episode_steps(task, None, 600, seed=4))
    # Block b's episodes do not depend on how many blocks follow it.
    assert np.array_equal(a[:EVAL_BLOCK], episode_steps(task, None, EVAL_BLOCK, seed=3))


def test_ones_table_equals_the_uniform_policy():
    task = task_of("square4", "4x4")
    assert np.array_equal(episode_steps(task, None, 300, seed=1),
                          episode_steps(task, uniform_policy(task), 300, seed=1))


def test_censored_episodes_are_counted_at_the_cap_not_dropped():
    stats = steps_to_goal(task_of("square4", "7x7"), None, 50, seed=0, max_steps=100)
    assert stats.episodes == 50
    assert stats.censored > 30
    assert stats.max == 100


def test_statistics_by_hand():
    raw = np.array([0, 2, 4, 6, -1 - 10])  # last one censored at a cap of 10
    stats = summarise(raw, max_steps=10, seconds=0.0)
    assert stats.mean == pytest.approx(4.4)
    assert stats.median == 4
    assert stats.std == pytest.approx(np.std([0, 2, 4, 6, 10], ddof=1))
    assert stats.sem == pytest.approx(stats.std / np.sqrt(5))
    assert stats.p90 == pytest.approx(np.percentile([0, 2, 4, 6, 10], 90))
    assert (stats.max, stats.censored) == (10, 1)


def test_start_already_a_goal_counts_zero_steps():
    task = task_of("line2", "2x1")  # every start is a goal
    assert episode_steps(task, None, 10, seed=0).tolist() == [0] * 10
