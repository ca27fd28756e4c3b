"""World sets: the kernels on a set against their twins, the canvas's invariants, the
generator, the held-out worlds, and training over a set from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import examples, random_cum, run_numbers, train_quietly, world_sets
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform import kernels, reference
from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.kernels import gpomdp as kgpomdp
from shapeform.kernels import hql as khql
from shapeform.learn.gpomdp import chain_buffers
from shapeform.policy import load_policy
from shapeform.reference import gpomdp as rgpomdp
from shapeform.reference import hql as rhql
from shapeform.task import N_ACTIONS, N_OBS, make_task, make_world_set_task
from shapeform.world import load_shape, load_world, validate_world
from shapeform.worldset import (
    RandomWorlds,
    generate,
    held_out_random,
    held_out_set,
    load_world_set,
    parse_random,
    symmetries,
)

PROPERTY = settings(max_examples=examples(80), deadline=None)
SQUARE4 = load_shape("square4")


def state(seed: int) -> np.ndarray:
    return np.array([seed], dtype=np.uint64)


def world_of(task, cell):
    """The index of the member world that holds canvas cell ``cell``."""
    free = set(task.free_idx.tolist())
    flat = task.to_flat(cell)
    assert flat in free
    where = int(np.flatnonzero(task.free_idx == flat)[0])
    return int(np.searchsorted(task.bounds, where, side="right")) - 1


# --- the kernels on a set --------------------------------------------------------------

# steps_to_goal, continuing_run and record_episode equal their twins on world sets too:
# tests/test_simulator.py draws its tasks from one world or a set (ANY_TASK).

@PROPERTY
@given(task=world_sets(), seed=st.integers(0, 2**63))
def test_an_episode_stays_in_its_world_on_free_cells(task, seed):
    cum = random_cum(np.random.default_rng(seed % 997), task.n_agents)
    frames = np.zeros((61, task.n_agents), dtype=np.int64)
    steps = kernels.record_episode(task.kernel(), cum, False, 60, state(seed), frames,
                                   np.zeros((60, task.n_agents), dtype=np.int64),
                                   kernels.NO_PERTURBATIONS)
    homes = set()
    for t in range(steps + 1):
        cells = [task.to_cell(p) for p in frames[t]]
        assert len(set(cells)) == task.n_agents, "agents overlap"
        homes.update(world_of(task, c) for c in cells)
    assert len(homes) == 1, "the group left its world"
    twin, _ = reference.record_episode(task, cum, False, 60, seed)
    assert [[task.to_cell(p) for p in f] for f in frames[: steps + 1]] == twin


@PROPERTY
@given(task=world_sets(), seed=st.integers(0, 2**63))
def test_goal_test_on_the_canvas_is_the_member_worlds(task, seed):
    """A configuration on the canvas is a goal iff it is one in the world that holds it."""
    grid = task.grid0.copy()
    pos = np.full(task.n_agents, -1, dtype=np.int64)
    kernels.random_start_in(grid, pos, task.free_idx.copy(), task.bounds, state(seed))
    cells = [task.to_cell(p) for p in pos]
    w = world_of(task, cells[0])
    top = sum(task.worlds[k].height + 1 for k in range(w))
    local = [(r - top, c) for r, c in cells]
    assert kernels.goal_of(task.kernel(), grid, pos) == reference.is_goal(
        task.worlds[w], task.shape, local, task.symmetric)


def test_gpomdp_and_hql_kernels_equal_their_twins_on_a_set():
    worlds = [load_world("4x4"), load_world("3x3"), load_world("5x2")]
    task = make_world_set_task(worlds, load_shape("line2"))
    cum = random_cum(np.random.default_rng(3), 1)
    counts = np.zeros((2, N_OBS * N_ACTIONS))
    goals = kgpomdp.gpomdp_counts(
        task.kernel(), cum, 1500, kernels.Training(0, 0, 0), 0.5, 64, state(11), counts,
        (np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS)), np.zeros(1)),
        chain_buffers(task, 0.5, 1500))
    twin, twin_goals, _ = rgpomdp.gpomdp_counts(task, cum, 1500, 0.5, 11)
    assert goals == twin_goals > 0
    np.testing.assert_allclose(counts, twin, rtol=1e-9, atol=1e-12)
    q_k, q_r = np.zeros((2, N_OBS, N_ACTIONS)), np.zeros((2, N_OBS, N_ACTIONS))
    grid, pos, free = task.grid0.copy(), np.full(2, -1, dtype=np.int64), task.free_idx.copy()
    g_k = khql.hysteretic_q(task.kernel(free), q_k, 2000, 0, 0,
                            khql.HqlParams(0.1, 0.01, 0.9, 0.1, True, False),
                            (grid, pos, np.zeros(1, np.int64), state(5), np.zeros(2, np.int64)),
                            (np.zeros(2, np.int64), np.zeros(2, np.int64)),
                            kernels.NO_PERTURBATIONS)
    g_r, pos_r, free_r, _, _ = rhql.hysteretic_q(task, q_r, 2000, 0.1, 0.01, 0.9, 0.1, True, 5)
    assert g_k == g_r > 0 and list(pos) == pos_r and list(free) == free_r
    assert np.array_equal(q_k, q_r)


def test_one_world_set_is_the_world_draw_for_draw():
    world, shape = load_world("corner-block:br"), load_shape("square4")
    single, as_set = make_task(world, shape), make_world_set_task([world], shape)
    for a, b in zip(single.kernel(), as_set.kernel()):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert single.bounds.tolist() == [0, world.n_free]


def test_random_starts_draw_the_worlds_uniformly():
    worlds = [load_world("3x3"), load_world("6x6"), load_world("2x2")]
    task = make_world_set_task(worlds, load_shape("line2"))
    grid = task.grid0.copy()
    pos = np.full(2, -1, dtype=np.int64)
    free = task.free_idx.copy()
    s = state(9)
    counts = [0, 0, 0]
    for _ in range(6000):
        kernels.random_start_in(grid, pos, free, task.bounds, s)
        counts[world_of(task, task.to_cell(pos[0]))] += 1
        assert len({world_of(task, task.to_cell(p)) for p in pos}) == 1
    assert all(abs(c - 2000) < 200 for c in counts)


# --- the generator and the held-out worlds ----------------------------------------------

def test_the_generator_is_seeded_connected_and_skips_what_is_excluded():
    params = parse_random("random:size=5-7,count=40,seed=3,blocks=3,walls=1")
    first = generate(params, SQUARE4)
    assert first == generate(params, SQUARE4)
    assert first != generate(parse_random("random:size=5-7,count=40,seed=4"), SQUARE4)
    for world in first:
        validate_world(world)                      # one 4-connected free region
        assert 5 <= world.width <= 7 and 5 <= world.height <= 7
        assert world.n_free >= 8
    assert any(w.blocked.any() for w in first) and any(not w.blocked.any() for w in first)
    without = generate(params, SQUARE4, exclude=first[:5])
    assert not set(first[:5]) & set(without)


def test_fig6_worlds_are_held_out_in_every_orientation():
    held = held_out_set()
    for name in ("corner-block:bl", "near-corner-block:tr", "center-block", "vertical-wall",
                 "horizontal-wall"):
        assert load_world(name) in held
    assert len(symmetries(load_world("horizontal-wall"))) == 8
    assert load_world("7x7") not in held
    # 7x7 worlds with one wall and one gap: Fig. 6's walls come up, and are left out
    many = generate(RandomWorlds(size=(7, 7), count=400, seed=0, blocks=0, walls=1,
                                 gaps=(1, 1)), SQUARE4, held)
    assert not held & set(many)
    with pytest.raises(ShapeformError, match="held-out"):
        load_world_set("7x7,vertical-wall", SQUARE4)


def test_held_out_random_worlds_are_not_in_the_training_set():
    training = load_world_set("random:size=5-6,count=200,seed=0", SQUARE4)
    evaluation = held_out_random(RandomWorlds(size=(5, 6), count=30, seed=1), SQUARE4,
                                 training)
    assert not set(training) & set(evaluation)


@pytest.mark.parametrize("spec, message", [
    ("random:size=9-5", "size"), ("random:count=0", "count"), ("random:colour=3", "KEY"),
    ("random:size=a", "whole number"), ("random:size=2-2,count=5", "usable worlds"),
])
def test_bad_random_specs_are_refused(spec, message):
    with pytest.raises(ShapeformError, match=message):
        load_world_set(spec, SQUARE4)


# --- training over a set ---------------------------------------------------------------

def _train(tmp_path, name, *extra):
    return train_quietly(tmp_path / name, "--shape", "line2", "--world", "4x4", "--worlds",
                         "random:size=3-5,count=30,seed=2", "--iterations", "4", "--seed", "1",
                         "--eval-episodes", "30", "--final-eval-episodes", "50", "--chains",
                         "2", *extra)


def test_train_over_a_world_set_from_the_cli(tmp_path, capsys):
    out = _train(tmp_path, "serial")
    policy = load_policy(out / "policy.npz")
    assert policy.world_name == "4x4" and policy.world_ascii == load_world("4x4").to_ascii()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["training_worlds"] == 30 and summary["worlds"].startswith("random:")
    parallel = _train(tmp_path, "processes", "--backend", "processes", "--workers", "2")
    theta, history = run_numbers(out)
    theta_p, history_p = run_numbers(parallel)
    assert np.array_equal(theta, theta_p) and history == history_p


def test_a_held_out_world_in_the_training_list_exits_2(tmp_path, capsys):
    code = main(["train", "--shape", "square4", "--world", "7x7", "--worlds",
                 "7x7,center-block", "--iterations", "1", "--quiet",
                 "--out", str(tmp_path / "r")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "held-out" in err[0]


def test_study_robust_from_the_cli(tmp_path, capsys):
    out = tmp_path / "robust"
    code = main(["study", "robust", "--out", str(out), "--groups", "1", "--episodes", "8",
                 "--pg-seconds", "1", "--hql-steps", "20000", "--corner-episodes", "10",
                 "--max-steps", "3000", "--worlds", "random:size=5-7,count=40,seed=5"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    kinds = {(t["method"], t["training"]) for t in summary["table"]}
    assert kinds == {("gpomdp", "robust"), ("gpomdp", "empty"), ("hql", "robust"),
                     ("hql", "empty"), ("random", "none")}
    worlds = {r["world"] for r in summary["per_world"]}
    assert len(worlds) == 1 + 8 + 3 + 20 and "corner-block:br" in worlds
    untrained = next(t for t in summary["table"] if t["method"] == "random")
    assert untrained["worst_fig6_ratio"] == pytest.approx(1.0)
    config = json.loads((out / "runs" / "gpomdp-robust-0" / "config.json").read_text())
    assert config["worlds"] == "random:size=5-7,count=40,seed=5"
    assert (out / "robust.png").stat().st_size > 10_000
    assert "| untrained |" in (out / "summary.md").read_text()


def test_eval_over_a_world_set(tmp_path, capsys):
    def mean(*args):
        assert main(["eval", "--policy", "random", "--shape", "line2", "--episodes", "400",
                     "--json", *args]) == 0
        return json.loads(capsys.readouterr().out)["mean"]

    assert mean("--world", "4x4") == mean("--world", "4x4", "--worlds", "4x4")
    small, large = mean("--world", "3x3"), mean("--world", "6x6")
    both = mean("--world", "3x3", "--worlds", "3x3,6x6,center-block")  # Fig. 6 allowed here
    assert small < both < large
    assert main(["eval", "--policy", "random", "--shape", "line2", "--world", "3x3",
                 "--worlds", "random:count=0"]) == 2


@pytest.mark.parametrize("reset_after", [1, 3, 17])
def test_reset_after_kernels_equal_their_twins(reset_after):
    """A start given up after ``reset_after`` steps: kernels and twins draw alike, and the
    run has as many starts as goals plus give-ups."""
    task = make_world_set_task([load_world("4x4"), load_world("center-block")],
                               load_shape("line2"))
    cum = random_cum(np.random.default_rng(reset_after), 1)
    cells = np.zeros((300, 2), dtype=np.int64)
    rewards = np.zeros(300, dtype=np.int8)
    s = state(4)
    goals = kernels.continuing_run(task.kernel(), cum, False, 300,
                                   kernels.Training(reset_after, 0, 0), s, cells, rewards)
    t_cells, t_rewards, t_state = reference.continuing_run(task, cum, False, 300, 4,
                                                           reset_after)
    assert cells.tolist() == t_cells and rewards.tolist() == t_rewards
    assert int(s[0]) == t_state and goals == sum(t_rewards)
    since, longest = 0, 0
    for r in t_rewards:
        since += 1
        longest = max(longest, since)
        if r or since == reset_after:
            since = 0
    assert longest <= reset_after
    counts = np.zeros((2, N_OBS * N_ACTIONS))
    k_goals = kgpomdp.gpomdp_counts(
        task.kernel(), cum, 300, kernels.Training(reset_after, 0, 0), 0.7, 300, state(4),
        counts, (np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS)), np.zeros(1)),
        chain_buffers(task, 0.7, 300))
    twin, twin_goals, _ = rgpomdp.gpomdp_counts(task, cum, 300, 0.7, 4, reset_after)
    assert k_goals == twin_goals == goals
    np.testing.assert_allclose(counts, twin, rtol=1e-9, atol=1e-12)
