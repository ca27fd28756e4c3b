"""The PettingZoo environment, through its public API, against the contract
(``../shared/spec/SEMANTICS.md``) and computations independent of the environment's own:
goal sets enumerated by ``world.placements``, the contract's plain-Python ``observe``, the
simulator kernels driven with the same actions, and hand-worked scenarios; and PettingZoo's
own test suite."""

from __future__ import annotations

import math
import pickle
import types
import warnings

import gymnasium
import matplotlib.pyplot as plt
import numpy as np
import pettingzoo
import pytest
from conftest import examples, tasks
from hypothesis import given, settings
from hypothesis import strategies as st
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
)
from pettingzoo.utils import parallel_to_aec

from shapeform import kernels, reference
from shapeform.env import ENV_ID, VIEWS, ShapeFormationEnv, draw_image, register_env
from shapeform.env import env as aec_env
from shapeform.env.observation import ONEHOTS
from shapeform.errors import ShapeformError
from shapeform.kernels.vector import GOAL_REDRAWS
from shapeform.task import MOVES, NEIGHBOURS, Task
from shapeform.world import parse_shape, placements

PROPERTY = settings(max_examples=examples(100), deadline=None)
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

CASES = [("line2", "5x5", "code"), ("square4", "corner-block:br", "code"),
         ("square4", "7x7", "view")]


@pytest.mark.parametrize("shape, world, observation", CASES)
def test_passes_pettingzoos_parallel_api_test(shape, world, observation):
    parallel_api_test(ShapeFormationEnv(shape=shape, world=world, observation=observation),
                      num_cycles=500)


@pytest.mark.parametrize("shape, world, observation", CASES)
def test_passes_pettingzoos_aec_api_test_through_parallel_to_aec(shape, world, observation):
    api_test(parallel_to_aec(ShapeFormationEnv(shape=shape, world=world,
                                               observation=observation)), num_cycles=200)


@pytest.mark.parametrize("observation", ["code", "view"])
def test_passes_pettingzoos_seed_test(observation):
    parallel_seed_test(lambda: ShapeFormationEnv(shape="square4", world="7x7",
                                                 observation=observation))


@pytest.fixture
def headless():
    """matplotlib's Agg backend, as on a machine without a display."""
    backend = plt.get_backend()
    plt.switch_backend("Agg")
    yield
    plt.switch_backend(backend)


def test_passes_pettingzoos_render_test_in_every_mode_including_human(headless):
    def aec(render_mode=None):
        return parallel_to_aec(ShapeFormationEnv(shape="square4", world="7x7",
                                                 render_mode=render_mode))

    assert aec().metadata["render_modes"] == ["ansi", "rgb_array", "human"]
    render_test(aec)


def test_passes_pettingzoos_max_cycles_test():
    """ring8 in 5x5: a random start is a goal, or a goal is formed in 4 random steps, with
    a probability of about 1e-5, which would end the episode before max_cycles."""
    module = types.SimpleNamespace(
        parallel_env=lambda **kw: ShapeFormationEnv(shape="ring8", world="5x5", **kw),
        env=lambda **kw: aec_env(shape="ring8", world="5x5", **kw))
    max_cycles_test(module)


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
    {"render_mode": "pixels"},
    {"observation": "pixels"},
    {"max_cycles": 0},
    {"max_cycles": 2.5},
])
def test_bad_arguments_raise_shapeform_error_which_is_a_value_error(kwargs):
    with pytest.raises(ShapeformError) as info:
        ShapeFormationEnv(**kwargs)
    assert isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("seed", [-1, 2.5, "1", True])
def test_a_bad_seed_is_refused(seed):
    with pytest.raises(ShapeformError, match="seed"):
        ShapeFormationEnv().reset(seed=seed)


# --- actions ---------------------------------------------------------------------------

def snapshot(env: ShapeFormationEnv) -> tuple:
    return cells_of(env), list(env.agents), env.cycles


