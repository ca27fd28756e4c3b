"""``shapeform sweep``: a grid of runs into run folders and results.csv, on any backend;
an interrupted sweep resumes without redoing its finished runs."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.learn.sweep import load_sweep, run_name, run_sweep
from shapeform.parallel import SerialExecutor, make_executor

SWEEP = """
[grid]
shape = ["line2"]
seed = [0, 1]
shared_policy = [false, true]

[config]
world = "5x5"
iterations = 2
eval_episodes = 50
final_eval_episodes = 100
eval_max_steps = 100000
"""
NAMES = ["line2_s0_own", "line2_s0_shared", "line2_s1_own", "line2_s1_shared"]


@pytest.fixture
def sweep_file(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    return path


def _results(out):
    with open(out / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_grid_is_every_combination_with_readable_names(sweep_file):
    runs = load_sweep(sweep_file).runs()
    assert [name for name, _ in runs] == NAMES
    assert [(c.seed, c.gpomdp.shared_policy, c.world, c.iterations) for _, c in runs] == [
        (0, False, "5x5", 2), (0, True, "5x5", 2), (1, False, "5x5", 2), (1, True, "5x5", 2)]
    assert run_name({"shape": "line4", "beta": 0.95, "method": "hql"}) == "line4_b0.95_hql"


@pytest.mark.parametrize("text", [
    "[grid]\nshape = ['line2']\ncolour = ['red']\n",
    "[grid]\nshape = ['line2']\n[config]\nshape = 'line4'\n",
    "[grid]\nseed = [1]\n",
    "[grid]\nshape = ['line2']\nbeta = [1.5]\n",
    "[grid\n",
    "[grid]\nshape = ['line2']\n[config]\nbackend = 'ray'\n",
])
def test_bad_sweep_files_are_refused_in_one_line(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ShapeformError):
        load_sweep(path)


def test_an_interrupted_sweep_resumes_without_redoing_finished_runs(tmp_path, sweep_file):
    out = tmp_path / "out"
    sweep = load_sweep(sweep_file)

    class Stop(Exception):
        pass

    def stop_after_two(text):
        if text.startswith("[2/"):
            raise Stop

    with pytest.raises(Stop):
        run_sweep(sweep, out, SerialExecutor(), log=stop_after_two)
    assert [row["run"] for row in _results(out)] == NAMES[:2]
    stamps = {n: (out / n / "summary.json").stat().st_mtime_ns for n in NAMES[:2]}
    # the third run was started and cut short: it has a folder but no summary
    (out / NAMES[2]).mkdir()
    (out / NAMES[2] / "config.json").write_text(
        json.dumps(sweep.runs()[2][1].to_json()))
    lines: list[str] = []
    summaries = run_sweep(sweep, out, SerialExecutor(), log=lines.append)
    assert lines[0].endswith("4 runs, 2 finished before, 2 to run on serial (1 workers)")
    assert len(lines) == 3 and set(summaries) == set(NAMES)
    assert {n: (out / n / "summary.json").stat().st_mtime_ns for n in NAMES[:2]} == stamps
    assert [row["run"] for row in _results(out)] == NAMES
    # a folder holding a run of another configuration is refused
    other = sweep_file.read_text().replace("iterations = 2", "iterations = 3")
    sweep_file.write_text(other)
    with pytest.raises(ShapeformError):
        run_sweep(load_sweep(sweep_file), out, SerialExecutor(), log=lines.append)


def test_sweep_command_lists_and_runs(tmp_path, sweep_file, capsys):
    out = tmp_path / "cli"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--dry-run"]) == 0
    assert capsys.readouterr().out.count("to do") == 4
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet",
                 "--backend", "processes", "--workers", "2"]) == 0
    assert len(_results(out)) == 4
    assert main(["sweep", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2


@pytest.mark.ray
def test_a_tiny_sweep_on_a_local_ray_instance(tmp_path, sweep_file):
    ray = pytest.importorskip("ray")
    # "local": a new instance even if a stale /tmp/ray/ray_current_cluster names another
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        with make_executor("ray") as executor:
            assert executor.workers == 2
            run_sweep(load_sweep(sweep_file), tmp_path / "ray", executor, log=lambda t: None)
        assert ray.is_initialized()
    finally:
        ray.shutdown()
    run_sweep(load_sweep(sweep_file), tmp_path / "serial", SerialExecutor(), log=lambda t: None)
    ray_rows, serial_rows = _results(tmp_path / "ray"), _results(tmp_path / "serial")
    assert [r["run"] for r in ray_rows] == NAMES
    for a, b in zip(ray_rows, serial_rows):
        assert a["steps_to_goal_mean"] == b["steps_to_goal_mean"]
        assert a["simulated_steps"] == b["simulated_steps"]
    for name in NAMES:
        with np.load(tmp_path / "ray" / name / "policy.npz") as x, \
                np.load(tmp_path / "serial" / name / "policy.npz") as y:
            assert np.array_equal(x["theta"], y["theta"])
