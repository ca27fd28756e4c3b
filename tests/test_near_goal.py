"""Near-goal training starts (``near_goal``): the kernel against its twin, the start's
invariants over random worlds and world sets, its distribution, and training with it."""

from __future__ import annotations

import collections
import itertools

import numpy as np
import pytest
from conftest import examples, random_cum, tasks, world_sets
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform import kernels, reference
from shapeform.errors import ShapeformError
from shapeform.kernels import gpomdp as kgpomdp
from shapeform.learn.config import TrainConfig
from shapeform.learn.gpomdp import chain_buffers
from shapeform.learn.run import train
from shapeform.policy import cumulative
from shapeform.reference import gpomdp as rgpomdp
from shapeform.task import N_ACTIONS, N_OBS, make_task, make_world_set_task
from shapeform.world import Shape, World, load_shape, load_world

PROPERTY = settings(max_examples=examples(150), deadline=None)
ANY_TASK = st.one_of(tasks(), world_sets())


def state(seed: int) -> np.ndarray:
    return np.array([seed], dtype=np.uint64)


def near_start(task, displaced, seed):
    grid = task.grid0.copy()
    pos = np.full(task.n_agents, -1, dtype=np.int64)
    kernels.near_goal_start(grid, pos, task.kernel(), displaced, state(seed))
    return grid, pos


def test_placements_are_every_goal_translate():
    task = make_task(load_world("6x6"), load_shape("square4"))
    assert task.placements.shape == (25, 4)
    symmetric = make_task(load_world("5x5"), load_shape("line2"), symmetric=True)
    assert symmetric.placements.shape == (40, 2)  # 20 across, 20 down


def test_a_gapped_shape_has_no_placement_across_two_worlds():
    # the shape's gap fits the separator row between the two worlds of the canvas
    worlds = [World(np.zeros((3, 5), dtype=bool)), World(np.zeros((2, 5), dtype=bool))]
    task = make_world_set_task(worlds, Shape(((0, 0), (0, 1), (0, 3), (1, 0))), symmetric=True)
    world = np.searchsorted(task.bounds, np.searchsorted(task.free_idx, task.placements),
                            side="right") - 1
    assert np.all(world == world[:, :1])
    for w in range(2):
        assert np.all(world[task.pbounds[w]:task.pbounds[w + 1]] == w)
    assert task.pbounds.tolist() == [0, 16, 24]  # 2x4 boxes: 2x2 and 1x2 translates, 4 variants
    _, pos = near_start(task, 1, 3)  # hypothesis's example: a start in two worlds
    assert len(set((np.searchsorted(task.bounds, np.searchsorted(task.free_idx, pos),
                                    side="right") - 1).tolist())) == 1


@PROPERTY
@given(task=ANY_TASK, seed=st.integers(0, 2**63), displaced=st.integers(1, 8))
def test_near_goal_start_invariants(task, seed, displaced):
    grid, pos = near_start(task, displaced, seed)
    assert len(set(pos.tolist())) == task.n_agents            # no two agents share a cell
    assert np.all(task.grid0[pos] == 0)                      # only free cells
    assert np.array_equal(np.flatnonzero(grid == 1), np.sort(pos))  # occupancy = positions
    # the start lies in one world, and all but ``displaced`` agents sit on one placement
    world = np.searchsorted(task.bounds, np.searchsorted(task.free_idx, pos), side="right") - 1
    assert len(set(world.tolist())) == 1
    w = int(world[0])
    members = task.placements[task.pbounds[w]:task.pbounds[w + 1]]
    kept = max(len(set(pos.tolist()) & set(p.tolist())) for p in members)
    assert kept >= task.n_agents - displaced


@PROPERTY
@given(task=ANY_TASK, seed=st.integers(0, 2**63), displaced=st.integers(0, 8),
       reset_after=st.sampled_from([0, 7]), slack=st.integers(0, 3))
def test_continuing_run_near_goal_equals_twin(task, seed, displaced, reset_after, slack):
    if task.n_worlds > 1:
        slack = 0  # intermediate goals train in one world
    cum = random_cum(np.random.default_rng(seed % 1000), 1)
    steps = 60
    cells = np.zeros((steps, task.n_agents), dtype=np.int64)
    rewards = np.zeros(steps, dtype=np.int8)
    s = state(seed)
    goals = kernels.continuing_run(task.kernel(), cum, False, steps,
                                   kernels.Training(reset_after, displaced, slack), s, cells,
                                   rewards)
    t_cells, t_rewards, t_state = reference.continuing_run(task, cum, False, steps, seed,
                                                           reset_after, displaced, slack)
    assert cells.tolist() == t_cells and rewards.tolist() == t_rewards
    assert int(s[0]) == t_state and goals == sum(t_rewards)


def test_gpomdp_counts_near_goal_equals_twin():
    task = make_task(load_world("5x5"), load_shape("square4"))
    cum = cumulative(np.tile([0.05, 0.05, 0.05, 0.05, 0.8], (1, N_OBS, 1)))  # mostly waits
    counts = np.zeros((task.n_agents, N_OBS * N_ACTIONS))
    goals = kgpomdp.gpomdp_counts(     # 6,000 steps of the Python twin: one goal
        task.kernel(), cum, 6_000, kernels.Training(0, 1, 0), 0.8, 300, state(5), counts,
        (np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS)), np.zeros(1)),
        chain_buffers(task, 0.8, 6_000))
    twin, twin_goals, _ = rgpomdp.gpomdp_counts(task, cum, 6_000, 0.8, 5, 0, 1)
    assert goals == twin_goals > 0
    np.testing.assert_allclose(counts, twin, rtol=1e-9, atol=1e-12)


