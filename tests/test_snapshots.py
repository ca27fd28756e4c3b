"""Held policies (``learn.snapshots``, ``eval.snapshot_at``): the policy a run would return
at a given training time, written by the run, and measured by ``benchmarks.held``."""

from __future__ import annotations

import argparse
import time
import types
from pathlib import Path

import numpy as np
import pytest
from conftest import StoppedClock

from benchmarks import held
from benchmarks.deeprl import Checkpoints
from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.exact import exact_steps
from shapeform.learn import run as runmod
from shapeform.learn.config import TrainConfig
from shapeform.learn.run import Run
from shapeform.learn.snapshots import Marks, parse_marks, read_snapshots, snapshot_path
from shapeform.policy import Policy, load_policy
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

pytestmark = pytest.mark.unit
ROOT = Path(__file__).resolve().parents[1]


def test_marks_are_positive_increasing_seconds_and_anything_else_is_refused():
    assert parse_marks("") == () and parse_marks(" 10, 30,60.5 ") == (10.0, 30.0, 60.5)
    for bad, says in (("3,2", "must increase"), ("0", "must be positive"),
                      ("-1", "below the least allowed"), ("10,abc", "snapshot_at"),
                      ("inf", "snapshot_at"), (",".join(map(str, range(1, 200))), "at most")):
        with pytest.raises(ShapeformError, match=says):
            parse_marks(bad)


def test_a_mark_gets_the_policy_held_before_it_and_the_budgets_marks_the_returned_one():
    written: dict[float, str] = {}
    marks = Marks((1.0, 2.0, 3.0, 5.0, 9.0), written.__setitem__, budget=5.0)
    marks.passed(1.5, lambda: None)           # nothing had finished by 1 s: no file
    marks.passed(2.5, lambda: "a")            # held before the step ending at 2.5
    marks.passed(6.0, lambda: "b")            # 3 s passed; 5 s is the budget's
    assert written == {2.0: "a", 3.0: "b"}
    marks.finish(lambda: "returned")
    assert written == {2.0: "a", 3.0: "b", 5.0: "returned", 9.0: "returned"}
    resumed = Marks((1.0, 2.0, 3.0), written.__setitem__, now=2.0)
    assert resumed.pending == [2.0, 3.0]      # a resumed run's marks before now were passed


def counting_clock(step: float = 0.5) -> types.SimpleNamespace:
    """A stand-in for ``time`` in ``learn.run``: each ``process_time`` call ``step`` later,
    so that every iteration takes exactly ``step`` CPU seconds of training."""
    ticks = {"n": 0}

    def process_time() -> float:
        ticks["n"] += 1  # an iteration reads it once before and once after
        return step * ticks["n"]

    return types.SimpleNamespace(perf_counter=time.perf_counter, process_time=process_time)


def config(**changes) -> TrainConfig:
    return TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": 5,
                                  "eval_episodes": 40, "final_eval_episodes": 100,
                                  "time_clock": "cpu", **changes})


def test_a_run_writes_the_policy_it_holds_at_each_mark_and_a_resumed_run_the_same(
        tmp_path, monkeypatch):
    # iteration k ends at k/2 CPU s: 1.2 s holds the best of iterations 1-2, 2.2 s of 1-4
    def train(out: Path, iterations: int, marks: str = "") -> Run:
        monkeypatch.setattr(runmod, "time", counting_clock())
        run = Run.create(config(iterations=iterations, snapshot_at=marks), out, progress=False)
        run.train()
        return run

    train(tmp_path / "two", 2)
    train(tmp_path / "four", 4)
    full = train(tmp_path / "six", 6, "1.2,2.2,100")
    assert [r["cpu_seconds"] for r in full.history] == [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
    files = read_snapshots(tmp_path / "six")
    assert list(files) == [1.2, 2.2, 100.0]
    expect = {1.2: "two", 2.2: "four", 100.0: "six"}
    for mark, folder in expect.items():
        assert np.array_equal(load_policy(files[mark]).theta,
                              load_policy(tmp_path / folder / "policy.npz").theta), mark
    # the same run stopped after 3 iterations, then resumed to 6: the same files
    train(tmp_path / "cut", 3, "1.2,2.2,100")
    monkeypatch.setattr(runmod, "time", counting_clock())
    Run.resume(tmp_path / "cut", {"iterations": 6}, progress=False).train()
    for mark in expect:
        assert np.array_equal(load_policy(snapshot_path(tmp_path / "cut", mark)).theta,
                              load_policy(files[mark]).theta), mark


def test_train_refuses_bad_marks_in_one_line_before_making_a_run(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--shape", "line2", "--snapshot-at", "30,10", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "snapshot_at '30,10': the times must increase" in err and err.count("\n") == 1
    assert not out.exists()


def test_ppo_checkpoints_hold_the_best_network_before_each_mark():
    task = make_task(load_world("5x5"), load_shape("line2"))
    args = argparse.Namespace(eval_episodes=40, eval_max_steps=10_000, clock="cpu",
                              at=[1.0, 2.0, 3.0, 5.0])
    points = Checkpoints(task, seed=3, seconds=5.0, args=args)
    uniform = Policy(theta=np.zeros((1, 6561, 5)), agents=2)
    good = load_policy(ROOT / "docs/reproduction/policies/line2-beta0.9-seed0.npz")
    points.clock = StoppedClock(1.5)
    points.record(lambda: uniform, dict, 100)
    points.clock = StoppedClock(3.2)
    points.record(lambda: good, dict, 200)
    assert points.held == {2.0: uniform, 3.0: uniform}  # 1 s: no checkpoint yet
    points.marks.finish(lambda: points.best_policy)
    assert points.held[5.0] is good and points.best_policy is good


def test_the_held_measure_is_exact_where_the_chain_builds_else_the_same_starts(tmp_path):
    policy = load_policy(ROOT / "docs/reproduction/policies/line2-beta0.9-seed0.npz")
    line2 = make_task(load_world("5x5"), load_shape("line2"))
    path = tmp_path / "held.npz"
    path.write_bytes((ROOT / "docs/reproduction/policies/line2-beta0.9-seed0.npz").read_bytes())
    exact = held.Measure(line2, 100, 10_000)
    assert exact.label == "exact" and exact(path) == exact_steps(line2, policy)
    sampled = held.Measure(line2, 100, 10_000)
    sampled.chain = None  # as a task too large for the exact chain is measured
    assert sampled(path) == steps_to_goal(line2, policy, 100, held.SEED, 10_000).mean
    assert sampled.label == f"100 starts (seed {held.SEED})"


def test_the_held_table_compares_the_means_at_every_time(capsys):
    curves = {("line2", "gpomdp"): [[3.20, 3.17], [3.18, 3.16]],
              ("line2", "ppo-puffer"): [[float("nan"), 3.165], [3.30, 3.17]]}
    found = held.report(curves, {"line2": "exact"}, ["line2"], ["gpomdp", "ppo-puffer"],
                        [10.0, 900.0], ("ppo-puffer",))
    printed = capsys.readouterr().out
    assert "| line2 | gpomdp | exact | 2 | 3.1900 | 3.1650 |" in printed
    assert "| line2 | ppo-puffer | exact | 2 | - | 3.1675 |" in printed
    assert "| line2 | gpomdp <= ppo-puffer | | | yes | yes |" in printed
    assert found["line2 gpomdp"]["per_seed"] == [[3.20, 3.17], [3.18, 3.16]]
    assert found["line2 ppo-puffer"]["mean"] == [None, 3.1675]
