"""Tables I-II (`shapeform study table1`), end to end on a tiny budget, as a user types it:
the run folders and the report written, a second run reusing the runs, the report's
numbers those of the run folders' summaries."""

from __future__ import annotations

import json

import pytest
from conftest import run_numbers, share_limits

from shapeform.cli import main
from shapeform.exact import exact_steps
from shapeform.learn import rundir
from shapeform.policy import load_policy
from shapeform.studies.limits import RESTARTS
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

TINY = ["--rows", "line2", "--seeds", "0", "1", "--time-scale", "0.01",
        "--before-episodes", "20",
        "--set", "iterations=1", "eval_episodes=20", "final_eval_episodes=20"]
SETTING = "iterations=1-eval_episodes=20-final_eval_episodes=20"


@pytest.fixture(scope="module")
def table(tmp_path_factory, line2_limits):
    out = tmp_path_factory.mktemp("table1")
    share_limits(line2_limits, out)           # the row's limit, computed once a session
    assert main(["study", "table1", "--out", str(out), *TINY]) == 0
    return out


def _summaries(out):
    return {seed: rundir.read_summary(out / SETTING / f"line2-seed{seed}") for seed in (0, 1)}


def test_trains_each_seed_into_its_run_folder_and_writes_the_report(table):
    for seed in (0, 1):
        folder = table / SETTING / f"line2-seed{seed}"
        assert rundir.is_finished(folder)
        config = rundir.read_config(folder)
        assert (config.shape, config.world, config.seed) == ("line2", "5x5", seed)
        assert config.iterations == 1 and config.time_limit == pytest.approx(0.3)
        assert config.eval.final_episodes == 20
    assert (table / "table1.md").is_file() and (table / "table1.json").is_file()
    runs = json.loads((table / "table1.json").read_text())["runs"]
    assert [(r["shape"], r["seed"], r["reused"]) for r in runs] == [
        ("line2", 0, False), ("line2", 1, False)]
    assert runs[0]["before"]["episodes"] == 20 and runs[0]["before"]["mean"] > 0


def test_the_report_gives_the_run_folders_numbers(table, capsys):
    summaries = _summaries(table)
    afters = [summaries[s]["steps_to_goal_mean"] for s in (0, 1)]
    groups = json.loads((table / "table1.json").read_text())["groups"]
    assert len(groups) == 1
    group = groups[0]
    assert group["shape"] == "line2" and group["time_limit"] == pytest.approx(0.3)
    assert [r["seed"] for r in group["runs"]] == [0, 1]
    assert [r["after"] for r in group["runs"]] == afters
    assert [r["trained"] for r in group["runs"]] == [
        summaries[s]["wall_seconds"] for s in (0, 1)]
    assert group["mean"] == pytest.approx(sum(afters) / 2)
    assert group["worst"] == max(afters)
    line = next(x for x in (table / "table1.md").read_text().splitlines()
                if x.startswith("| line2 5x5"))
    assert f"| {afters[0]:.2f} / {afters[1]:.2f} |" in line
    assert f"| {sum(afters) / 2:.2f} | {max(afters):.2f} |" in line
    assert "iterations 1" in line and "0.3 s" in line
    capsys.readouterr()
    assert main(["study", "table1", "--report", str(table)]) == 0
    assert capsys.readouterr().out == (table / "table1.md").read_text()


def test_the_report_sets_each_run_beside_the_exact_limit(table):
    """line2 in 5x5 fits the exact chain: the row's limit is the best memoryless shared
    table found, whose policy file (kept in DIR/limits) has that exact value, below the
    uniform policy's; the report's gap is the mean's distance above it."""
    group = json.loads((table / "table1.json").read_text())["groups"][0]
    best = group["limit"]
    assert best["shared"] and best["restarts"] == RESTARTS and best["value"] <= best["median"]
    task = make_task(load_world("5x5"), load_shape("line2"))
    policy = load_policy(table / "limits" / "limit-line2-5x5-shared.npz")
    assert exact_steps(task, policy) == pytest.approx(best["value"], rel=1e-9)
    assert best["value"] < exact_steps(task) / 5
    line = next(x for x in (table / "table1.md").read_text().splitlines()
                if x.startswith("| line2 5x5"))
    above = 100 * (group["mean"] / best["value"] - 1)
    assert f"| {best['value']:.3f} (shared) | {above:+.1f} % /" in line


def test_running_again_reuses_the_runs(table, capsys):
    before = _summaries(table)
    assert main(["study", "table1", "--out", str(table), *TINY]) == 0
    assert _summaries(table) == before
    printed = capsys.readouterr().out
    assert printed.count("(reused)") == 2
    untrained = json.loads((table / "table1.json").read_text())["runs"][0]["before"]
    assert f"before {untrained['mean']:,.1f} (20 starts)" in printed   # each run's line
    runs = json.loads((table / "table1.json").read_text())["runs"]
    assert all(r["reused"] for r in runs)


@pytest.mark.parametrize("extra, message", [
    (["--set", "iterations=many"], "iterations: 'many' is not a whole number"),
    (["--set", "nosuchfield=1"], "nosuchfield"),
    (["--set", "seed=3"], "seed is set by the table"),
    (["--beta", "1.5"], "beta must be in [0, 1)"),
    (["--time-scale", "0.02"], "holds a run with another configuration"),
])
def test_bad_input_exits_2_with_one_line(table, capsys, extra, message):
    capsys.readouterr()
    argv = ["study", "table1", "--out", str(table), *TINY, *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("argv, message", [
    (["study", "table1", "--rows", "line2"], "--out DIR is required"),
    (["study", "table1", "--report", "no/such/folder"], "no such folder"),
])
def test_bad_folders_exit_2_with_one_line(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_report_of_a_folder_without_runs(tmp_path, capsys):
    assert main(["study", "table1", "--report", str(tmp_path)]) == 2
    assert "no finished Table I runs" in capsys.readouterr().err


def test_runs_at_once_on_processes_train_the_same_runs(table, tmp_path, capsys, line2_limits):
    """``--runs-at-once --backend processes``: the runs trained one per worker are the
    runs trained one after another (iteration-limited: the same numbers)."""
    out = tmp_path / "at-once"
    share_limits(line2_limits, out)           # the report's limit is not what is tested
    assert main(["study", "table1", "--out", str(out), *TINY, "--runs-at-once",
                 "--backend", "processes", "--workers", "2"]) == 0
    assert "line2 seed 1: trained" in capsys.readouterr().out
    for seed in (0, 1):
        (a, rows_a), (b, rows_b) = (run_numbers(root / SETTING / f"line2-seed{seed}")
                                    for root in (table, out))
        assert (a == b).all()
        assert rows_a == rows_b
