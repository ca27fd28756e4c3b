"""The warm-up (``shapeform.learn.warmup``): a run's kernels are compiled before its
training clock starts, every one of them, without changing a number of the run, and its
seconds are recorded."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
import types

import pytest
from conftest import run_numbers

from shapeform.learn import run as runmod
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.learn.curriculum import load_curriculum, run_curriculum
from shapeform.learn.run import Run, train

BASE = {"shape": "line2", "world": "5x5", "seed": 3, "iterations": 3, "eval_episodes": 50,
        "final_eval_episodes": 100, "eval_max_steps": 10_000, "hql_chunk": 5000}
CASES = {"gpomdp": {}, "gpomdp-perturbed": {"slip": 0.1, "sensor_miss": 0.05, "eval_hold": 2},
         "hql": {"method": "hql"}, "hql-per-step": {"method": "hql", "reward": "per-step",
                                                    "reset_after": 40}}


def _config(**changes) -> TrainConfig:
    return TrainConfig.from_flat({**BASE, **changes})


def _no_warm_up(self: Run) -> float:
    self.warmup_seconds = 0.0
    return 0.0


@pytest.mark.parametrize("case", CASES)
def test_a_warmed_up_run_gives_the_numbers_of_one_not_warmed_up(tmp_path, monkeypatch, case):
    """The same seeded run with and without the warm-up: the same policy and history (the
    time columns apart), so the warm-up draws no stream of the run and changes nothing."""
    config = _config(**CASES[case])
    warmed = train(config, tmp_path / "warmed")
    with monkeypatch.context() as patch:
        patch.setattr(Run, "warm_up", _no_warm_up)
        cold = train(config, tmp_path / "cold")
    (theta_w, rows_w), (theta_c, rows_c) = (run_numbers(tmp_path / name)
                                            for name in ("warmed", "cold"))
    assert (theta_w == theta_c).all() and rows_w == rows_c
    assert warmed["steps_to_goal_mean"] == cold["steps_to_goal_mean"]
    assert warmed["warmup_seconds"] > 0 and cold["warmup_seconds"] == 0


def test_the_warm_up_comes_before_the_training_clock_starts(tmp_path, monkeypatch):
    """The order of events in a run: the learner's warm-up, then the first reading of the
    training clock (``Run.step``'s), and no warm-up again in that process; its seconds go
    to summary.json and events.log."""
    log: list[str] = []

    def clock(real):
        def read() -> float:
            log.append(f"clock in {sys._getframe(1).f_code.co_name}")
            return real()
        return read

    monkeypatch.setattr(runmod, "time", types.SimpleNamespace(
        perf_counter=clock(time.perf_counter), process_time=clock(time.process_time)))
    run = Run.create(_config(), tmp_path / "run", progress=False)
    learner_warm_up = run.learner.warm_up
    monkeypatch.setattr(run.learner, "warm_up",
                        lambda: (log.append("learner warm-up"), learner_warm_up())[-1])
    summary = run.train()
    assert log.count("learner warm-up") == 1
    assert log.index("learner warm-up") < log.index("clock in step")
    assert summary["warmup_seconds"] == run.warmup_seconds > 0
    assert summary["warmup_cpu_seconds"] >= 0
    events = (tmp_path / "run" / rundir.EVENTS).read_text()
    assert events.startswith("iteration 0: warm-up: kernels compiled or loaded in ")


def test_a_resumed_run_and_every_curriculum_stage_warm_up(tmp_path):
    """A warm-up per process a run trains in (a resumed run's clock starts again in a new
    process, its kernels cold) and per curriculum stage (each stage a run)."""
    out = tmp_path / "run"
    train(_config(iterations=1), out)
    Run.resume(out, {"iterations": 2}, progress=False).train()
    lines = (out / rundir.EVENTS).read_text().splitlines()
    assert [line.split(":")[0] for line in lines if "warm-up" in line] == \
        ["iteration 0", "iteration 1"]
    toml = tmp_path / "curriculum.toml"
    toml.write_text(textwrap.dedent("""
        [config]
        shape = "line2"
        eval_episodes = 20
        final_eval_episodes = 20
        [[stage]]
        name = "small"
        world = "3x3"
        iterations = 1
        [[stage]]
        name = "big"
        world = "5x5"
        iterations = 1
        """))
    run_curriculum(load_curriculum(toml), tmp_path / "curriculum", log=lambda _: None)
    for stage in ("01-small", "02-big"):
        folder = tmp_path / "curriculum" / stage
        assert "warm-up" in (folder / rundir.EVENTS).read_text()
        assert json.loads((folder / rundir.SUMMARY).read_text())["warmup_seconds"] > 0


PROBE = """
import json, sys, tempfile
from numba.core.dispatcher import Dispatcher
from shapeform.learn.config import TrainConfig
from shapeform.learn.run import Run

calls = []
compile_for_args = Dispatcher._compile_for_args
def recorded(self, *args, **kwargs):  # a call with new argument types: compile or load
    calls.append(self.py_func.__name__)
    return compile_for_args(self, *args, **kwargs)
Dispatcher._compile_for_args = recorded
found = {}
for name, flat in json.loads(sys.argv[1]).items():
    run = Run.create(TrainConfig.from_flat(flat), tempfile.mkdtemp() + "/run", progress=False)
    run.warm_up()
    calls.clear()
    run.train()
    found[name] = list(calls)
print(json.dumps(found))
"""


def test_after_the_warm_up_no_kernel_is_compiled_or_loaded(tmp_path):
    """In a fresh process (its kernels not yet compiled or loaded), a run of each kind
    after its warm-up calls no kernel with argument types not seen before: training and
    evaluation pay no compilation and no cache load."""
    cases = {name: {**BASE, "iterations": 2, **flat} for name, flat in CASES.items()}
    cases["tasks"] = {**BASE, "iterations": 2, "tasks": "line2@5x5,square4@4x4"}
    done = subprocess.run([sys.executable, "-c", PROBE, json.dumps(cases)], cwd=tmp_path,
                          capture_output=True, text=True, check=True)
    found = json.loads(done.stdout.splitlines()[-1])
    assert found == {name: [] for name in cases}
