"""The PettingZoo environment, through its public API, against the contract
(``../shared/spec/SEMANTICS.md``) and computations independent of the environment's own:
goal sets enumerated by ``world.placements``, the numba kernels driven with the same
actions, and hand-worked scenarios."""

from __future__ import annotations

import warnings

import numpy as np
import pettingzoo
import pytest
from conftest import tasks
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.test import parallel_api_test

from shapeform import kernels
from shapeform.env import ENV_ID, ShapeFormationEnv, register_env
from shapeform.errors import ShapeformError
from shapeform.task import MOVES, Task
from shapeform.world import parse_shape, placements

PROPERTY = settings(max_examples=100, deadline=None)
WAIT = 4


def env_of(task: Task, max_cycles: int = 1000) -> ShapeFormationEnv:
    return ShapeFormationEnv(shape=task.shape, world=task.world, max_cycles=max_cycles,
                             symmetric=task.symmetric)


def goal_sets(task: Task) -> set[frozenset]:
    return {frozenset(p) for p in placements(task.world, task.shape, task.symmetric)}


def cells_of(env: ShapeFormationEnv) -> list[tuple[int, int]]:
    return [(int(r), int(c)) for r, c in env.state()]


def joint(env: ShapeFormationEnv, actions: list[int]) -> dict[str, int]:
    return {a: actions[i] for i, a in enumerate(env.possible_agents)}


def start_with(env: ShapeFormationEnv, cells: list[tuple[int, int]]) -> dict[str, int]:
    """Reset with the first seed whose random start puts the agents on ``cells``."""
    for seed in range(10_000):
        obs, _ = env.reset(seed=seed)
        if cells_of(env) == cells:
            return obs
    raise AssertionError(f"no seed starts at {cells}")


# --- PettingZoo ------------------------------------------------------------------------

@pytest.mark.parametrize("shape, world", [("line2", "5x5"), ("square4", "corner-block:br")])
def test_passes_pettingzoos_parallel_api_test(shape, world):
    parallel_api_test(ShapeFormationEnv(shape=shape, world=world), num_cycles=500)


def test_is_registered_with_pettingzoo_as_the_readme_shows():
    import shapeform.env  # noqa: F401

    env = pettingzoo.make("parallel", ENV_ID, shape="square4", world="7x7")
    observations, infos = env.reset(seed=0)
    assert env.possible_agents == [f"agent_{i}" for i in range(4)]
    assert set(observations) == set(infos) == set(env.possible_agents)
    assert env.max_cycles == 1000
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a second registration would warn of an override
        register_env()


# --- construction ----------------------------------------------------------------------

@pytest.mark.parametrize("kwargs", [
    {"shape": "ring8", "world": "2x2"},             # more agents than free cells
    {"shape": "line4", "world": "3x3"},             # fits nowhere
    {"shape": "no-such-shape"},
    {"world": "0x3"},
    {"render_mode": "human"},
    {"max_cycles": 0},
    {"max_cycles": 2.5},
])
def test_bad_arguments_raise_shapeform_error_which_is_a_value_error(kwargs):
    with pytest.raises(ShapeformError) as info:
        ShapeFormationEnv(**kwargs)
    assert isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)


def test_an_action_outside_the_space_is_refused_and_a_missing_one_waits():
    env = ShapeFormationEnv(shape="line2", world="5x5")
    env.reset(seed=3)
    with pytest.raises(ShapeformError):
        env.step({"agent_0": 5, "agent_1": 0})
    before = cells_of(env)
    env.step({})
    assert cells_of(env) == before


# --- the contract, by property ---------------------------------------------------------

@PROPERTY
@given(task=tasks(max_side=4, max_agents=3), seed=st.integers(0, 2**32 - 1),
       actions=st.lists(st.lists(st.integers(0, 4), min_size=3, max_size=3), min_size=1,
                        max_size=40))
