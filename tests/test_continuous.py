"""Continuous execution (shapeform.continuous, docs/continuous.md): the kernel against its
twin on seeded runs, the physical invariants (no overlap, no robot in a wall or outside
the box, speed at most 1), the lattice controller's rules, and the command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import examples, random_cum, tasks
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform.cli import main
from shapeform.continuous import Model, check_noise, run_continuous, run_grid, works
from shapeform.errors import ShapeformError
from shapeform.kernels import continuous as kc
from shapeform.kernels.agents import uniform01
from shapeform.policy import (
    UNIFORM_CUM,
    Policy,
    cumulative,
    load_policy,
    policy_task,
    save_policy,
    task_metadata,
)
from shapeform.reference import continuous as twin
from shapeform.seeding import stream_state
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world, parse_shape, parse_world

DOCS = Path(__file__).resolve().parents[1] / "docs"
models = st.builds(
    kc.motion, radius=st.sampled_from([0.2, 0.3, 0.45]), sensing=st.sampled_from([0.9, 1.5, 3.0]),
    eps=st.sampled_from([0.1, 0.25, 0.45]), sigma=st.sampled_from([0.0, 0.1, 0.5, 3.0]),
    substeps=st.integers(2, 8), max_periods=st.integers(1, 8),
    period=st.sampled_from([1.0, 0.5, 1.5]))


def kernel_run(task, cum, uniform, model, episodes, seed, rows=200):
    out = np.zeros((episodes, 4), dtype=np.int64)
    trace = np.full((rows, task.n_agents, 2), np.nan)
    state = stream_state(seed, 6, 0)
    kc.continuous_episodes(task.kernel(), cum, uniform, model, episodes, state, out, trace)
    return out, trace


def fixed_actions(actions: list[int]) -> np.ndarray:
    """A cumulative table per agent that always takes ``actions[i]``, whatever it sees."""
    probs = np.zeros((len(actions), N_OBS, N_ACTIONS))
    for i, a in enumerate(actions):
        probs[i, :, a] = 1.0
    return cumulative(probs)


@settings(max_examples=examples(30))
@given(task=tasks(max_side=5, max_agents=5), model=models, seed=st.integers(0, 2**32),
       uniform=st.booleans())
def test_kernel_equals_its_twin_on_seeded_runs(task, model, seed, uniform):
    cum = UNIFORM_CUM if uniform else random_cum(np.random.default_rng(seed), task.n_agents)
    out, trace = kernel_run(task, cum, uniform, model, 3, seed)
    rows, steps = twin.continuous_episodes(task, cum, uniform, model, 3,
                                           int(stream_state(seed, 6, 0)[0]))
    assert out.tolist() == rows.tolist()
    steps = np.array(steps)[:len(trace)]
    assert np.array_equal(trace[:len(steps)], steps)


def square_distance(points: np.ndarray, lo: np.ndarray) -> np.ndarray:
    """Squared distance of each point to the unit square with lower corner ``lo``."""
    nearest = np.clip(points, lo, lo + 1.0)
    return ((points - nearest) ** 2).sum(axis=-1)


@settings(max_examples=examples(30))
@given(task=tasks(max_side=4, max_agents=6), model=models, seed=st.integers(0, 2**32))
def test_robots_never_overlap_leave_the_box_enter_walls_or_speed(task, model, seed):
    cum = random_cum(np.random.default_rng(seed), task.n_agents)
    _, trace = kernel_run(task, cum, False, model, 1, seed, rows=300)
    trace = trace[~np.isnan(trace).any(axis=(1, 2))]
    r, tol = model.radius, 1e-9
    gaps = np.linalg.norm(trace[:, :, None] - trace[:, None], axis=-1)
    n = task.n_agents
    assert (gaps[:, ~np.eye(n, dtype=bool)] >= 2 * r - tol).all()
    world = task.world
    assert (trace[..., 0] >= r - tol).all() and (trace[..., 0] <= world.width - r + tol).all()
    assert (trace[..., 1] >= r - tol).all() and (trace[..., 1] <= world.height - r + tol).all()
    for row, col in zip(*np.nonzero(world.blocked)):
        assert (square_distance(trace, np.array([col, row], float)) >= r * r - tol).all()
    speeds = np.linalg.norm(np.diff(trace, axis=0), axis=-1) * model.substeps / model.period
    assert (speeds <= 1 + 1e-9).all()


def test_one_robot_crosses_a_cell_a_period_and_stops_at_the_wall():
    # robot 1 waits at (1, 0); the shape (a robot two columns right of and one row below
    # another) is never formed, so every period runs to its end
    task = make_task(parse_world("....\n....\n"), parse_shape("o..\n..o"))
    run = twin.Robots(task, fixed_actions([1, 4]), False,
                      kc.motion(0.3, 2.0, 0.25, 0.0, 10, 6), 0)
    run.pos = [[0.5, 0.5], [0.5, 1.5]]
    run.moves = [0, 0, 0]
    for _ in range(5):
        assert run.period(record=True) == 0
    ends = np.array(run.trace)[9::10, 0]
    assert np.allclose(ends[:, 0], [1.5, 2.5, 3.5, 3.5, 3.5]) and (ends[:, 1] == 0.5).all()
    steps = np.linalg.norm(np.diff(np.array(run.trace)[:, 0], axis=0), axis=-1)
    assert np.allclose(steps[:29], 0.1) and np.allclose(steps[29:], 0.0)  # full speed
    assert run.moves == [3, 3, 0]  # the moves into the wall are the grid's failed moves


def test_head_on_robots_both_turn_back_and_followers_follow():
    line = load_shape("line2")
    # 1x3: robots on the two ends both move into the middle: both turn back
    task = make_task(parse_world("...\n"), line)
    run = twin.Robots(task, fixed_actions([1, 3]), False, kc.motion(0.3, 2.0, 0.25, 0.0,
                                                                      20, 1), 0)
    run.pos = [[0.5, 0.5], [2.5, 0.5]]
    run.moves = [0, 0, 0]
    assert run.period(record=False) == 0
    assert [run.cell(p) for p in run.pos] == [(0, 0), (0, 2)]
    assert run.moves == [2, 0, 0]
    # two robots in a row both moving right: both arrive (a shape never formed here)
    task = make_task(parse_world("....\n....\n"), parse_shape("o..\n..o"))
    run = twin.Robots(task, fixed_actions([1, 1]), False, kc.motion(0.3, 2.0, 0.25, 0.0,
                                                                      20, 1), 0)
    run.pos = [[0.5, 0.5], [1.5, 0.5]]
    run.moves = [0, 0, 0]
    run.period(record=False)
    assert [run.cell(p) for p in run.pos] == [(0, 1), (0, 2)]
    assert run.moves == [1, 1, 0]  # the follower's move was into a cell it saw occupied


def test_the_view_sees_robots_within_the_sensing_radius_only():
    task = make_task(load_world("3x3"), load_shape("line2"))
    k = task.kernel()
    pos = np.array([[1.5, 1.5], [0.5, 0.5]])  # the second in the NW cell, 1.414 away
    cells = np.array([kc.lattice_cell(k.wp, *p) for p in pos])
    assert kc.sensed_code(k.grid0, k.nbr, pos, cells, 0, 1.5**2) == 1
    assert kc.sensed_code(k.grid0, k.nbr, pos, cells, 0, 1.4**2) == 0
    # the corner robot sees the grid's walls: NW, N, NE, SW, W blocked; SE holds a robot
    code = kc.sensed_code(k.grid0, k.nbr, pos, cells, 1, 1.5**2)
    assert [(code // 3**j) % 3 for j in range(8)] == [2, 2, 2, 0, 1, 0, 2, 2]


def test_the_goal_is_every_cell_centre_within_eps():
    task = make_task(load_world("3x3"), load_shape("line2"))
    k = task.kernel()
    grid, qpos = k.grid0.copy(), np.zeros(2, dtype=np.int64)
    near = np.array([[0.5 + 0.2, 0.5], [1.5, 0.5 - 0.1]])
    assert kc.formed(k, near, 0.25**2, grid, qpos)
    assert not kc.formed(k, near, 0.15**2, grid, qpos)
    assert not kc.formed(k, np.array([[0.5, 0.5], [2.5, 0.5]]), 0.25**2, grid, qpos)
    assert (grid == k.grid0).all()


def test_noise_draws_are_standard_normal():
    state = stream_state(3, 6, 9)
    z = np.array([kc.normal_pair(state) for _ in range(20_000)])
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1) < 0.03
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 0.03
    assert 0.0 <= uniform01(state) < 1.0


def test_a_trained_group_forms_its_shape_without_noise_and_slows_with_it():
    policy = load_policy(DOCS / "square4-policy.npz")
    task = policy_task(policy)
    model = Model(max_periods=300)
    quiet = run_continuous(task, policy, model, 0.0, 50, 0)
    noisy = run_continuous(task, policy, model, 1.0, 50, 0)
    grid = run_grid(task, policy, model, 50, 0)
    assert quiet.success > 0.9 and grid.success == 1.0
    assert noisy.mean_time > quiet.mean_time and noisy.drifts > quiet.drifts == 0.0
    assert works(quiet, grid) == (quiet.success >= 0.95
                                  and quiet.mean_time <= 2 * grid.mean_steps)


@pytest.mark.parametrize("changes", [{"radius": 0.5}, {"eps": 0.0}, {"substeps": 0},
                                     {"period": 0.0},
                                     {"sensing": -1.0}, {"max_periods": 0}])
def test_a_bad_model_is_refused_in_one_line(changes):
    with pytest.raises(ShapeformError, match="continuous model"):
        Model(**changes)


def test_bad_noise_levels_are_refused():
    for levels in ([], ["-0.1"], ["nan"], ["x"]):
        with pytest.raises(ShapeformError, match="--noise"):
            check_noise(levels)
    assert check_noise(["0", "0.5"]) == (0.0, 0.5)


@pytest.mark.parametrize("flags, words", [
    (["--noise", "0,-1"], "--noise"), (["--noise", ","], "--noise"),
    (["--radius", "0.7"], "radius"), (["--eps", "0.5"], "eps"),
    (["--episodes", str(10**12)], "memory"), (["--period", "0"], "period"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, flags, words):
    policy = tmp_path / "p.npz"
    task = make_task(load_world("3x3"), load_shape("line2"))
    save_policy(policy, Policy(theta=np.ones((2, N_OBS, N_ACTIONS)), **task_metadata(task)))
    assert main(["continuous", "--policy", str(policy), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert main(["continuous", "--policy", str(tmp_path / "missing.npz")]) == 2
    assert "no such policy file" in capsys.readouterr().err


def test_cli_runs_prints_json_and_writes_its_outputs(tmp_path, capsys):
    policy = tmp_path / "line2.npz"
    task = make_task(load_world("3x3"), load_shape("line2"))
    save_policy(policy, Policy(theta=np.ones((2, N_OBS, N_ACTIONS)), **task_metadata(task)))
    args = ["continuous", "--policy", str(policy), "--noise", "0,0.5", "--episodes", "20",
            "--max-periods", "50", "--substeps", "5"]
    assert main([*args, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    levels = result["policies"][0]["levels"]
    assert [o["sigma"] for o in levels] == [0.0, 0.5]
    assert all(o["episodes"] == 20 and 0 <= o["success"] <= 1 for o in levels)
    assert main([*args, "--out", str(tmp_path / "out")]) == 0
    text = capsys.readouterr().out
    assert "| line2 | 0.5 |" in text
    for name in ("continuous.json", "continuous.csv", "continuous.md", "continuous.png",
                 "command.txt"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    command = (tmp_path / "out" / "command.txt").read_text()
    assert command.startswith("shapeform continuous --policy ") and "--noise 0,0.5" in command
    assert math.isfinite(json.loads((tmp_path / "out" / "continuous.json").read_text())
                         ["policies"][0]["grid"]["success"])
