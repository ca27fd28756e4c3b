"""benchmarks/deeprl.py's pieces that need no deep-RL library: a network measured as the
table it is, and a PPO run's checkpoints (the choice on one set of starts, the figure on
another)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import StoppedClock

from benchmarks import deeprl
from benchmarks.__main__ import main
from benchmarks.deeprl import Checkpoints, ensure_ppo, network_table
from shapeform.env.observation import ONEHOTS
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.learn.run import eval_seed
from shapeform.policy import Policy, load_policy
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

pytestmark = pytest.mark.unit
POWERS = 3 ** np.arange(8)
ROOT = Path(__file__).resolve().parents[1]


def line2():
    return make_task(load_world("5x5"), load_shape("line2"))


def network_of(theta: np.ndarray):
    """A stand-in network: reads the one-hot view, returns ``theta``'s row plus a shift
    (logits are defined up to one)."""
    def logits(x: np.ndarray) -> np.ndarray:
        codes = x.reshape(-1, 8, 3).argmax(-1) @ POWERS
        return theta[codes] + 7.5

    return logits


def softmax(theta: np.ndarray) -> np.ndarray:
    e = np.exp(theta - theta.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def test_a_network_becomes_the_table_of_its_action_probabilities():
    task = line2()
    theta = np.random.default_rng(0).normal(size=(6561, 5)) * 3
    table = network_table(network_of(theta), task, "stub")
    assert table.theta.shape == (1, 6561, 5) and table.agents == 2
    assert table.shape_name == task.shape.name and table.world_name == task.world.name
    assert np.allclose(softmax(table.theta[0]), softmax(theta), atol=1e-12)
    # every view was fed once, in code order
    assert (ONEHOTS.reshape(-1, 8, 3).argmax(-1) @ POWERS == np.arange(6561)).all()


def test_checkpoints_choose_on_one_set_of_starts_and_report_another():
    task = line2()
    args = argparse.Namespace(eval_episodes=40, eval_max_steps=10_000, clock="cpu",
                              at=[10.0])
    points = Checkpoints(task, seed=3, seconds=5.0, args=args)
    assert points.times == [1, 2, 3, 5.0]
    uniform = Policy(theta=np.zeros((1, 6561, 5)), agents=2)
    trained = load_policy(ROOT / "docs/reproduction/policies/line2-beta0.9-seed0.npz")
    good = network_table(network_of(trained.theta[0]), task, "stub")
    points.clock = StoppedClock(1.5)  # as if 1.5 s of training had passed
    points.record(lambda: uniform, lambda: {"w": np.zeros(1)}, 100)
    points.clock = StoppedClock(3.2)
    points.record(lambda: good, lambda: {"w": np.ones(1)}, 200)
    assert points.times == [5.0] and not points.over() and len(points.rows) == 2
    select = [steps_to_goal(task, p, 40, eval_seed(3), 10_000).mean for p in (uniform, good)]
    report = steps_to_goal(task, good, 40, eval_seed(3) + 1, 10_000).mean
    assert select[1] < select[0]
    assert [r["eval_steps_mean"] for r in points.rows] == select
    assert points.rows[1]["best_steps_mean"] == report != select[1]
    assert points.best_params["w"][0] == 1.0 and points.best_policy is good
    assert points.rows[1]["agent_steps"] == 200.0
    assert [r["wall_seconds"] for r in points.rows] == [1.5, 3.2]


def test_a_finished_ppo_run_is_reused_only_with_its_own_budget_and_clock(tmp_path):
    folder = tmp_path / "line2-ppo-puffer-seed0"
    folder.mkdir()
    made = {"method": "ppo-puffer", "seconds": 6.0, "clock": "wall", "steps_to_goal_mean": 3.3}
    (folder / "summary.json").write_text(json.dumps(made))
    same = argparse.Namespace(seconds=6.0, clock="wall")
    assert ensure_ppo("line2", "ppo-puffer", 0, same, folder)["steps_to_goal_mean"] == 3.3
    for other in (argparse.Namespace(seconds=6.0, clock="cpu"),
                  argparse.Namespace(seconds=900.0, clock="wall")):
        with pytest.raises(ShapeformError, match="a run of 6.0 s on the wall clock"):
            ensure_ppo("line2", "ppo-puffer", 0, other, folder)


@pytest.mark.parametrize("flag, value, says", [
    ("--json", "figures.txt", "--json"), ("--plot", "curves.foo", "--plot"),
    ("--out", "a-file", "is not a folder")])
def test_bad_output_paths_are_refused_in_one_line_before_any_training(tmp_path, capsys, flag,
                                                                     value, says):
    (tmp_path / "a-file").write_text("")
    assert main(["deeprl", "--quick", flag, str(tmp_path / value)]) == 2
    printed = capsys.readouterr()
    err = printed.err.strip().splitlines()
    assert len(err) == 1 and says in err[0]
    assert "seed 0:" not in printed.out  # refused before the first training run


def test_our_learners_train_on_the_benchmarks_clock_with_the_tasks_settings(
        tmp_path, monkeypatch):
    made = {}

    def trained(config, folder):
        made[config.method] = config
        return {"wall_seconds": 300.5, "cpu_seconds": 299.0, "steps_to_goal_mean": 3.3}

    rows = [{"iteration": 1.0, "wall_seconds": 10.0, "cpu_seconds": 8.0,
             "best_steps_mean": 4.0}]
    monkeypatch.setattr(deeprl, "ensure_trained", trained)
    monkeypatch.setattr(deeprl.rundir, "read_history", lambda folder: rows)
    monkeypatch.setitem(deeprl.OURS_SETTINGS, "line2",
                        {"preset": "continuation", "restart_patience": 40})
    args = argparse.Namespace(ours_seconds=300.0, clock="cpu", no_train=False, held=False,
                              at=[10.0, 300.0])
    summary, history = deeprl.ensure_table_learner("line2", "gpomdp", 1, args, tmp_path)
    g = made["gpomdp"]
    assert g.time_clock == "cpu" and g.time_limit == 300.0 and g.seed == 1
    assert g.gpomdp.anneal_start == 0.5 and g.gpomdp.restart_patience == 40  # preset, then own
    assert g.gpomdp.chains == 1  # benchmarks.anytime's gradient ascent under them
    assert summary["wall_seconds"] == 299.0 and history[0]["wall_seconds"] == 8.0
    deeprl.ensure_table_learner("line2", "hql", 1, args, tmp_path)
    assert made["hql"].gpomdp.anneal_start == 0.0  # the settings are gradient ascent's
    assert made["hql"].eval.max_steps == 1_000_000  # the default cap, but on square16:
    deeprl.ensure_table_learner("square16", "hql", 1, args, tmp_path)
    assert made["hql"].eval.max_steps == 10_000 and made["hql"].world == "6x6"
    args.clock = "wall"
    summary, history = deeprl.ensure_table_learner("ring8", "gpomdp", 0, args, tmp_path)
    assert made["gpomdp"].time_clock == "wall" and made["gpomdp"].gpomdp.anneal_start == 0.0
    assert summary["wall_seconds"] == 300.5 and history[0]["wall_seconds"] == 10.0
    assert made["gpomdp"].eval.snapshot_at == ""
    args.held = True  # --held: both learners write the policies held at the --at times
    for method in ("gpomdp", "hql"):
        deeprl.ensure_table_learner("ring8", method, 0, args, tmp_path)
        assert made[method].eval.snapshot_at == "10,300"


def test_square4s_committed_settings_reach_its_run_over_the_one_chain_estimate(
        tmp_path, monkeypatch):
    made = {}

    def trained(config, folder):
        made["config"] = config
        return {"wall_seconds": 900.0, "cpu_seconds": 900.0, "steps_to_goal_mean": 8.0}

    monkeypatch.setattr(deeprl, "ensure_trained", trained)
    monkeypatch.setattr(deeprl.rundir, "read_history", lambda folder: [])
    args = argparse.Namespace(ours_seconds=900.0, clock="cpu", no_train=False, held=False)
    deeprl.ensure_table_learner("square4", "gpomdp", 2, args, tmp_path)
    g = made["config"].gpomdp
    # the preset's wide polish, and the defaults' chains instead of benchmarks.anytime's one
    assert (g.polish_range, g.polish_again) == (12.0, True)
    assert (g.chains, g.chain_min) == (32, 50_000)
    assert (g.theta_range, g.restart_patience) == (5.0, 100)  # the rest: the defaults
    assert made["config"].preset == "wide-polish" and made["config"].time_limit == 900.0


def test_no_train_reports_and_plots_the_finished_runs_it_finds(tmp_path, capsys):
    out = tmp_path / "runs"
    for seed, mean in ((0, 8.0), (2, 9.0)):  # seed 1 and every ppo-sb3 run missing
        folder = out / f"square4-ppo-puffer-seed{seed}"
        folder.mkdir(parents=True)
        summary = {"method": "ppo-puffer", "task": "square4", "seed": seed, "seconds": 900.0,
                   "clock": "cpu", "wall_seconds": 900.0, "steps_to_goal_mean": mean}
        (folder / "summary.json").write_text(json.dumps(summary))
        deeprl.rundir.write_history(folder, [
            {"iteration": 1.0, "wall_seconds": 5.0, "best_steps_mean": 2 * mean},
            {"iteration": 2.0, "wall_seconds": 400.0, "best_steps_mean": mean}])
    (out / "square4-ppo-sb3-seed0").mkdir()  # unfinished
    plot, found = tmp_path / "curves.png", tmp_path / "found.json"
    assert main(["deeprl", "--tasks", "square4", "line2", "--methods", "ppo-puffer",
                 "ppo-sb3", "--seeds", "0", "1", "2", "--clock", "cpu", "--no-train",
                 "--at", "10", "900", "--out", str(out), "--plot", str(plot),
                 "--json", str(found)]) == 0
    printed = capsys.readouterr().out
    assert "square4 ppo-puffer seed 1: no finished run" in printed
    assert "square4 ppo-sb3 seed 0: no finished run" in printed
    assert "| square4 | ppo-puffer | 2 | 17.00 | 8.50 | 8.50 |" in printed
    assert "| square4 | ppo-sb3 | none | - | - | not measured |" in printed
    assert "| line2 | ppo-puffer | none |" in printed
    assert plot.stat().st_size > 10_000
    assert json.loads(found.read_text())["curves"] == {"square4 ppo-puffer": [17.0, 8.5]}



def finished_table_run(folder: Path, method: str, budget: float, clock: str,
                       mean: float) -> None:
    """A finished gradient-ascent or HQL run folder as the benchmark leaves one: config,
    summary and history (no training)."""
    from benchmarks.anytime import METHODS as TABLE_METHODS
    from shapeform.learn.config import TrainConfig
    folder.mkdir(parents=True)
    config = TrainConfig.from_flat({"shape": "square4", "world": "7x7", "method": method,
                                    "seed": 0, "time_limit": budget, "time_clock": clock,
                                    **TABLE_METHODS[method]})
    deeprl.rundir.write_config(folder, config)
    deeprl.rundir.write_summary(folder, {"wall_seconds": 3 * budget, "cpu_seconds": budget,
                                         "steps_to_goal_mean": mean})
    deeprl.rundir.write_history(folder, [
        {"iteration": 1.0, "wall_seconds": 20.0, "cpu_seconds": 5.0, "best_steps_mean": 2 * mean},
        {"iteration": 2.0, "wall_seconds": 3 * budget, "cpu_seconds": budget,
         "best_steps_mean": mean}])


def test_no_train_reads_each_table_learners_run_at_its_own_budget(tmp_path, capsys):
    # the committed square4 runs: gradient ascent 600 CPU s, HQL 300; one --ours-seconds
    # for both would refuse one of them as "another configuration"
    out = tmp_path / "runs"
    finished_table_run(out / "square4-gpomdp-seed0", "gpomdp", 600.0, "cpu", 8.0)
    finished_table_run(out / "square4-hql-seed0", "hql", 300.0, "cpu", 10.0)
    assert main(["deeprl", "--tasks", "square4", "--methods", "gpomdp", "hql", "--seeds", "0",
                 "--clock", "cpu", "--no-train", "--at", "10", "900",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "square4 gpomdp seed 0: 600 s, best-so-far 8, returned group 8 steps" in printed
    assert "square4 hql seed 0: 300 s, best-so-far 10, returned group 10 steps" in printed
    assert "(each run its own budget, its seconds above;" in printed
    assert "| square4 | gpomdp | 1 | 16.00 | 8.00 | 8.00 |" in printed
    # a run on another clock than --clock is refused, in one line
    assert main(["deeprl", "--tasks", "square4", "--methods", "hql", "--seeds", "0",
                 "--clock", "wall", "--no-train", "--out", str(out)]) == 2
    assert "a run on the cpu clock, not --clock wall" in capsys.readouterr().err


def test_the_square16_curriculum_evaluates_in_the_benchmarks_world_from_its_first_stage():
    """Every stage the benchmark runs on square16 is in its 6x6 world, so the best-so-far
    curve has a figure from the first iteration (a 5x5 stage first left it blank for its
    budget); the last is the exact square."""
    from shapeform.learn.curriculum import load_curriculum
    curriculum = load_curriculum(ROOT / deeprl.SQUARE16_CURRICULUM)
    names = [name for name, _ in curriculum.stages]
    stages = curriculum.stages[:names.index(deeprl.SQUARE16_LAST_STAGE) + 1]
    worlds = [{**curriculum.fixed, **own}.get("world") for _, own in stages]
    assert worlds == [deeprl.TASKS["square16"][1]] * len(stages)
    assert {**curriculum.fixed, **stages[-1][1]}.get("goal_slack", 0) == 0
    assert sum(own["time_limit"] for _, own in stages) == 780