def test_every_step_follows_the_contract(task, seed, actions):
    """Agents stay apart on free cells and move at most one cell, in their action's
    direction; reward and termination follow the goal set of ``placements``."""
    goals = goal_sets(task)
    env = env_of(task)
    env.reset(seed=seed)
    for step_actions in actions:
        if not env.agents:
            break
        before = cells_of(env)
        chosen = step_actions[: task.n_agents]
        _, rewards, terms, truncs, _ = env.step(joint(env, chosen))
        after = cells_of(env)
        assert len(set(after)) == task.n_agents, "agents overlap"
        assert all(task.world.is_free(*c) for c in after), "agent on a blocked cell"
        for u, (r0, c0), cell in zip(chosen, before, after):
            assert cell in ((r0, c0), (r0 + MOVES[u][0], c0 + MOVES[u][1]))
        start_goal, goal = frozenset(before) in goals, frozenset(after) in goals
        assert set(rewards.values()) == {1.0 if goal and not start_goal else 0.0}
        assert set(terms.values()) == {start_goal or goal}
        assert not any(truncs.values())
        assert (env.agents == []) == (start_goal or goal)


@PROPERTY
@given(task=tasks(max_side=4, max_agents=4), seed=st.integers(0, 2**32 - 1))
def test_starts_are_distinct_free_cells_and_the_goal_test_is_the_placements(task, seed):
    """A start is ``n`` distinct free cells; one step of waiting ends the episode, without
    reward, exactly when the start is a goal."""
    env = env_of(task)
    env.reset(seed=seed)
    start = cells_of(env)
    assert len(set(start)) == task.n_agents
    assert all(task.world.is_free(*c) for c in start)
    _, rewards, terms, _, _ = env.step(joint(env, [WAIT] * task.n_agents))
    assert cells_of(env) == start
    assert set(terms.values()) == {frozenset(start) in goal_sets(task)}
    assert set(rewards.values()) == {0.0}


@PROPERTY
@given(task=tasks(), seed=st.integers(0, 2**32 - 1),
       actions=st.lists(st.lists(st.integers(0, 4), min_size=6, max_size=6), min_size=1,
                        max_size=30))
def test_trajectory_equals_the_kernels_for_the_same_actions(task, seed, actions):
    """The kernels, started where the environment starts and given the same actions, see
    the same observations, reach the same cells and the same goals."""
    env = env_of(task)
    obs, _ = env.reset(seed=seed)
    pos = np.array([task.to_flat(c) for c in cells_of(env)], dtype=np.int64)
    grid = task.grid0.copy()
    grid[pos] = 1
    goal_args = (task.goal_offsets, task.goal_info, task.padded_width, task.world.width,
                 task.world.height)
    for step_actions in actions:
        if not env.agents:
            break
        assert [obs[a] for a in env.possible_agents] == [
            kernels.observe(grid, p, task.nbr) for p in pos]
        start_goal = kernels.is_goal(grid, pos, *goal_args)
        chosen = np.array(step_actions[: task.n_agents], dtype=np.int64)
        obs, rewards, terms, _, _ = env.step(joint(env, chosen.tolist()))
        kernels.apply_actions(grid, pos, chosen, task.moves)
        assert cells_of(env) == [task.to_cell(p) for p in pos]
        goal = kernels.is_goal(grid, pos, *goal_args)
        assert set(terms.values()) == {start_goal or goal}
        assert set(rewards.values()) == {float(goal and not start_goal)}


# --- worked examples -------------------------------------------------------------------

def test_agents_move_one_at_a_time_in_agent_order():
    """SEMANTICS.md step 2, in a 4x1 corridor with the goal ``o.o``: an agent may follow
    into a cell just vacated, and be blocked by one that has not yet moved."""
    env = ShapeFormationEnv(shape=parse_shape("o.o"), world="4x1")
    start_with(env, [(0, 1), (0, 0)])
    _, rewards, terms, _, _ = env.step(joint(env, [1, 1]))
    assert cells_of(env) == [(0, 2), (0, 1)]            # both moved
    assert set(rewards.values()) == {0.0} and not any(terms.values())
    start_with(env, [(0, 0), (0, 1)])
    _, rewards, terms, _, _ = env.step(joint(env, [1, 1]))
    assert cells_of(env) == [(0, 0), (0, 2)]            # agent 0 blocked, agent 1 moved
    assert set(rewards.values()) == {1.0} and all(terms.values()) and env.agents == []