@PROPERTY
@given(task=tasks(), seed=st.integers(0, 2**63), slack=st.integers(0, 4))
def test_the_intermediate_goal_agrees_with_brute_force(task, seed, slack):
    """``near_shape``: the exact goal at slack 0 (as ``is_goal``), else some translate of a
    goal variant inside the world with all but ``slack`` of its cells occupied (brute force
    over every offset of every variant, from the world and the shape)."""
    grid, pos = near_start(task, 1 + seed % task.n_agents, seed)
    got = kernels.near_shape(grid, task.placements, slack)
    occupied = {task.to_cell(p) for p in pos}
    if slack == 0:
        assert got == reference.is_goal(task.world, task.shape,
                                        [task.to_cell(p) for p in pos], task.symmetric)
        return
    best = 0
    for cells in task.shape.variants(task.symmetric):
        for dr in range(-task.world.height, task.world.height):
            for dc in range(-task.world.width, task.world.width):
                moved = [(r + dr, c + dc) for r, c in cells]
                if all(0 <= r < task.world.height and 0 <= c < task.world.width
                       and not task.world.blocked[r, c] for r, c in moved):
                    best = max(best, len(occupied & set(moved)))
    assert got == (best >= task.n_agents - slack)


def test_all_displaced_is_a_uniform_start():
    """With every agent displaced the start is uniform over the placements of the group:
    square4's 4 agents in 3x3 (126 sets of cells), 63,000 draws, each set within 20 % of
    500 (over 5 standard deviations)."""
    task = make_task(load_world("3x3"), load_shape("square4"))
    seen = collections.Counter(
        tuple(sorted(near_start(task, 4, seed)[1].tolist())) for seed in range(63_000))
    assert len(seen) == len(list(itertools.combinations(range(9), 4)))
    assert all(400 <= count <= 600 for count in seen.values())


def test_one_displaced_agent_keeps_the_rest_in_place():
    task = make_task(load_world("6x6"), load_shape("square4"))
    for seed in range(200):
        _, pos = near_start(task, 1, seed)
        kept = max(len(set(pos.tolist()) & set(p.tolist())) for p in task.placements)
        assert kept >= 3


def test_training_near_goal_learns_and_is_refused_for_hql(tmp_path):
    config = TrainConfig(shape="square4", world="6x6", near_goal=2, iterations=3, seed=0,
                         time_limit=0)
    summary = train(config, tmp_path / "run", progress=False)
    assert summary["iterations"] == 3
    with pytest.raises(ShapeformError, match="near_goal"):
        TrainConfig(shape="square4", world="6x6", near_goal=2, method="hql")


def brute_counts(task, pos) -> list[int]:
    """The agents on each goal placement, from sets."""
    held = set(pos.tolist())
    return [len(held & set(row.tolist())) for row in task.placements]


@PROPERTY
@given(task=tasks())
def test_the_placement_tables_are_every_placement_of_a_cell(task):
    """``placement_index``: ``cover`` lists the placements with a cell at ``c``, ``gain``
    those with one at ``c + moves[d]`` and none at ``c`` (brute force from sets)."""
    cover, gain = kernels.rules.placement_index(task.placements, len(task.grid0), task.moves)
    rows = [set(row.tolist()) for row in task.placements]
    for c in range(len(task.grid0)):
        assert cover[cover[c]:cover[c + 1]].tolist() == [p for p, r in enumerate(rows)
                                                          if c in r]
        for d in range(4):
            k = 4 * c + d
            there = c + int(task.moves[d])
            assert gain[gain[k]:gain[k + 1]].tolist() == [
                p for p, r in enumerate(rows) if there in r and c not in r]


@PROPERTY
@given(task=tasks(), seed=st.integers(0, 2**63), slack=st.integers(0, 4))
def test_the_kept_counts_agree_with_brute_force(task, seed, slack):
    """The intermediate goal kept as counts (``placement_counts`` at a start, then
    ``moved_counts`` after each step of random moves) equals ``near_shape`` and, at slack 0,
    the exact goal, after every step; the counts equal the brute-force counts."""
    kt = task.kernel()
    cover, gain = kernels.rules.placement_index(task.placements, len(task.grid0), task.moves)
    grid, pos = near_start(task, 1 + seed % task.n_agents, seed)
    counts = np.zeros(len(task.placements), dtype=np.int64)
    need = task.n_agents - slack
    held = kernels.rules.placement_counts(pos, cover, counts, need)
    rng = np.random.default_rng(seed % 2**32)
    for _ in range(25):
        assert counts.tolist() == brute_counts(task, pos)
        near = kernels.near_shape(grid, task.placements, slack)
        assert (held > 0) == near == (max(brute_counts(task, pos)) >= need)
        if slack == 0:
            assert near == kernels.is_goal(grid, pos, kt.goal_offsets, kt.goal_info, kt.wp,
                                           kt.width, kt.height)
        before = pos.copy()
        kernels.apply_actions(grid, pos, rng.integers(0, 5, task.n_agents), task.moves)
        held = kernels.rules.moved_counts(pos, before, task.moves, gain, counts, need, held)