@pytest.mark.parametrize("actions, agent, value", [
    ({"agent_0": -1, "agent_1": 0}, "agent_0", "-1"),
    ({"agent_0": 0, "agent_1": 5}, "agent_1", "5"),
    ({"agent_0": 7, "agent_1": 0}, "agent_0", "7"),
    ({"agent_0": 2.5, "agent_1": 0}, "agent_0", "2.5"),
    ({"agent_0": 1, "agent_1": 2.0}, "agent_1", "2.0"),
    ({"agent_0": np.float64(1), "agent_1": 0}, "agent_0", "1.0"),
    ({"agent_0": "1", "agent_1": 0}, "agent_0", "'1'"),
    ({"agent_0": True, "agent_1": 0}, "agent_0", "True"),
    ({"agent_0": None, "agent_1": 0}, "agent_0", "None"),
    ({"agent_0": np.array([1]), "agent_1": 0}, "agent_0", "array([1])"),
    ({"agent_0": 1, "agent_1": 0, "agent_2": 3}, "agent_2", "3"),     # unknown agent
    ({"agent_0": 1, "bob": 4}, "bob", "4"),                           # unknown agent
    ({"agent_0": 1}, "agent_1", "no action"),                         # missing agent
    ({}, "agent_0", "no action"),                                     # all missing
])
def test_a_bad_action_is_refused_naming_agent_and_value_and_nothing_changes(actions, agent,
                                                                            value):
    env = ShapeFormationEnv(shape="line2", world="5x5")
    twin = ShapeFormationEnv(shape="line2", world="5x5")
    env.reset(seed=3)
    twin.reset(seed=3)
    env.step({"agent_0": 1, "agent_1": 2})
    twin.step({"agent_0": 1, "agent_1": 2})
    before = snapshot(env)
    with pytest.raises(ShapeformError) as info:
        env.step(actions)
    assert isinstance(info.value, ValueError)
    assert agent in str(info.value) and value in str(info.value)
    assert snapshot(env) == before
    # and the episode goes on exactly as one that was never given the bad actions
    assert play_on(env, 11) == play_on(twin, 11)


def play_on(env: ShapeFormationEnv, seed: int) -> list:
    rng = np.random.default_rng(seed)
    record = []
    for _ in range(30):
        if not env.agents:
            env.reset()
        out = env.step({a: int(rng.integers(5)) for a in env.agents})
        record.append((out, cells_of(env)))
    return record


@pytest.mark.parametrize("u", [np.int64(3), np.int32(3), np.uint8(3), np.array(3), 3])
def test_numpy_integers_are_actions(u):
    env = ShapeFormationEnv(shape="line2", world="5x5")
    twin = ShapeFormationEnv(shape="line2", world="5x5")
    env.reset(seed=1)
    twin.reset(seed=1)
    assert env.step({"agent_0": u, "agent_1": u}) == twin.step({"agent_0": 3, "agent_1": 3})


def test_after_the_episode_an_empty_step_returns_nothing_and_an_action_is_refused():
    env = ShapeFormationEnv(shape="ring8", world="5x5", max_cycles=1)
    env.reset(seed=0)
    env.step(joint(env, [WAIT] * 8))
    assert env.agents == []
    assert env.step({}) == ({}, {}, {}, {}, {})
    with pytest.raises(ShapeformError, match="agent_0"):
        env.step({"agent_0": 1})


# --- observations ----------------------------------------------------------------------

def view_of(env: ShapeFormationEnv, cell: tuple[int, int]) -> np.ndarray:
    """The 3x3 window around ``cell``, read off the world (independent of the code)."""
    cells = cells_of(env)
    window = np.zeros((3, 3), dtype=np.int8)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r, c = cell[0] + dr, cell[1] + dc
            window[dr + 1, dc + 1] = 2 if not env.world.is_free(r, c) else int((r, c) in cells)
    return window


def test_observations_are_np_int64_codes_in_the_space():
    env = ShapeFormationEnv(shape="square4", world="center-block")
    obs, _ = env.reset(seed=2)
    for _ in range(20):
        for agent, y in obs.items():
            assert type(y) is np.int64 and env.observation_space(agent).contains(y)
        obs, *_ = env.step({a: 1 for a in env.agents})


