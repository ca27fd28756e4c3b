"""The vector environments, through their public API: each instance is, bit for bit, a
``ShapeFormationEnv`` seeded ``seed + i``; the kernel equals its plain-Python twin
(``reference.vector``) on seeded runs; bad actions are refused and change nothing; the
Gymnasium face flattens the agents of all instances."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from conftest import tasks
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from shapeform.env import VIEWS, ShapeFormationEnv
from shapeform.env.observation import ONEHOTS
from shapeform.errors import ShapeformError
from shapeform.reference import is_goal, observe
from shapeform.reference import vector as twin
from shapeform.seeding import stream_state
from shapeform.task import Task, make_task
from shapeform.vector import SharedPolicyVectorEnv, VectorEnv
from shapeform.world import load_world, parse_shape, placements


def single_run(shape, world, seed: int, actions: np.ndarray, max_cycles: int,
               observation: str = "code", symmetric: bool = False) -> list:
    """A ``ShapeFormationEnv`` reset with ``seed``, given ``actions[t]`` at step ``t`` and
    reset without a seed whenever its episode ends: per step, the observations after it
    (the new start's if it ended), reward, terminated, truncated, the final observations
    (``None`` if it went on) and the cells."""
    env = ShapeFormationEnv(shape=shape, world=world, max_cycles=max_cycles,
                            observation=observation, symmetric=symmetric)
    obs, _ = env.reset(seed=seed)
    record = [(np.array(list(obs.values())), env.state().copy())]
    for row in actions:
        obs, rewards, terms, truncs, _ = env.step(dict(zip(env.possible_agents,
                                                           row.tolist())))
        final = None
        if not env.agents:
            final = np.array(list(obs.values()))
            obs, _ = env.reset()
        record.append((np.array(list(obs.values())), rewards["agent_0"], terms["agent_0"],
                       truncs["agent_0"], final, env.state().copy()))
    return record


def vector_run(envs: VectorEnv, actions: np.ndarray, seed: int | None = None) -> list[list]:
    """The same records, instance by instance, from a vector environment."""
    obs, infos = envs.reset(seed=seed)
    assert infos == {}
    records = [[(obs[g], envs.state()[g])] for g in range(envs.num_envs)]
    for step_actions in actions:
        obs, rewards, terms, truncs, infos = envs.step(step_actions)
        assert rewards.dtype == np.float64 and terms.dtype == truncs.dtype == np.bool_
        ended = terms | truncs
        if infos:
            assert np.array_equal(infos["_final_obs"], ended)
            assert np.array_equal(infos["_final_info"], ended)
        else:
            assert not ended.any()
        for g in range(envs.num_envs):
            final = infos["final_obs"][g] if ended[g] else None
            records[g].append((obs[g], rewards[g], terms[g], truncs[g], final,
                               envs.state()[g]))
    return records


def same(a: list, b: list) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if isinstance(x, (tuple, list)):
            if not same(x, y):
                return False
        elif x is None or y is None:
            if not (x is None and y is None):
                return False
        elif not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True


@pytest.mark.parametrize("shape, world, observation, max_cycles", [
    ("line2", "5x5", "code", 12),
    ("square4", "3x3", "view", 7),
    ("line2", "center-block", "code", 1000),
])
def test_each_instance_is_the_single_env_seeded_seed_plus_i_bit_for_bit(shape, world,
                                                                     observation, max_cycles):
    instances, steps, seed = 5, 300, 40
    rng = np.random.default_rng(7)
    envs = VectorEnv(shape, world, instances, seed=seed, observation=observation,
                     max_cycles=max_cycles)
    actions = rng.integers(0, 5, size=(steps, instances, envs.n_agents))
    records = vector_run(envs, actions)
    for g in range(instances):
        assert same(records[g], single_run(shape, world, seed + g, actions[:, g], max_cycles,
                                           observation))
    rewards = sum(r[1] for rec in records for r in rec[1:])
    ends = sum(bool(r[2] or r[3]) for rec in records for r in rec[1:])
    assert ends > instances and (rewards > 0 or shape == "square4")  # episodes did end


def twin_run(task: Task, seed: int, instances: int, actions: np.ndarray,
             max_cycles: int) -> tuple[list[list], list[twin.Instance]]:
    """The plain-Python twin, driven as ``vector_run`` drives the kernel: its records and
    its instances."""
    states = [int(stream_state(seed + g)[0]) for g in range(instances)]
    instance_list = [twin.seeded_instance(task.world, s) for s in states]
    records = [[(twin.start(task.world, task.shape, task.symmetric, grp), list(grp.cells))]
               for grp in instance_list]
    for step_actions in actions:
        steps = twin.step_instances(task.world, task.shape, task.symmetric, max_cycles,
                                 instance_list, step_actions.tolist())
        for g, (s, grp) in enumerate(zip(steps, instance_list)):
            records[g].append((s.obs, s.reward, s.terminated, s.truncated, s.final_obs,
                               list(grp.cells)))
    return records, instance_list


@settings(max_examples=25, deadline=None)
@given(task=tasks(max_side=4, max_agents=3), seed=st.integers(0, 2**31),
       max_cycles=st.integers(1, 6), data=st.data())
def test_the_kernel_equals_its_plain_python_twin(task, seed, max_cycles, data):
    """(A task whose every start is a goal draws ``GOAL_REDRAWS`` starts each time, which the
    twin takes 0.1 s for: the next test.)"""
    assume(not every_start_is_a_goal(task))
    instances, steps = 3, 25
    actions = np.array(data.draw(st.lists(st.integers(0, 4), min_size=steps * instances *
                                          task.n_agents, max_size=steps * instances *
                                          task.n_agents))).reshape(steps, instances, -1)
    envs = VectorEnv(task.shape, task.world, instances, max_cycles=max_cycles,
                     symmetric=task.symmetric)
    fast = vector_run(envs, actions, seed=seed)
    slow, twins = twin_run(task, seed, instances, actions, max_cycles)
    assert envs.goal_starts.tolist() == [grp.goal_starts for grp in twins]
    for g in range(instances):
        for k, (a, b) in enumerate(zip(fast[g], slow[g])):
            cells = [tuple(c) for c in a[-1].tolist()]
            assert cells == b[-1], (g, k)
            assert same(a[:-1], b[:-1]), (g, k)


def every_start_is_a_goal(task: Task) -> bool:
    goals = {frozenset(p) for p in placements(task.world, task.shape, task.symmetric)}
    return len(goals) == math.comb(task.world.n_free, task.n_agents)


def test_the_kernel_equals_its_twin_where_every_start_is_a_goal():
    task = make_task(load_world("3x2"), parse_shape("o"), symmetric=True)
    assert every_start_is_a_goal(task)
    envs = VectorEnv(task.shape, task.world, 2, max_cycles=1)
    actions = np.zeros((3, 2, 1), dtype=np.int64)
    fast = vector_run(envs, actions, seed=5)
    slow, twins = twin_run(task, 5, 2, actions, 1)
    assert envs.goal_starts.tolist() == [grp.goal_starts for grp in twins] == [4000] * 2
    for g in range(2):
        assert same([r[:-1] for r in fast[g]], [r[:-1] for r in slow[g]])
        assert all(r[2] and r[1] == 0.0 for r in fast[g][1:])  # ends after a step, unrewarded


def test_autoreset_is_same_step_with_the_final_observation_in_infos():
    """All wait for one step with ``max_cycles=1``: no start is a goal (goal starts are drawn
    again and counted), so every instance is truncated; each restarts at once, its new
    start's observations returned, its last ones (its start's) in ``infos``."""
    envs = VectorEnv("line2", "5x5", 64, seed=0, max_cycles=1)
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    world, shape = envs.task.world, envs.task.shape
    start, _ = envs.reset()
    formed = np.array([is_goal(world, shape, [tuple(c) for c in cells.tolist()])
                       for cells in envs.state()])
    assert not formed.any() and 0 < envs.goal_starts.sum() < 64  # about 1 start in 15
    obs, rewards, terms, truncs, infos = envs.step(np.full((64, 2), 4))
    assert not terms.any() and truncs.all()
    assert np.array_equal(rewards, np.zeros(64))
    assert np.array_equal(np.stack(infos["final_obs"]), start)
    assert infos["final_info"] == {} and infos["_final_info"].all()
    for g, cells in enumerate(envs.state()):
        assert obs[g].tolist() == observe(world, [tuple(c) for c in cells.tolist()])
    assert not np.array_equal(obs, start)
    counted = envs.goal_starts
    envs.reset(seed=0)
    assert envs.goal_starts.sum() < counted.sum()  # a seeded reset counts afresh


def test_seeding_reproduces_and_reset_without_a_seed_goes_on():
    a = VectorEnv("square4", "7x7", 8, seed=3)
    b = VectorEnv("square4", "7x7", 8)
    first, _ = a.reset()
    assert np.array_equal(b.reset(seed=3)[0], first)
    assert not np.array_equal(a.reset()[0], first)            # the streams went on
    assert np.array_equal(a.reset(seed=3)[0], first)
    assert len({tuple(row) for row in first.tolist()}) > 1    # instances differ
    assert not np.array_equal(VectorEnv("square4", "7x7", 8).reset()[0],
                              VectorEnv("square4", "7x7", 8).reset()[0])


@pytest.mark.parametrize("actions, where", [
    (np.array([[0, 1], [2, 5], [0, 0]]), "instance 1, agent_1: action 5"),
    (np.array([[0, 1], [2, 3], [-1, 0]]), "instance 2, agent_0: action -1"),
    (np.array([[0, 1], [2, 3], [0, 7]]), "instance 2, agent_1: action 7"),
    (np.array([[0, 1], [2.5, 3], [0, 0]]), "instance 1, agent_0: action 2.5"),
    (np.array([[0, 1], [2, 3], [0, 0]], dtype=float), "action 0.0"),
    (np.array([[0, 1], [True, 3], [0, 0]], dtype=object), "instance 1, agent_0: action True"),
    (np.array([[0, 1], [2, 3]]), "shape (2, 2)"),             # an instance missing
    (np.array([[0, 1, 4], [2, 3, 4], [0, 0, 4]]), "shape (3, 3)"),  # an unknown agent
    (np.array([0, 1, 2, 3, 0, 0]), "shape (6,)"),
])
def test_bad_actions_are_refused_naming_instance_agent_and_value_and_nothing_changes(actions,
                                                                                 where):
    envs = VectorEnv("line2", "5x5", 3, seed=1)
    untouched = VectorEnv("line2", "5x5", 3, seed=1)
    envs.reset()
    untouched.reset()
    before = envs.state().copy()
    with pytest.raises(ShapeformError) as info:
        envs.step(actions)
    assert isinstance(info.value, ValueError) and where in str(info.value)
    assert np.array_equal(envs.state(), before)
    good = np.random.default_rng(0).integers(0, 5, size=(20, 3, 2))
    assert same(vector_run_from(envs, good), vector_run_from(untouched, good))


def vector_run_from(envs: VectorEnv, actions: np.ndarray) -> list:
    return [envs.step(a)[:4] for a in actions]


def test_any_integer_dtype_is_taken():
    a, b = VectorEnv("line2", "5x5", 4, seed=2), VectorEnv("line2", "5x5", 4, seed=2)
    a.reset()
    b.reset()
    actions = np.random.default_rng(1).integers(0, 5, size=(4, 2))
    assert same(list(a.step(actions.astype(np.uint8))[:4]), list(b.step(actions)[:4]))


def test_view_observations_are_the_views_of_the_codes():
    codes = VectorEnv("square4", "7x7", 16, seed=5)
    views = VectorEnv("square4", "7x7", 16, seed=5, observation="view")
    c, _ = codes.reset()
    v, _ = views.reset()
    assert v.shape == (16, 4, 3, 3) and v.dtype == np.int8
    assert np.array_equal(v, VIEWS[c]) and views.observation_space.contains(v)
    assert codes.observation_space.contains(c) and c.dtype == np.int64
    onehots = VectorEnv("square4", "7x7", 16, seed=5, observation="onehot")
    o, _ = onehots.reset()
    assert o.shape == (16, 4, 24) and o.dtype == np.float32
    assert np.array_equal(o, ONEHOTS[c]) and onehots.observation_space.contains(o)
    c, *_ = codes.step(np.full((16, 4), 1))
    o, *_ = onehots.step(np.full((16, 4), 1))
    assert np.array_equal(o, ONEHOTS[c])


def test_the_gymnasium_face_defines_render_mode_and_takes_onehot_observations():
    envs = SharedPolicyVectorEnv("line2", "5x5", instances=3, seed=0, observation="onehot")
    assert envs.render_mode is None and envs.metadata["render_modes"] == []
    assert envs.single_observation_space == gymnasium.spaces.Box(0, 1, (24,), np.float32)
    obs, _ = envs.reset()
    assert obs.shape == (6, 24) and envs.observation_space.contains(obs)


@pytest.mark.parametrize("kwargs", [{"num_envs": 0}, {"num_envs": 2.0}, {"seed": -3},
                                    {"observation": "rgb"}, {"max_cycles": 0},
                                    {"shape": "ring8", "world": "2x2"}])
def test_bad_arguments_are_refused(kwargs):
    with pytest.raises(ShapeformError):
        VectorEnv(**{"shape": "line2", "world": "5x5", **kwargs})


def test_step_before_reset_is_refused():
    with pytest.raises(ShapeformError, match="reset"):
        VectorEnv("line2", "5x5", 2).step(np.zeros((2, 2), dtype=np.int64))


def test_the_gymnasium_face_flattens_the_agents_of_all_groups():
    flat = SharedPolicyVectorEnv("square4", "7x7", instances=6, seed=9, max_cycles=3)
    nested = VectorEnv("square4", "7x7", 6, seed=9, max_cycles=3)
    assert isinstance(flat, gymnasium.vector.VectorEnv) and flat.num_envs == 24
    assert flat.single_action_space == gymnasium.spaces.Discrete(5)
    assert flat.single_observation_space == gymnasium.spaces.Discrete(3**8)
    assert flat.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    obs, _ = flat.reset()
    assert obs.shape == (24,) and flat.observation_space.contains(obs)
    assert np.array_equal(obs, nested.reset()[0].ravel())
    flat.action_space.seed(0)
    for _ in range(3):
        actions = flat.action_space.sample()
        obs, rewards, terms, truncs, infos = flat.step(actions)
        g_obs, g_rewards, g_terms, g_truncs, g_infos = nested.step(actions.reshape(6, 4))
        assert np.array_equal(obs, g_obs.ravel())
        assert np.array_equal(rewards, np.repeat(g_rewards, 4))
        assert np.array_equal(terms, np.repeat(g_terms, 4))
        assert np.array_equal(truncs, np.repeat(g_truncs, 4))
    assert truncs.all()  # max_cycles 3
    for k in range(24):
        assert infos["final_obs"][k] == g_infos["final_obs"][k // 4][k % 4]
    with pytest.raises(ShapeformError, match="agent_1: action 9"):
        flat.step(np.array([0, 9] + [0] * 22))
    flat.close()


def test_the_training_example_runs():
    example = Path(__file__).resolve().parent.parent / "examples" / "tabular_vector.py"
    done = subprocess.run([sys.executable, str(example), "--instances", "8", "--steps", "20"],
                          check=False, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "after training, epsilon 0.0" in done.stdout


def test_the_gymnasium_face_still_takes_version_0_2s_groups_keyword():
    with pytest.warns(DeprecationWarning, match="instances"):
        old = SharedPolicyVectorEnv("line2", "5x5", groups=3, seed=1)
    assert old.num_envs == 6
    assert np.array_equal(old.reset()[0],
                          SharedPolicyVectorEnv("line2", "5x5", instances=3, seed=1).reset()[0])
