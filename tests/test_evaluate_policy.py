"""``evaluate_policy``: any callable policy measured as the tables are. A callable that
samples a table with the draws it is handed gives ``steps_to_goal``'s numbers exactly; the
lockstep kernel equals its plain-Python twin (``reference.lockstep``) on random tasks and
world sets; goal starts count 0 steps, censoring is at the cap, bad actions are refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import examples, tasks, world_sets
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform.env.observation import ONEHOTS, VIEWS
from shapeform.errors import ShapeformError
from shapeform.evaluate import (
    EVAL_BLOCK,
    evaluate_policy,
    steps_to_goal,
    table_act,
)
from shapeform.policy import Policy, load_policy
from shapeform.reference import lockstep as twin
from shapeform.seeding import EVAL, stream_state
from shapeform.task import NEIGHBOURS, Task, make_task
from shapeform.world import load_shape, load_world

SQUARE4 = Path(__file__).resolve().parent.parent / "docs" / "square4-policy.npz"
PROPERTY = settings(max_examples=examples(20), deadline=None)
WAIT = 4


def task_of(shape: str, world: str) -> Task:
    return make_task(load_world(world), load_shape(shape))


def test_a_callable_sampling_a_trained_table_gives_steps_to_goals_numbers():
    policy = load_policy(SQUARE4)
    task = task_of("square4", "7x7")
    for greedy in (False, True):
        expected = steps_to_goal(task, policy, 600, seed=5, greedy=greedy)
        got = evaluate_policy(task, table_act(policy, 4, greedy), 600, seed=5, uniforms=True)
        assert got.as_dict() | {"seconds": 0} == expected.as_dict() | {"seconds": 0}


def test_the_uniform_policy_and_a_cap_give_steps_to_goals_numbers_with_censoring():
    task = task_of("square4", "5x5")
    expected = steps_to_goal(task, None, 2 * EVAL_BLOCK + 7, seed=2, max_steps=30)
    got = evaluate_policy(task, table_act(None, 4), 2 * EVAL_BLOCK + 7, seed=2,
                          max_steps=30, uniforms=True)
    assert expected.censored > 0
    assert got.as_dict() | {"seconds": 0} == expected.as_dict() | {"seconds": 0}


def test_a_deterministic_policy_without_the_draws_starts_where_the_table_starts():
    """A deterministic policy as a plain ``act(observations)`` gives the numbers of the
    same choice as a greedy table (one-hot rows: any draw picks the same action)."""
    best = load_policy(SQUARE4).theta.argmax(axis=-1)  # one shared table
    theta = np.eye(5)[best]
    greedy = Policy(theta=theta, kind="q", agents=4)

    def act(codes):
        return best[0, codes]

    task = task_of("square4", "7x7")
    expected = steps_to_goal(task, greedy, 300, seed=9, max_steps=500, greedy=True)
    got = evaluate_policy(task, act, 300, seed=9, max_steps=500)
    assert got.as_dict() | {"seconds": 0} == expected.as_dict() | {"seconds": 0}


def test_every_observation_form_is_the_table_of_the_codes():
    task = task_of("line2", "5x5")
    inner = table_act(None, 2)
    seen = {}

    def of(form, decode):
        def act(obs, u):
            seen.setdefault(form, obs[:3].copy())
            return inner(decode(obs), u)
        return act

    ring = np.array(NEIGHBOURS) + 1
    powers = 3 ** np.arange(8)
    codes = evaluate_policy(task, of("code", lambda o: o), 300, 1, uniforms=True)
    view = evaluate_policy(task, of("view", lambda o: o[:, ring[:, 0], ring[:, 1]] @ powers),
                           300, 1, observation="view", uniforms=True)
    onehot = evaluate_policy(task, of("onehot", lambda o: o.reshape(-1, 8, 3).argmax(-1)
                                      @ powers), 300, 1, observation="onehot", uniforms=True)
    assert codes.mean == view.mean == onehot.mean
    assert np.array_equal(seen["view"], VIEWS[seen["code"]])
    assert np.array_equal(seen["onehot"], ONEHOTS[seen["code"]])


def test_goal_starts_count_zero_steps_without_asking_the_policy():
    def act(obs):
        raise AssertionError("asked for actions")

    stats = evaluate_policy(task_of("line2", "2x1"), act, 20, seed=0)
    assert (stats.mean, stats.max, stats.episodes, stats.censored) == (0.0, 0, 20, 0)


def test_a_policy_that_waits_is_censored_at_the_cap_except_on_goal_starts():
    task = task_of("line2", "3x1")  # 2 of the 3 cell pairs are goals
    stats = evaluate_policy(task, lambda obs: np.full(obs.shape[0], WAIT), 300, 4,
                            max_steps=9)
    assert 50 < stats.censored < 150 and stats.max == 9
    assert stats.mean == pytest.approx(9 * stats.censored / 300)  # the others: 0 steps


@pytest.mark.parametrize("bad, message", [
    (lambda obs: np.full(obs.shape[0], 5), "is not one of 0..4"),
    (lambda obs: np.full(obs.shape[0], 1.5), "is not an integer"),
    (lambda obs: np.zeros(obs.shape[0] + 1, dtype=int), "actions for a batch of"),
])
def test_bad_actions_are_refused_in_one_line(bad, message):
    with pytest.raises(ShapeformError, match=message):
        evaluate_policy(task_of("line2", "5x5"), bad, 10, seed=0)


def hashed(codes: list[int], uniforms: list[float]) -> list[int]:
    """A policy of the observation and the draw (deterministic given both)."""
    return [(7 * c + int(5 * u)) % 5 for c, u in zip(codes, uniforms)]


def batched(codes: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    return (7 * codes + (5 * uniforms).astype(np.int64)) % 5


@PROPERTY
@given(task=st.one_of(tasks(max_side=5, max_agents=4), world_sets(max_side=5)),
       seed=st.integers(0, 2**32 - 1), episodes=st.integers(1, EVAL_BLOCK + 5),
       max_steps=st.integers(1, 30))
def test_the_lockstep_kernel_equals_its_twin(task, seed, episodes, max_steps):
    stats = evaluate_policy(task, batched, episodes, seed, max_steps, uniforms=True)
    raw = []
    for b in range((episodes + EVAL_BLOCK - 1) // EVAL_BLOCK):
        k = min(EVAL_BLOCK, episodes - b * EVAL_BLOCK)
        raw += twin.block_steps(task, hashed, k, max_steps, int(stream_state(seed, EVAL, b)[0]))
    steps = [-1 - r if r < 0 else r for r in raw]
    assert stats.episodes == len(raw) and stats.censored == sum(r < 0 for r in raw)
    assert stats.mean == pytest.approx(np.mean(steps)) and stats.max == max(steps)
