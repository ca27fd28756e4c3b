"""``shapeform reevaluate``, ``current-policy`` and ``replay-curriculum`` (once scripts under
benchmarks/), and ``--method magradascent``."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

from shapeform.cli import main
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.learn.settings_file import tomllib
from shapeform.policy import load_policy

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).resolve().parent / "fixtures"


def test_current_policy_writes_the_last_iterate(tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(FIXTURES / "v0.1-gpomdp", run)
    out = tmp_path / "current.npz"
    assert main(["current-policy", str(run), str(out)]) == 0
    assert "iteration" in capsys.readouterr().out
    theta = rundir.read_checkpoint(run)["learner_theta"]
    current, best = load_policy(out), load_policy(run / rundir.POLICY)
    assert np.array_equal(current.theta[0], theta[0])
    assert (current.shape_name, current.world_name) == (best.shape_name, best.world_name)


def test_current_policy_refuses_a_folder_without_a_checkpoint(tmp_path, capsys):
    assert main(["current-policy", str(tmp_path), str(tmp_path / "x.npz")]) == 2
    assert "shapeform: error:" in capsys.readouterr().err


def test_replay_curriculum_names_every_stage_with_its_iterations(tmp_path, capsys):
    out = tmp_path / "replay.toml"
    folder = ROOT / "docs" / "large-groups" / "run"
    assert main(["replay-curriculum", str(folder), str(out)]) == 0
    stages = tomllib.loads(out.read_text(encoding="utf-8"))["stage"]
    with open(folder / "stages.csv", newline="") as handle:
        done = [int(r["iterations"]) for r in csv.DictReader(handle)]
    assert [s["iterations"] for s in stages] == done
    assert all(s.get("time_limit", 0.0) == 0.0 for s in stages)


def test_reevaluate_compares_each_row_with_new_starts(tmp_path, capsys):
    shutil.copy(ROOT / "docs" / "square4-policy.npz", tmp_path / "p.npz")
    with open(tmp_path / "table1.csv", "w", newline="") as handle:
        w = csv.writer(handle)
        w.writerow(["policy", "after_mean", "after_sem", "max_steps"])
        w.writerow(["p.npz", "7.0", "0.2", "100000"])
    assert main(["reevaluate", str(tmp_path), "--episodes", "50", "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert "p.npz" in printed and "50 new starts" in printed and "of 1 within" in printed
    assert main(["reevaluate", str(tmp_path / "none")]) == 2


def test_method_magradascent_is_gpomdp_by_its_learners_name():
    named = TrainConfig.from_flat({"method": "magradascent", "shape": "square4"})
    assert named == TrainConfig.from_flat({"method": "gpomdp", "shape": "square4"})
    assert named.to_json()["method"] == "gpomdp"  # run folders read the same


def test_eval_of_a_policy_for_another_shape_compiles_one_task(monkeypatch, capsys):
    """``eval --policy FILE --shape S``: the policy's world is read from the file, not
    compiled to a task first (issue 22, point 5)."""
    from shapeform import policy as policy_module
    from shapeform.cli import common

    compiled = []
    for module in (common, policy_module):
        real = module.make_task
        monkeypatch.setattr(module, "make_task",
                            lambda *a, real=real, **k: compiled.append(1) or real(*a, **k))
    assert main(["eval", "--policy", str(ROOT / "docs" / "square4-policy.npz"), "--shape",
                 "square4", "--episodes", "20", "--json"]) == 0
    assert len(compiled) == 1 and '"episodes": 20' in capsys.readouterr().out