def test_view_observations_are_the_3x3_window_around_each_agent():
    env = ShapeFormationEnv(shape="square4", world="center-block", observation="view")
    codes = ShapeFormationEnv(shape="square4", world="center-block")
    obs, _ = env.reset(seed=4)
    code_obs, _ = codes.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(30):
        for i, agent in enumerate(env.possible_agents):
            view = obs[agent]
            assert view.dtype == np.int8 and view.shape == (3, 3)
            assert env.observation_space(agent).contains(view)
            assert np.array_equal(view, view_of(env, cells_of(env)[i]))
            ring = [view[1 + dr, 1 + dc] for dr, dc in NEIGHBOURS]
            assert sum(int(c) * 3**k for k, c in enumerate(ring)) == code_obs[agent]
        actions = {a: int(rng.integers(5)) for a in env.possible_agents}
        obs, *_ = env.step(actions)
        code_obs, *_ = codes.step(actions)
        if not env.agents:
            break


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
        obs, rewards, terms, truncs, _ = env.step(joint(env, chosen))
        after = cells_of(env)
        assert [obs[a] for a in env.possible_agents] == reference.observe(task.world, after)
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
    """A start is ``n`` distinct free cells, never a goal unless every start is one (a
    single agent, say); one step of waiting then ends the episode, without reward."""
    env = env_of(task)
    env.reset(seed=seed)
    start = cells_of(env)
    assert len(set(start)) == task.n_agents
    assert all(task.world.is_free(*c) for c in start)
    _, rewards, terms, _, _ = env.step(joint(env, [WAIT] * task.n_agents))
    assert cells_of(env) == start
    every = len(goal_sets(task)) == math.comb(task.world.n_free, task.n_agents)
    assert (frozenset(start) in goal_sets(task)) == every
    assert set(terms.values()) == {every}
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
    kernel_task = task.kernel()
    for step_actions in actions:
        if not env.agents:
            break
        assert [obs[a] for a in env.possible_agents] == [
            kernels.observe(grid, p, task.nbr) for p in pos]
        start_goal = kernels.goal_of(kernel_task, grid, pos)
        chosen = np.array(step_actions[: task.n_agents], dtype=np.int64)
        obs, rewards, terms, _, _ = env.step(joint(env, chosen.tolist()))
        kernels.apply_actions(grid, pos, chosen, task.moves)
        assert cells_of(env) == [task.to_cell(p) for p in pos]
        goal = kernels.goal_of(kernel_task, grid, pos)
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


def test_random_starts_are_uniform_over_the_ordered_placements_that_are_no_goal():
    """line2 in 2x2: 2 of the 6 cell pairs are goals, so a start is drawn again with
    probability 1/3 each time (0.5 goal starts per start, reported in the infos), and the
    starts are uniform over the 8 ordered placements of the other 4 pairs."""
    env = ShapeFormationEnv(shape="line2", world="2x2")
    goals = goal_sets(env.task)
    counts: dict[tuple, int] = {}
    redrawn = 0
    for seed in range(4000):
        _, infos = env.reset(seed=seed)
        redrawn += infos["agent_0"]["goal_starts"]
        assert {i["goal_starts"] for i in infos.values()} == {infos["agent_0"]["goal_starts"]}
        key = tuple(cells_of(env))
        assert frozenset(key) not in goals
        counts[key] = counts.get(key, 0) + 1
    assert len(counts) == 8 and all(abs(v - 500) < 100 for v in counts.values())
    assert abs(redrawn / 4000 - 0.5) < 0.05


def test_a_task_whose_every_start_is_a_goal_still_starts_and_ends_after_one_step():
    """One agent: every start is a goal; after ``GOAL_REDRAWS`` draws the start is kept,
    and the episode ends after one step without reward."""
    env = ShapeFormationEnv(shape=parse_shape("o"), world="3x3")
    _, infos = env.reset(seed=0)
    assert infos["agent_0"]["goal_starts"] == GOAL_REDRAWS
    _, rewards, terms, truncs, _ = env.step({"agent_0": WAIT})
    assert rewards == {"agent_0": 0.0} and terms == {"agent_0": True} and env.agents == []
    assert truncs == {"agent_0": False}


def test_truncates_at_max_cycles():
    env = ShapeFormationEnv(shape="ring8", world="5x5", max_cycles=3)
    env.reset(seed=0)
    goals = {frozenset(p) for p in placements(env.world, env.shape)}
    assert frozenset(cells_of(env)) not in goals
    for _ in range(3):
        _, rewards, terms, truncs, _ = env.step(joint(env, [WAIT] * 8))
    assert all(truncs.values()) and not any(terms.values()) and env.agents == []
    assert set(rewards.values()) == {0.0}
    assert env.step({}) == ({}, {}, {}, {}, {})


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


def test_human_rendering_draws_the_image_in_a_matplotlib_figure_headless(headless):
    env = ShapeFormationEnv(shape="square4", world="7x7", render_mode="human")
    assert env.metadata["render_fps"] > 0
    env.reset(seed=0)
    figures = set(plt.get_fignums())
    assert env.render() is None
    env.step({a: 1 for a in env.agents})
    assert env.render() is None
    (new,) = set(plt.get_fignums()) - figures
    shown = plt.figure(new).axes[0].images[0].get_array()
    assert np.array_equal(shown, draw_image(env.world, cells_of(env), formed=env.is_goal()))
    env.close()
    assert new not in plt.get_fignums()


