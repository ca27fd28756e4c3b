"""``shapeform train --curriculum``: stages in turn, each from the policy of the one before,
one run folder each, the whole curriculum saved, resumable, and refused when it is bad."""

from __future__ import annotations

import csv
import json
import shutil
import time

import numpy as np
import pytest
from conftest import TIMING_COLUMNS, run_numbers

from shapeform import parallel
from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.learn.curriculum import load_curriculum, run_curriculum
from shapeform.parallel import ProcessExecutor
from shapeform.policy import load_policy

POLICY = rundir.POLICY
CURRICULUM = """
[config]
shape = "line2"
seed = 3
eval_episodes = 50
final_eval_episodes = 100
eval_max_steps = 100000

[[stage]]
name = "small"
world = "3x3"
iterations = 2

[[stage]]
name = "near"
world = "5x5"
near_goal = 1
iterations = 2

[[stage]]
name = "big"
world = "5x5"
iterations = 2
"""
FOLDERS = ["01-small", "02-near", "03-big"]


@pytest.fixture
def curriculum_file(tmp_path):
    path = tmp_path / "curriculum.toml"
    path.write_text(CURRICULUM)
    return path


def _stages(out):
    with open(out / "stages.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def test_stages_chain_their_policies_and_the_curriculum_is_saved(curriculum_file, tmp_path):
    out = tmp_path / "c"
    curriculum = load_curriculum(curriculum_file)
    summaries = run_curriculum(curriculum, out, log=lambda *_: None)
    assert [s["world"] for s in summaries] == ["3x3", "5x5", "5x5"]
    configs = [rundir.read_config(out / f) for f in FOLDERS]
    assert configs[0].gpomdp.init_policy == ""
    assert configs[1].gpomdp.init_policy == str(out / "01-small" / rundir.POLICY)
    assert configs[2].gpomdp.init_policy == str(out / "02-near" / rundir.POLICY)
    assert [c.near_goal for c in configs] == [0, 1, 0]
    saved = json.loads((out / "curriculum.json").read_text())
    assert [s["folder"] for s in saved["stages"]] == FOLDERS
    assert saved["stages"][1]["config"] == configs[1].to_json()
    rows = _stages(out)
    assert [r["stage"] for r in rows] == FOLDERS
    total = sum(float(s["wall_seconds"]) for s in summaries)
    assert float(rows[-1]["total_wall_seconds"]) == pytest.approx(total, abs=1e-2)
    final = load_policy(out / rundir.POLICY)
    np.testing.assert_array_equal(final.theta, load_policy(out / "03-big" / POLICY).theta)
    assert final.world_name == "5x5" and final.shape_ascii


def test_an_interrupted_curriculum_resumes_with_the_same_numbers(curriculum_file, tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    curriculum = load_curriculum(curriculum_file)
    run_curriculum(curriculum, whole, log=lambda *_: None)
    run_curriculum(curriculum, cut, log=lambda *_: None)
    # as if killed during stage 2's final evaluation: drop what came after
    (cut / "02-near" / "summary.json").unlink()
    shutil.rmtree(cut / "03-big")
    (cut / "stages.csv").unlink()
    lines = []
    run_curriculum(curriculum, cut, log=lines.append)
    assert "reused" in lines[0] and "reused" not in lines[2]
    # folder names differ, so compare the tables and the histories' numbers
    for folder in FOLDERS:
        a, b = load_policy(whole / folder / POLICY), load_policy(cut / folder / POLICY)
        np.testing.assert_array_equal(a.theta, b.theta)
    again = []
    run_curriculum(curriculum, cut, log=again.append)
    assert all("reused" in line for line in again)


def test_the_cli_trains_a_curriculum_and_refuses_another_in_its_folder(curriculum_file,
                                                                      tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["train", "--curriculum", str(curriculum_file), "--out", str(out),
                 "--quiet"]) == 0
    assert "3 stages" in capsys.readouterr().out
    other = tmp_path / "other.toml"
    other.write_text(CURRICULUM.replace("seed = 3", "seed = 4"))
    assert main(["train", "--curriculum", str(other), "--out", str(out), "--quiet"]) == 2
    assert "another curriculum" in capsys.readouterr().err
    assert main(["train", "--curriculum", str(curriculum_file), "--out", str(out),
                 "--seed", "1"]) == 2
    assert "--seed" in capsys.readouterr().err


TWO = "[config]\nshape = 'line2'\nworld = '5x5'\n[[stage]]\n"


@pytest.mark.parametrize("text, message", [
    ("[config]\nshape = 'line2'\n", "no stages"),
    ("[[stage]]\nworld = '5x5'\n", "no shape"),
    ("[[stage]]\nshape = 'line2'\nworld = '5x5'\ncolour = 1\n", "unknown fields"),
    ("[[stage]]\nshape = 'line2'\nworld = '5x5'\nmethod = 'hql'\n", "gpomdp"),
    (TWO + "name = 'a'\n[[stage]]\nname = 'a'\n", "unique"),
    (TWO + "[[stage]]\ninit_policy = 'x.npz'\n", "only the first"),
    ("[[stage\n", "not valid TOML"),
    ("[grid]\nshape = 'line2'\n", "unknown tables"),
])
def test_bad_curricula_are_refused_in_one_line(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ShapeformError, match=message):
        load_curriculum(path)


def same_numbers(a, b) -> bool:
    """Two finished runs' tables, history rows and final evaluations agree (but for
    timing)."""
    (theta_a, history_a), (theta_b, history_b) = run_numbers(a), run_numbers(b)
    keys = ("steps_to_goal_mean", "steps_to_goal_sem", "censored", "iterations")
    summary_a, summary_b = rundir.read_summary(a), rundir.read_summary(b)
    return (np.array_equal(theta_a, theta_b) and history_a == history_b
            and [summary_a[k] for k in keys] == [summary_b[k] for k in keys])


class CountedPool(ProcessExecutor):
    """Two worker processes that count the items they were given."""

    def __init__(self) -> None:
        super().__init__(2)
        self.items = 0

    def map(self, fn, items, on_result=None):
        items = list(items)
        self.items += len(items)
        return super().map(fn, items, on_result)


def test_a_curriculum_on_two_workers_is_the_serial_one(tmp_path, monkeypatch):
    """The default chains: the estimates and evaluations run on the workers (every one of
    them: ``PARALLEL_MIN_STEPS`` lowered), with the serial numbers; the execution settings
    are recorded in every stage's ``config.json``, and a stage resumed with others records
    those, with the same numbers again."""
    monkeypatch.setattr(parallel, "PARALLEL_MIN_STEPS", 0)
    text = CURRICULUM.replace("eval_max_steps = 100000", "eval_max_steps = 100000\n"
                              "t_min = 200000\nchain_min = 20000")
    path = tmp_path / "chains.toml"
    path.write_text(text)
    curriculum = load_curriculum(path)
    run_curriculum(curriculum, tmp_path / "serial", log=lambda *_: None)
    pool = tmp_path / "pool"
    with CountedPool() as workers:
        while not workers.ready():      # warm: cold workers are passed over
            time.sleep(0.02)
        run_curriculum(curriculum, pool, workers, log=lambda *_: None,
                       execution={"backend": "processes", "workers": 2})
    assert workers.items > 0
    for folder in FOLDERS:
        assert same_numbers(tmp_path / "serial" / folder, pool / folder)
        config = rundir.read_config(pool / folder)
        assert (config.backend, config.workers) == ("processes", 2)
    (pool / FOLDERS[-1] / rundir.SUMMARY).unlink()      # the last stage: unfinished
    run_curriculum(curriculum, pool, log=lambda *_: None,
                   execution={"backend": "serial", "workers": 0})
    assert rundir.read_config(pool / FOLDERS[-1]).backend == "serial"
    assert rundir.read_config(pool / FOLDERS[0]).backend == "processes"   # reused
    assert same_numbers(tmp_path / "serial" / FOLDERS[-1], pool / FOLDERS[-1])
    with pytest.raises(ShapeformError, match="not execution settings: seed"):
        run_curriculum(curriculum, pool, execution={"seed": 1})


def test_a_curriculum_and_a_run_resume_from_another_working_directory(tmp_path, monkeypatch):
    """The shape file, the first stage's initial policy and the output folder named
    relative to one directory; the shape file then gone and the command given from
    another directory with absolute paths: the finished stage is reused, the missing one
    trained from the recorded art and policy, with the numbers of the first run."""
    home, other = tmp_path / "home", tmp_path / "other"
    (home / "shapes").mkdir(parents=True)
    other.mkdir()
    (home / "shapes" / "pair.txt").write_text("oo\n")
    monkeypatch.chdir(home)
    assert main(["train", "--shape", "line2", "--world", "3x3", "--iterations", "1",
                 "--eval-episodes", "20", "--final-eval-episodes", "20", "--quiet",
                 "--out", "start"]) == 0
    text = CURRICULUM.replace('shape = "line2"', 'shape = "shapes/pair.txt"\n'
                              'init_policy = "start/policy.npz"')
    (home / "c.toml").write_text(text)
    run_curriculum(load_curriculum("c.toml"), "out")
    config = json.loads((home / "out" / FOLDERS[1] / rundir.CONFIG).read_text())
    assert config["sources"]["shape_ascii"] == "oo"
    assert config["sources"]["init_policy_from_run"] == "../01-small/policy.npz"
    first = [rundir.read_history(home / "out" / f) for f in FOLDERS]
    shutil.rmtree(home / "out" / FOLDERS[2])
    (home / "shapes" / "pair.txt").unlink()
    monkeypatch.chdir(other)
    summaries = run_curriculum(load_curriculum(home / "c.toml"), home / "out")
    assert len(summaries) == 3
    again = [rundir.read_history(home / "out" / f) for f in FOLDERS]
    keys = [k for k in first[2][0] if k not in TIMING_COLUMNS]
    assert [[r[k] for k in keys] for r in again[2]] == [[r[k] for k in keys] for r in first[2]]
    assert again[:2] == first[:2]                           # reused, not retrained
    # a run resumed from here: its shape from config.json, its initial policy by digest
    stage = home / "out" / FOLDERS[0]
    shutil.copytree(stage, other / "copy")
    shutil.rmtree(other / "copy" / "start", ignore_errors=True)
    (home / "start").rename(home / "moved")                 # the named file is gone ...
    with pytest.raises(ShapeformError, match="initial policy start/policy.npz"):
        main_resume(other / "copy", 3)
    shutil.copytree(home / "moved", tmp_path / "start")     # ... found from the run folder
    assert main_resume(other / "copy", 3) == 0
    rows = rundir.read_history(other / "copy")
    assert [r["iteration"] for r in rows] == [1, 2, 3]


def main_resume(folder, iterations):
    from shapeform.learn.run import Run

    return 0 if Run.resume(folder, {"iterations": iterations}, progress=False).train() else 1


def test_a_world_set_run_resumes_from_another_directory_without_its_files(tmp_path,
                                                                          monkeypatch):
    """A run over a folder of world files, its shape a file too: resumed from elsewhere
    once both are gone, from config.json's recorded worlds, with the uninterrupted run's
    numbers."""
    home, other = tmp_path / "home", tmp_path / "other"
    (home / "worlds").mkdir(parents=True)
    other.mkdir()
    (home / "worlds" / "a.txt").write_text("....\n.#..\n....\n")
    (home / "worlds" / "b.txt").write_text(".....\n.....\n..#..\n")
    (home / "pair.txt").write_text("oo\n")
    monkeypatch.chdir(home)
    argv = ["train", "--shape", "pair.txt", "--world", "4x4", "--worlds", "worlds",
            "--seed", "2", "--eval-episodes", "20", "--final-eval-episodes", "20",
            "--chains", "2", "--quiet"]
    assert main([*argv, "--iterations", "3", "--out", "whole"]) == 0
    assert main([*argv, "--iterations", "1", "--out", "part"]) == 0
    sources = json.loads((home / "part" / rundir.CONFIG).read_text())["sources"]
    assert [name for name, _ in json.loads(sources["worlds"])] == ["worlds/a.txt",
                                                                   "worlds/b.txt"]
    shutil.rmtree(home / "worlds")
    (home / "pair.txt").unlink()
    monkeypatch.chdir(other)
    assert main(["train", "--out", str(home / "part"), "--resume", "--iterations", "3",
                 "--quiet"]) == 0
    whole, part = (rundir.read_history(home / f) for f in ("whole", "part"))
    keys = [k for k in whole[0] if k not in TIMING_COLUMNS]
    assert [[r[k] for k in keys] for r in part] == [[r[k] for k in keys] for r in whole]