def test_observations_code_the_eight_neighbours():
    env = ShapeFormationEnv(shape=parse_shape("o.o"), world="4x1")
    obs = start_with(env, [(0, 1), (0, 0)])
    # agent 0 at (0, 1): row above and below blocked (2), E empty (0), W an agent (1)
    # order NW, N, NE, E, SE, S, SW, W
    assert obs["agent_0"] == sum(c * 3**k for k, c in enumerate([2, 2, 2, 0, 2, 2, 2, 1]))
    assert obs["agent_1"] == sum(c * 3**k for k, c in enumerate([2, 2, 2, 1, 2, 2, 2, 2]))


def test_symmetric_accepts_a_rotated_shape():
    env = ShapeFormationEnv(shape="line2", world="1x3", symmetric=True)
    start_with(env, [(0, 0), (2, 0)])
    _, rewards, _, _, _ = env.step(joint(env, [WAIT, 0]))
    assert cells_of(env) == [(0, 0), (1, 0)] and set(rewards.values()) == {1.0}
    with pytest.raises(ShapeformError):
        ShapeFormationEnv(shape="line2", world="1x3")


def test_random_starts_are_uniform_over_ordered_placements():
    env = ShapeFormationEnv(shape="line2", world="3x1")
    counts: dict[tuple, int] = {}
    for seed in range(3000):
        env.reset(seed=seed)
        key = tuple(cells_of(env))
        counts[key] = counts.get(key, 0) + 1
    assert len(counts) == 6 and all(abs(v - 500) < 100 for v in counts.values())


def test_truncates_at_max_cycles():
    env = ShapeFormationEnv(shape="ring8", world="5x5", max_cycles=3)
    env.reset(seed=0)
    goals = {frozenset(p) for p in placements(env.world, env.shape)}
    assert frozenset(cells_of(env)) not in goals
    for _ in range(3):
        _, rewards, terms, truncs, _ = env.step(joint(env, [WAIT] * 8))
    assert all(truncs.values()) and not any(terms.values()) and env.agents == []
    assert set(rewards.values()) == {0.0}
    assert env.step(joint(env, [WAIT] * 8)) == ({}, {}, {}, {}, {})


# --- seeding and rendering -------------------------------------------------------------

def play(env: ShapeFormationEnv, seed: int) -> list:
    """A whole episode with actions drawn from a generator seeded alike: its record."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    record = [(dict(obs), env.state().tolist())]
    while env.agents:
        actions = {a: int(rng.integers(5)) for a in env.agents}
        obs, rewards, terms, truncs, _ = env.step(actions)
        record.append((dict(obs), dict(rewards), dict(terms), dict(truncs),
                       env.state().tolist()))
    return record


def test_full_episodes_are_deterministic_for_a_seed():
    kwargs = {"shape": "line2", "world": "5x5", "max_cycles": 500}
    a = play(ShapeFormationEnv(**kwargs), 5)
    b = play(ShapeFormationEnv(**kwargs), 5)
    assert a == b and len(a) > 2
    assert a != play(ShapeFormationEnv(**kwargs), 6)
    env = ShapeFormationEnv(**kwargs)
    assert play(env, 5) == a  # the same env object, reseeded


def test_renders_text_and_images():
    env = ShapeFormationEnv(shape="square4", world="center-block", render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert len(text.splitlines()) == 7 and text.count("#") == 9
    cells = cells_of(env)
    for i, (r, c) in enumerate(cells):
        assert text.splitlines()[r][c] == str(i)
    env = ShapeFormationEnv(shape="square4", world="7x7", render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (7 * 16, 7 * 16, 3) and image.dtype == np.uint8
    assert ShapeFormationEnv().render() is None