def test_supersuit_turns_it_into_a_vector_env_if_installed():
    """SuperSuit is not a dependency; where it is installed, its PettingZoo-to-vector
    wrappers take the environment as it is."""
    ss = pytest.importorskip("supersuit")
    envs = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(
        ShapeFormationEnv(shape="square4", world="7x7")), 2, num_cpus=0,
        base_class="gymnasium")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (8,) and obs.dtype == np.int64
    obs, rewards, *_ = envs.step(np.full(8, WAIT))
    assert obs.shape == rewards.shape == (8,)


def test_the_view_table_decodes_every_code():
    for code in range(0, 3**8, 7):
        ring = [int(VIEWS[code][1 + dr, 1 + dc]) for dr, dc in NEIGHBOURS]
        assert ring == reference.decode(code) and VIEWS[code][1, 1] == 1


# --- what deep-RL libraries need (issue 25) ------------------------------------------------

def test_onehot_observations_are_flat_boxes_of_the_codes():
    env = ShapeFormationEnv(shape="square4", world="7x7", observation="onehot")
    codes = ShapeFormationEnv(shape="square4", world="7x7")
    obs, _ = env.reset(seed=4)
    code_obs, _ = codes.reset(seed=4)
    space = env.observation_space("agent_0")
    assert isinstance(space, gymnasium.spaces.Box) and space.shape == (24,)
    for a in env.possible_agents:
        assert obs[a].dtype == np.float32 and space.contains(obs[a])
        assert np.array_equal(obs[a], ONEHOTS[code_obs[a]])
        assert obs[a].reshape(8, 3).sum(axis=1).tolist() == [1.0] * 8


def test_onehot_passes_pettingzoos_parallel_api_test():
    parallel_api_test(ShapeFormationEnv(shape="line2", world="5x5", observation="onehot"),
                      num_cycles=200)


def test_the_constructors_seed_serves_resets_without_a_seed():
    """SuperSuit never passes a seed to ``reset``: the constructor's does, and the episodes
    after it go on with the stream, as after ``reset(seed=...)``."""
    seeded = ShapeFormationEnv(shape="square4", world="7x7", seed=8)
    plain = ShapeFormationEnv(shape="square4", world="7x7")
    assert seeded.reset()[0] == plain.reset(seed=8)[0]
    for _ in range(3):
        seeded.step({a: WAIT for a in seeded.agents})
        plain.step({a: WAIT for a in plain.agents})
    assert seeded.reset()[0] == plain.reset()[0]
    with pytest.raises(ShapeformError, match="seed"):
        ShapeFormationEnv(seed=-1)


def test_copies_taken_before_the_first_reset_have_streams_of_their_own():
    """SuperSuit's ``concat_vec_envs_v1`` copies the environment by pickling it: the copies
    must differ from each other and be the same for the same seed."""
    def copies(seed):
        env = ShapeFormationEnv(shape="line2", world="5x5", seed=seed)
        return [pickle.loads(pickle.dumps(env)) for _ in range(4)]

    starts = [tuple(c.reset()[0].values()) + tuple(map(tuple, c.state())) for c in copies(0)]
    again = [tuple(c.reset()[0].values()) + tuple(map(tuple, c.state())) for c in copies(0)]
    assert starts == again and len(set(starts)) == 4
    env = copies(1)[0]
    env.reset()
    env.step({a: WAIT for a in env.agents})
    copy = pickle.loads(pickle.dumps(env))  # after a reset: the same stream goes on
    assert copy.reset()[0] == env.reset()[0]


def test_truncation_is_flagged_in_the_infos_as_stable_baselines_reads_it():
    env = ShapeFormationEnv(shape="ring8", world="5x5", max_cycles=2)
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: WAIT for a in env.agents})
    assert infos == {a: {} for a in env.possible_agents}
    _, _, _, truncs, infos = env.step({a: WAIT for a in env.agents})
    assert all(truncs.values())
    assert infos == {a: {"TimeLimit.truncated": True} for a in env.possible_agents}
    env = ShapeFormationEnv(shape=parse_shape("o.o"), world="4x1")
    start_with(env, [(0, 0), (0, 1)])
    *_, infos = env.step(joint(env, [1, 1]))
    assert infos == {a: {"TimeLimit.truncated": False} for a in env.possible_agents}


def test_render_mode_is_defined_in_the_metadata_and_as_an_attribute():
    env = ShapeFormationEnv()
    assert env.render_mode is None and "ansi" in env.metadata["render_modes"]
    assert ShapeFormationEnv(render_mode="ansi").render_mode == "ansi"
