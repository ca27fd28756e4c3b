"""The simulator: kernels against their plain-Python twins, and the contract's invariants
held by property tests over many random worlds, shapes and group sizes."""

from __future__ import annotations

import numpy as np
from conftest import examples, random_cum, tasks, world_sets
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform import kernels, reference
from shapeform.policy import UNIFORM_CUM
from shapeform.reference import SplitMix64
from shapeform.task import MOVES, make_task
from shapeform.world import load_shape, load_world

PROPERTY = settings(max_examples=examples(150), deadline=None)


def state(seed: int) -> np.ndarray:
    return np.array([seed], dtype=np.uint64)


def placed(task, seed):
    """A random start from the kernel: (grid, positions)."""
    grid = task.grid0.copy()
    pos = np.full(task.n_agents, -1, dtype=np.int64)
    kernels.random_start(grid, pos, task.free_idx.copy(), state(seed))
    return grid, pos


def test_random_stream_matches_its_twin():
    s = state(42)
    twin = SplitMix64(42)
    for _ in range(1000):
        assert kernels.uniform01(s) == twin.uniform01()
    assert int(s[0]) == twin.state


ANY_TASK = st.one_of(tasks(), world_sets())
"""One world, or a world set (the kernels take both through ``Task.kernel``)."""


@PROPERTY
@given(task=ANY_TASK, seed=st.integers(0, 2**63),
       tables=st.sampled_from(["one", "each", "uniform"]))
def test_continuing_run_kernel_equals_twin(task, seed, tables):
    rng = np.random.default_rng(seed % 1000)
    uniform = tables == "uniform"
    cum = UNIFORM_CUM if uniform else random_cum(rng, 1 if tables == "one" else task.n_agents)
    steps = 60
    cells = np.zeros((steps, task.n_agents), dtype=np.int64)
    rewards = np.zeros(steps, dtype=np.int8)
    s = state(seed)
    goals = kernels.continuing_run(task.kernel(), cum, uniform, steps, kernels.Training(0, 0, 0),
                                   s, cells, rewards)
    twin_cells, twin_rewards, twin_state = reference.continuing_run(task, cum, uniform, steps,
                                                                    seed)
    if not uniform:  # the uniform policy observes nothing: no codes to compare
        assert cells.tolist() == twin_cells
    assert rewards.tolist() == twin_rewards
    assert goals == sum(twin_rewards)
    assert int(s[0]) == twin_state


@PROPERTY
@given(task=ANY_TASK, seed=st.integers(0, 2**63), uniform=st.booleans())
def test_steps_to_goal_and_episodes_kernel_equal_twin(task, seed, uniform):
    cum = UNIFORM_CUM if uniform else random_cum(np.random.default_rng(seed % 997),
                                                 task.n_agents)
    out = np.zeros(5, dtype=np.int64)
    s = state(seed)
    finals = np.zeros((5, task.n_agents), dtype=np.int64)
    kernels.steps_to_goal(task.kernel(), cum, uniform, 5, 40, s, out, finals,
                          kernels.NO_PERTURBATIONS)
    twin, twin_finals, twin_state = reference.steps_to_goal(task, cum, uniform, 5, 40, seed)
    assert out.tolist() == twin and int(s[0]) == twin_state
    assert finals.tolist() == twin_finals

    frames = np.zeros((41, task.n_agents), dtype=np.int64)
    drawn = np.zeros((40, task.n_agents), dtype=np.int64)
    steps = kernels.record_episode(task.kernel(), cum, uniform, 40, state(seed), frames,
                                   drawn, kernels.NO_PERTURBATIONS)
    twin_actions: list[list[int]] = []
    twin_frames, _ = reference.record_episode(task, cum, uniform, 40, seed, twin_actions)
    assert [[task.to_cell(p) for p in f] for f in frames[: steps + 1]] == twin_frames
    assert drawn[:steps].tolist() == twin_actions


@PROPERTY
@given(task=tasks(), seed=st.integers(0, 2**63),
       actions=st.lists(st.lists(st.integers(0, 4), min_size=6, max_size=6), min_size=1,
                        max_size=30))
