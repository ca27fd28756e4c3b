"""The finals (``learn.finals``): a pool of the lowest stalls, a trial of each, the best one
held to the end with growing estimates, its checkpoint, and ``select_by final``."""

from __future__ import annotations

import numpy as np
import pytest

from shapeform.errors import ShapeformError
from shapeform.learn import run as runmod
from shapeform.learn.ascent import MaGradAscent
from shapeform.learn.config import TrainConfig
from shapeform.learn.finals import EXPLORING, HELD, TRIALS, Finals
from shapeform.policy import load_policy

FINALS = {"finalists": 2, "polish_after": 3, "restart_patience": 2, "polish_range": 8.0,
          "final_trial": 2, "final_steps": 3_000, "final_growth": 2.0, "estimate_steps": 0,
          "t_min": 1_000, "goals_per_estimate": 50.0, "theta_range": 4.0}


def _config(**flat) -> TrainConfig:
    return TrainConfig.from_flat({"shape": "line2", "world": "3x3", "seed": 2, **flat})


@pytest.mark.unit
def test_the_pool_keeps_the_lowest_stalls_in_order():
    finals = Finals(_config(**FINALS).gpomdp)
    for value in (5.0, 3.0, 4.0, float("nan"), 3.0, 6.0):
        finals.offer(value, np.full((1, 2, 5), value))
    assert finals.stalls == [3.0, 3.0]
    assert [float(t[0, 0, 0]) for t in finals.pool] == [3.0, 3.0]
    assert not Finals(TrainConfig().gpomdp).on and TrainConfig().gpomdp.finalists == 0


@pytest.mark.unit
def test_the_finals_try_each_finalist_then_hold_the_best_with_growing_estimates():
    """Exploring until polish_after ascents stalled, a trial of final_trial iterations per
    finalist (T final_steps, range polish_range), then the held ascent (T doubling here),
    never restarted; the checkpoint resumes it to the same numbers."""
    config = _config(**FINALS)
    task = runmod.task_of(config)
    learner = MaGradAscent(task, config)
    stages, steps = [], []
    while len(stages) < 200 and stages.count(HELD) < 3:
        row = learner.iterate()
        stages.append(int(row["finals"]))
        steps.append(row["estimate_steps"])
    assert stages.count(HELD) == 3, stages
    first = stages.index(TRIALS)
    assert learner.restarts.restarts == config.gpomdp.polish_after - 1
    assert stages[first:first + 4] == [TRIALS] * 4 and stages[first + 4] == HELD
    assert steps[first:first + 4] == [3_000.0] * 4
    assert steps[first + 4:] == [3_000.0, 6_000.0, 12_000.0]
    assert len(learner.finals.scores) == 2 and learner.finals.best is not None
    assert sum("scores" in e for e in learner.events) == 2
    assert any("held to the end" in e for e in learner.events)
    back = MaGradAscent(task, config)
    back.load_state_arrays(learner.state_arrays())
    assert (back.finals.stage, back.finals.done) == (HELD, 3)
    assert back.finals.stalls == learner.finals.stalls
    a, b = learner.iterate(), back.iterate()
    assert a == b and np.array_equal(learner.theta, back.theta)
    plain = MaGradAscent(task, _config(**{**FINALS, "finalists": 0}))
    assert "finals" not in plain.iterate() and plain.finals.stage == EXPLORING
    assert not any(k.startswith("finals") for k in plain.state_arrays())


@pytest.mark.integration
def test_select_by_final_returns_the_held_ascents_latest_iterate(tmp_path):
    """A run returns the held ascent's last iterate (not the lowest training estimate)."""
    config = _config(**FINALS, select_by="final", eval_episodes=20, final_eval_episodes=20)
    learner = MaGradAscent(runmod.task_of(config), config)
    rows = [learner.iterate()]
    while rows[-1]["finals"] != HELD or rows[-2]["finals"] != HELD:
        rows.append(learner.iterate())
    summary = runmod.train(config.replace(iterations=len(rows)), tmp_path / "run")
    history = runmod.rundir.read_history(tmp_path / "run")
    assert [r["finals"] for r in history] == [r["finals"] for r in rows]
    assert summary["best_iteration"] == len(rows)
    assert np.array_equal(load_policy(tmp_path / "run" / "policy.npz").theta, learner.theta)


@pytest.mark.unit
def test_the_finals_settings_are_checked():
    with pytest.raises(ShapeformError, match="finalists needs"):
        _config(finalists=2, polish_range=0.0)
    with pytest.raises(ShapeformError, match="select_by final"):
        _config(select_by="final")


@pytest.mark.unit
def test_the_projected_finals_preset_is_projected_ending_in_the_finals():
    from shapeform.learn.config import PRESETS, preset_changes
    from shapeform.learn.tuned import PROJECTED, PROJECTED_FINALS

    config = PRESETS["projected-finals"]
    assert config.gpomdp.finalists == 4 and config.eval.select_by == "final"
    assert config.gpomdp.polish_range == 16.0 and config.gpomdp.floor_mask
    assert {k: v for k, v in PROJECTED_FINALS.items() if k in PROJECTED
            and k != "polish_range"} == {k: v for k, v in PROJECTED.items()
                                         if k != "polish_range"}
    assert preset_changes("projected-finals")["finalists"] == 4
