"""Task sets: the spec and its shares, the mixed GPOMDP estimate against its tasks' own
estimates, and training one table over groups of different sizes from the command line
(recorded, resumed and rerun with the same numbers on every backend)."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from conftest import run_numbers, train_quietly

from shapeform import parallel
from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.learn.config import TrainConfig
from shapeform.learn.gpomdp import Estimate, GpomdpEstimator
from shapeform.learn.mixture import MixedEstimate, TaskSetEstimator, mix
from shapeform.learn.run import Run
from shapeform.parallel import ProcessExecutor
from shapeform.policy import load_policy
from shapeform.task import N_ACTIONS, N_OBS
from shapeform.taskset import allot, load_task_set, parse_shares, parse_task_spec

SPEC = "square4@3x3,line2@4x4,square4@5x5"
"""Three tasks, two group sizes (4 and 2 agents)."""


def test_a_spec_names_its_tasks():
    assert parse_task_spec(" square4@7x7 , benchmarks/shapes/square9.txt@10x10") == [
        ("square4", "7x7"), ("benchmarks/shapes/square9.txt", "10x10")]


@pytest.mark.parametrize("spec, message", [
    ("", "SHAPE@WORLD"), ("square4", "SHAPE@WORLD"), ("square4@", "SHAPE@WORLD"),
    ("@7x7", "SHAPE@WORLD"), ("square4@7x7@8x8", "SHAPE@WORLD"), ("square4@7x7,", "SHAPE@WORLD"),
    ("square4@7x7,square4@7x7", "twice"), (",".join(f"line2@{k}x9" for k in range(2, 70)),
                                           "at most"),
])
def test_bad_specs_are_refused(spec, message):
    with pytest.raises(ShapeformError, match=message):
        parse_task_spec(spec)


def test_shares():
    assert parse_shares("", 3) == (1.0, 1.0, 1.0)
    assert parse_shares("1, 2.5,4", 3) == (1.0, 2.5, 4.0)
    for text, message in (("1,2", "2 shares for 3"), ("1,0,2", "positive"), ("1,x,2", "x"),
                          ("1,-1,2", "task_shares")):
        with pytest.raises(ShapeformError, match=message):
            parse_shares(text, 3)


@pytest.mark.parametrize("n, shares", [(100, (1, 1, 1)), (7, (1, 2, 4)), (2, (1, 1, 1)),
                                       (1_000_003, (1.5, 9, 11, 0.25))])
def test_allot_cuts_the_steps_by_share(n, shares):
    parts = allot(n, shares)
    assert min(parts) >= 1 and sum(parts) == max(n, len(shares))
    for part, share in zip(parts, shares):
        assert abs(part - n * share / sum(shares)) <= 1 + (n < len(shares))


def test_a_task_set_loads_and_records_itself():
    task_set, home = load_task_set(SPEC, ("line2", "4x4"), shares="1,2,3")
    assert home == 1 and task_set.home is task_set.tasks[1]
    assert [t.n_agents for t in task_set.tasks] == [4, 2, 4]
    again, _ = load_task_set(SPEC, ("line2", "4x4"), shares="1,2,3",
                             record=task_set.record())
    for a, b in zip(task_set.tasks, again.tasks):
        assert a.world == b.world and a.shape.cells == b.shape.cells
    with pytest.raises(ShapeformError, match="one of the tasks"):
        load_task_set(SPEC, ("line2", "5x5"))
    with pytest.raises(ShapeformError, match="fit"):
        load_task_set("square4@3x3,benchmarks/shapes/square9.txt@2x2", ("square4", "3x3"))


# --- the mixed estimate --------------------------------------------------------------------

def _estimate(goals: int, steps: int, scale: float, p: float, p_se: float) -> Estimate:
    return Estimate(np.full((1, 2, 3), scale), steps, goals, p, p_se, 0.0)


def test_mix_weights_each_task_by_its_steps_per_goal():
    a, b = _estimate(100, 1000, 1.0, 2.0, 0.5), _estimate(10, 4000, 3.0, -1.0, 0.25)
    per_goal = mix([a, b], "per-goal", 0.0)
    assert np.allclose(per_goal.grad, (10 * 1.0 + 400 * 3.0) / 2)
    assert per_goal.p == pytest.approx((10 * 2.0 - 400 * 1.0) / 2)
    assert per_goal.p_se == pytest.approx(math.hypot(10 * 0.5, 400 * 0.25) / 2)
    assert per_goal.steps == 5000 and per_goal.goals == 110
    assert per_goal.steps_per_goal == pytest.approx(math.sqrt(10 * 400))  # geometric mean
    assert per_goal.rate == pytest.approx(1 / math.sqrt(10 * 400))
    assert per_goal.columns() == {"task1_steps_per_goal": 10.0, "task2_steps_per_goal": 400.0}
    equal = mix([a, b], "equal", 0.0)
    assert np.allclose(equal.grad, 2.0) and equal.p == pytest.approx(0.5)


def test_a_task_without_a_goal_makes_the_rate_zero():
    mixed = mix([_estimate(100, 1000, 1.0, 0.0, 0.0), _estimate(0, 1000, 0.0, 0.0, 0.0)],
                "per-goal", 0.0)
    assert mixed.rate == 0.0 and math.isfinite(mixed.steps_per_goal)
    assert Estimate(np.zeros(1), 10, 4, 0.0, 0.0, 0.0).rate == 0.4  # one task: goals/steps


def test_each_task_draws_its_own_streams_as_its_own_estimator():
    """The mixed estimate is its tasks' estimates (``GpomdpEstimator`` on the task alone,
    key ``(*key, j)``, its share of the steps) mixed: the same bits."""
    task_set, _ = load_task_set(SPEC, ("square4", "3x3"), shares="1,1,2")
    mixer = TaskSetEstimator(task_set, 0.9, 5, None, chains=2, chain_min=1000)
    rng = np.random.default_rng(3)
    theta = rng.normal(size=(1, N_OBS, N_ACTIONS))
    direction = rng.normal(size=theta.shape)
    mixed = mixer.estimate(theta, 9000, (4, 1, 1), direction)
    assert isinstance(mixed, MixedEstimate) and mixed.steps == 9000
    parts = [GpomdpEstimator(t, 0.9, 5, shared=True, chains=2, chain_min=1000).estimate(
        theta, n, (4, 1, 1, j), direction)
        for j, (t, n) in enumerate(zip(task_set.tasks, (2250, 2250, 4500)))]
    assert all(p.goals > 0 for p in parts)
    for own, theirs in zip(mixed.parts, parts):
        assert np.array_equal(own.grad, theirs.grad) and own.goals == theirs.goals
        assert own.p == theirs.p
    again = mix(parts, "per-goal", 0.0)
    assert np.array_equal(mixed.grad, again.grad) and mixed.p == again.p
    other = mixer.estimate(theta, 9000, (4, 1, 2), direction)
    assert not np.array_equal(other.grad, mixed.grad)  # another key, other streams


def test_the_configuration_refuses_what_a_task_set_cannot_train():
    ok = {"tasks": SPEC, "shape": "square4", "world": "3x3"}
    assert TrainConfig(**ok).tasks == SPEC
    for changes, message in (
            ({"world": "7x7"}, "one of the tasks"), ({"method": "hql"}, "shared table"),
            ({"worlds": "3x3,4x4"}, "give one"), ({"task_shares": "1,2"}, "2 shares"),
            ({"task_weighting": "log"}, "task_weighting")):
        with pytest.raises(ShapeformError, match=message):
            TrainConfig.from_flat({**ok, **changes})
    with pytest.raises(ShapeformError, match="needs tasks"):
        TrainConfig(task_shares="1,2")


# --- training from the command line ------------------------------------------------------

def _train(tmp_path, name, *extra):
    return train_quietly(tmp_path / name, "--tasks", SPEC, "--task-shares", "1,1,2",
                         "--iterations", "3", "--seed", "2", "--t-min", "6000",
                         "--eval-episodes", "20", "--final-eval-episodes", "40", "--chains",
                         "2", "--chain-min", "2000", *extra)


def test_train_one_table_over_groups_of_two_sizes_from_the_cli(tmp_path, capsys):
    out = _train(tmp_path, "serial")
    config = json.loads((out / "config.json").read_text())
    assert config["tasks"] == SPEC and config["shape"] == "square4" and config["world"] == "3x3"
    assert len(json.loads(config["sources"]["tasks"])) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert [(t["agents"], t["world"]) for t in summary["tasks"]] == [
        (4, "3x3"), (2, "4x4"), (4, "5x5")]
    assert summary["tasks"][0]["steps_to_goal_mean"] == summary["steps_to_goal_mean"]
    policy = load_policy(out / "policy.npz")
    assert policy.shared and policy.world_name == "3x3" and policy.n_agents == 4
    assert "task3_steps_per_goal" in (out / "history.csv").read_text().splitlines()[0]


def test_a_task_set_run_is_the_same_on_worker_processes(tmp_path, monkeypatch, capsys):
    """Every estimate and evaluation on two warm workers: the same numbers as serial."""
    serial = _train(tmp_path, "serial")
    monkeypatch.setattr(parallel, "PARALLEL_MIN_STEPS", 0)
    config = TrainConfig.from_json(json.loads((serial / "config.json").read_text()))
    with ProcessExecutor(2) as pool:
        while not pool.ready():
            time.sleep(0.02)
        Run.create(config, tmp_path / "processes", progress=False, executor=pool).train()
    theta, history = run_numbers(serial)
    theta_p, history_p = run_numbers(tmp_path / "processes")
    assert np.array_equal(theta, theta_p) and history == history_p
    summary = json.loads((serial / "summary.json").read_text())
    assert summary["tasks"] == json.loads((tmp_path / "processes" / "summary.json")
                                          .read_text())["tasks"]


def test_a_task_set_run_reruns_from_its_config_and_resumes(tmp_path, capsys):
    out = _train(tmp_path, "first")
    config = TrainConfig.from_json(json.loads((out / "config.json").read_text()))
    rerun = tmp_path / "rerun"
    Run.create(config, rerun, progress=False).train()
    assert np.array_equal(run_numbers(out)[0], run_numbers(rerun)[0])
    assert run_numbers(out)[1] == run_numbers(rerun)[1]
    # two iterations, then one more on --resume: the same as three at once
    part = _train(tmp_path, "part", "--iterations", "2")
    assert main(["train", "--out", str(part), "--resume", "--iterations", "3", "--quiet"]) == 0
    assert np.array_equal(run_numbers(out)[0], run_numbers(part)[0])
    assert run_numbers(out)[1] == run_numbers(part)[1]


@pytest.mark.parametrize("flags, message", [
    (["--tasks", "square4@3x3,square4"], "SHAPE@WORLD"),
    (["--tasks", "square4@3x3,nosuchshape@4x4"], "nosuchshape"),
    (["--tasks", "square4@3x3,benchmarks/shapes/square25.txt@4x4"], "fit"),
    (["--tasks", SPEC, "--task-shares", "1,2"], "2 shares for 3"),
    (["--tasks", SPEC, "--shape", "line2", "--world", "9x9"], "one of the tasks"),
])
def test_bad_task_sets_exit_2_with_one_line_from_the_cli(tmp_path, capsys, flags, message):
    code = main(["train", *flags, "--iterations", "1", "--quiet", "--out", str(tmp_path / "r")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "r" / "config.json").exists()


def test_a_long_mixed_estimate_goes_to_the_workers_share_by_share(monkeypatch):
    """Each task's estimate goes to the workers from its share of PARALLEL_MIN_STEPS on, so
    a mixed estimate is spread over them when the whole of it would be."""
    monkeypatch.setattr(parallel, "PARALLEL_MIN_STEPS", 1_000_000)
    task_set, _ = load_task_set(SPEC, ("square4", "3x3"), shares="1,1,2")
    mixer = TaskSetEstimator(task_set, 0.9, 5, None)
    assert [e.parallel_min for e in mixer.estimators] == [250_000, 250_000, 500_000]