def test_moves_keep_agents_apart_on_free_cells(task, seed, actions):
    grid, pos = placed(task, seed)
    cells = [task.to_cell(p) for p in pos]
    for joint in actions:
        joint = np.array(joint[: task.n_agents], dtype=np.int64)
        expected = reference.step(task.world, cells, joint.tolist())
        for i in range(task.n_agents):  # one agent's move at a time: step 2 of SEMANTICS.md
            single = np.full(task.n_agents, 4, dtype=np.int64)
            single[i] = joint[i]
            before = task.to_cell(pos[i])
            kernels.apply_actions(grid, pos, single, task.moves)
            after = task.to_cell(pos[i])
            assert len(set(pos.tolist())) == task.n_agents, "agents overlap"
            assert task.world.is_free(*after), "agent entered a blocked cell"
            assert np.flatnonzero(grid == 1).tolist() == sorted(pos.tolist()), "occupancy"
            assert after in (before, (before[0] + MOVES[joint[i]][0],
                                      before[1] + MOVES[joint[i]][1]))
        cells = [task.to_cell(p) for p in pos]
        assert cells == expected


@PROPERTY
@given(task=tasks(), seed=st.integers(0, 2**63))
def test_goal_test_equals_brute_force(task, seed):
    grid, pos = placed(task, seed)
    cells = [task.to_cell(p) for p in pos]
    kernel_task = task.kernel()
    assert kernels.goal_of(kernel_task, grid, pos) == reference.is_goal(
        task.world, task.shape, cells, task.symmetric)
    # Every placement of the shape is a goal, whatever the agents' order.
    from shapeform.world import placements

    goal_cells = placements(task.world, task.shape, task.symmetric)
    cells = list(goal_cells[seed % len(goal_cells)])
    np.random.default_rng(seed % 101).shuffle(cells)
    grid = task.grid0.copy()
    pos = np.array([task.to_flat(c) for c in cells], dtype=np.int64)
    grid[pos] = 1
    assert kernels.goal_of(kernel_task, grid, pos)
    assert reference.is_goal(task.world, task.shape, cells, task.symmetric)


@PROPERTY
@given(task=tasks(), seed=st.integers(0, 2**63))
def test_observation_codes_decode_to_the_true_neighbourhood(task, seed):
    grid, pos = placed(task, seed)
    cells = [task.to_cell(p) for p in pos]
    for i, (r, c) in enumerate(cells):
        code = kernels.observe(grid, pos[i], task.nbr)
        assert 0 <= code < 3**8
        truth = [reference.cell_content(task.world, cells, (r + dr, c + dc))
                 for dr, dc in ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1),
                                (0, -1))]
        assert reference.decode(code) == truth
        assert reference.observe(task.world, cells)[i] == code


def test_random_starts_are_uniform_over_placements():
    task = make_task(load_world("3x1"), load_shape("line2"))
    grid = task.grid0.copy()
    pos = np.full(2, -1, dtype=np.int64)
    free = task.free_idx.copy()
    s = state(7)
    counts: dict[tuple, int] = {}
    for _ in range(6000):
        kernels.random_start(grid, pos, free, s)
        key = tuple(pos.tolist())
        counts[key] = counts.get(key, 0) + 1
    assert len(counts) == 6  # ordered pairs of distinct cells out of 3
    assert all(abs(v - 1000) < 150 for v in counts.values())


def test_sequential_order_lets_an_agent_follow_into_a_just_vacated_cell():
    world = load_world("3x1")
    # agent 0 at col 1 moves right, agent 1 at col 0 moves right: both move.
    assert reference.step(world, [(0, 1), (0, 0)], [1, 1]) == [(0, 2), (0, 1)]
    # reversed order: agent 0 at col 0 is blocked by agent 1, which then moves.
    assert reference.step(world, [(0, 0), (0, 1)], [1, 1]) == [(0, 0), (0, 2)]


def test_forty_nine_codes_occur_with_two_agents():
    world = load_world("5x5")
    codes = set()
    free = world.free_cells()
    for a in free:
        for b in free:
            if a != b:
                codes.update(reference.observe(world, [a, b]))
    assert len(codes) == 49
