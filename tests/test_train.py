"""Training runs: a short line2 run learns, run folders hold what they promise, an
interrupted run resumes with a valid, continuing history, and the CLI refuses what it must."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import TIMING_COLUMNS

from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.learn import conjpomdp, rundir
from shapeform.learn import run as runmod
from shapeform.learn.ascent import MaGradAscent
from shapeform.learn.config import VERSION_0_1, TrainConfig, leaf_fields
from shapeform.learn.gsearch import Probe, SearchResult
from shapeform.learn.hql import HQLLearner
from shapeform.learn.learner import make_learner
from shapeform.learn.run import Run, task_of, train
from shapeform.parallel import ProcessExecutor
from shapeform.policy import load_policy

FIXTURES = Path(__file__).parent / "fixtures"


def _config(**changes) -> TrainConfig:
    base = {"shape": "line2", "world": "5x5", "seed": 3, "eval_episodes": 100,
            "final_eval_episodes": 1000, "eval_max_steps": 100_000}
    base.update(changes)
    return TrainConfig.from_flat(base)


def test_every_config_field_has_a_help_string_and_a_distinct_flag():
    leaves = leaf_fields()
    assert all(f.metadata["help"] for _, f in leaves)
    flags = [f.metadata["flag"] or f.name for _, f in leaves]
    assert len(flags) == len(set(flags))
    assert TrainConfig.from_json(_config().to_json()) == _config()
    with pytest.raises(ShapeformError):
        TrainConfig.from_json({"shape": "line2", "colour": "red"})
    with pytest.raises(ShapeformError):
        TrainConfig.from_flat({"schedule": "sideways"})


def test_the_method_names_its_learner():
    task = task_of(_config())
    assert isinstance(make_learner(task, _config()), MaGradAscent)
    assert isinstance(make_learner(task, _config(method="hql")), HQLLearner)
    with pytest.raises(ShapeformError):
        _config(method="sarsa")


@pytest.mark.parametrize("schedule,shared", [("joint", False), ("per-agent", False),
                                             ("joint", True)])
def test_line2_training_run_learns_in_seconds(tmp_path, schedule, shared):
    summary = train(_config(iterations=6, schedule=schedule, shared_policy=shared),
                    tmp_path / "run")
    assert summary["steps_to_goal_mean"] <= 8.0  # random: 27.4
    assert summary["final_eval_episodes"] == 1000
    assert summary["iterations"] == 6 and summary["simulated_steps"] > 0
    folder = tmp_path / "run"
    for name in ("config.json", "history.csv", "policy.npz", "checkpoint.npz", "summary.json"):
        assert (folder / name).is_file()
    policy = load_policy(folder / "policy.npz")
    assert policy.n_agents == 2 and policy.method == "gpomdp"
    assert policy.theta.shape == ((1 if shared else 2), 3**8, 5) and policy.shared == shared
    rows = rundir.read_history(folder)
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4, 5, 6]
    for column in ("wall_seconds", "cpu_seconds", "simulated_steps", "estimates",
                   "line_search_probes",
                   "step_size", "grad_norm", "estimate_steps", "eval_steps_mean"):
        assert all(math.isfinite(r[column]) for r in rows), column
    assert summary["cpu_seconds"] == rows[-1]["cpu_seconds"] > 0
    chosen = min(rows, key=lambda r: r["train_steps_per_goal"])  # select_by "train"
    assert summary["best_eval_steps_mean"] == chosen["eval_steps_mean"]
    assert summary["best_iteration"] == chosen["iteration"]
    config = rundir.read_config(folder)
    assert config.gpomdp.schedule == schedule and config.gpomdp.shared_policy == shared


def test_a_run_is_reproducible_from_its_config(tmp_path):
    a = train(_config(iterations=2), tmp_path / "a")
    b = train(_config(iterations=2), tmp_path / "b")
    ha, hb = rundir.read_history(tmp_path / "a"), rundir.read_history(tmp_path / "b")
    keys = [k for k in ha[0] if k not in TIMING_COLUMNS]
    assert [[r[k] for k in keys] for r in ha] == [[r[k] for k in keys] for r in hb]
    assert a["steps_to_goal_mean"] == b["steps_to_goal_mean"]


def test_an_existing_run_is_not_overwritten(tmp_path):
    train(_config(iterations=1), tmp_path / "run")
    before = (tmp_path / "run/history.csv").read_bytes()
    with pytest.raises(ShapeformError, match="already holds a run"):
        train(_config(iterations=1), tmp_path / "run")
    assert (tmp_path / "run/history.csv").read_bytes() == before


def test_resume_after_an_interrupted_run_continues_its_history(tmp_path, monkeypatch):
    out = tmp_path / "run"
    config = _config(iterations=5)
    run = Run.create(config, out, progress=False)
    calls = {"n": 0}
    original = MaGradAscent.iterate

    def interrupted(self):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt  # Ctrl-C in the middle of iteration 4
        return original(self)

    monkeypatch.setattr(MaGradAscent, "iterate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run.train()
    monkeypatch.setattr(MaGradAscent, "iterate", original)
    assert [r["iteration"] for r in rundir.read_history(out)] == [1, 2, 3]
    assert not (out / "summary.json").exists()
    summary = Run.resume(out, progress=False).train()
    rows = rundir.read_history(out)
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4, 5]
    steps = [r["simulated_steps"] for r in rows]
    assert steps == sorted(steps) and len(set(steps)) == 5
    walls = [r["wall_seconds"] for r in rows]
    assert walls == sorted(walls)
    cpus = [r["cpu_seconds"] for r in rows]   # carried over the resume, as the clock is
    assert cpus == sorted(cpus) and cpus[0] > 0 and summary["cpu_seconds"] == cpus[-1]
    assert summary["iterations"] == 5
    # the resumed run took exactly the steps an uninterrupted one takes
    train(config, tmp_path / "straight")
    straight = rundir.read_history(tmp_path / "straight")
    assert [r["simulated_steps"] for r in straight] == steps
    assert [r["eval_steps_mean"] for r in straight] == [r["eval_steps_mean"] for r in rows]


def test_resume_may_extend_the_budget_but_not_change_the_run(tmp_path):
    out = tmp_path / "run"
    train(_config(iterations=1), out)
    with pytest.raises(ShapeformError, match="beta"):
        Run.resume(out, {"beta": 0.7}, progress=False)
    summary = Run.resume(out, {"iterations": 2}, progress=False).train()
    assert summary["iterations"] == 2
    assert len(rundir.read_history(out)) == 2


def test_train_and_plot_commands(tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["train", "--shape", "line2", "--out", str(out), "--iterations", "2",
                 "--quiet", "--beta", "0.5", "--schedule", "per-agent",
                 "--final-eval-episodes", "1000"]) == 0
    config = rundir.read_config(out)
    assert config.world == "5x5" and config.gpomdp.beta == 0.5 and config.iterations == 2
    assert config.gpomdp.schedule == "per-agent" and config.eval.final_episodes == 1000
    assert "steps to goal" in capsys.readouterr().out
    assert main(["train", "--shape", "line2", "--out", str(out), "--quiet"]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main(["train", "--out", str(out), "--resume", "--iterations", "3", "--quiet"]) == 0
    assert len(rundir.read_history(out)) == 3
    assert main(["plot", str(out), "--out", str(tmp_path / "fig2.png")]) == 0
    assert (tmp_path / "fig2.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["plot", str(out), "--x", "seconds", "--log-x", "--out",
                 str(tmp_path / "fig2s.png")]) == 0
    assert (tmp_path / "fig2s.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("method", ["gpomdp", "hql"])
def test_run_folders_of_version_0_1_resume_evaluate_and_plot(tmp_path, capsys, method):
    """``tests/fixtures/v0.1-*``: run folders written by version 0.1 (flat config.json;
    line2 in 3x3, 2 iterations) still load, resume with a larger budget, evaluate and
    plot; a resumed run's config is written in the nested layout with the same values."""
    out = tmp_path / method
    shutil.copytree(FIXTURES / f"v0.1-{method}", out)
    flat = json.loads((out / rundir.CONFIG).read_text())
    assert "version" not in flat and flat["method"] == method      # the old layout
    old = rundir.read_config(out)
    assert old.flat() == {**TrainConfig().flat(), **VERSION_0_1, **flat}  # 0.1's learner
    assert main(["train", "--out", str(out), "--resume", "--iterations", "3", "--quiet"]) == 0
    assert [r["iteration"] for r in rundir.read_history(out)] == [1, 2, 3]
    assert rundir.read_config(out) == old.replace(iterations=3)
    assert json.loads((out / rundir.CONFIG).read_text())["version"] == 2
    assert main(["eval", "--policy", str(out / rundir.POLICY), "--episodes", "50",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["episodes"] == 50
    assert main(["plot", str(out), "--out", str(tmp_path / "curve.png")]) == 0


def test_resume_drops_a_history_line_cut_short_by_a_kill(tmp_path):
    out = tmp_path / "run"
    train(_config(iterations=2), out)
    with open(out / "history.csv", "a", encoding="utf-8") as handle:
        handle.write("3.0,0.5,12")  # killed while appending iteration 3
    assert len(rundir.read_history(out)) == 2
    Run.resume(out, {"iterations": 3}, progress=False).train()
    rows = rundir.read_history(out)
    assert [r["iteration"] for r in rows] == [1, 2, 3]
    assert all(math.isfinite(r["eval_steps_mean"]) for r in rows)


def test_init_policy_starts_from_a_trained_table(tmp_path):
    """``init_policy``: a run starts at the file's tables (so its first evaluation is the
    trained group's, not the random one's); a shared file starts a group of another size
    and independent tables; files that cannot start the group are refused in one line."""
    from shapeform.policy import Policy, save_policy
    from shapeform.task import N_ACTIONS, N_OBS

    trained = tmp_path / "line2"
    train(_config(iterations=12), trained)
    source = trained / "policy.npz"
    theta = load_policy(source).theta
    assert np.all(theta == theta[:1])                  # a shared-table run's file
    second = tmp_path / "continued"
    train(_config(iterations=1, init_policy=str(source)), second)
    first = rundir.read_history(second)[0]
    untrained = rundir.read_history(trained)[0]
    assert first["eval_steps_mean"] < 6 < untrained["eval_steps_mean"]
    assert "sha256" in (second / "events.log").read_text()

    task = runmod.task_of(_config(shape="square4", world="7x7"))
    learner = MaGradAscent(task, _config(shape="square4", world="7x7", shared_policy=False,
                                         init_policy=str(source)))
    assert learner.theta.shape == (4, N_OBS, N_ACTIONS)
    assert np.array_equal(learner.theta[3], theta[0])

    rng = np.random.default_rng(0)
    mixed = tmp_path / "mixed.npz"
    save_policy(mixed, Policy(theta=rng.normal(size=(2, N_OBS, N_ACTIONS))))
    q_table = tmp_path / "q.npz"
    save_policy(q_table, Policy(theta=np.zeros((2, N_OBS, N_ACTIONS)), kind="q"))
    for bad, config in ((mixed, _config(init_policy=str(mixed))),
                        (mixed, _config(shape="square4", world="7x7", shared_policy=False,
                                        init_policy=str(mixed))),
                        (q_table, _config(init_policy=str(q_table)))):
        with pytest.raises(ShapeformError, match=str(bad)):
            MaGradAscent(runmod.task_of(config), config)
    independent = _config(shared_policy=False, init_policy=str(mixed))
    assert np.array_equal(MaGradAscent(runmod.task_of(independent), independent).theta,
                          load_policy(mixed).theta)


def test_with_one_shared_table_the_schedules_coincide(tmp_path):
    """One table is one "agent": per-agent and joint do the same single line search, so
    their runs are equal bit for bit (and differ with one table per agent)."""
    runs = {}
    for shared in (True, False):
        for schedule in ("per-agent", "joint"):
            out = tmp_path / f"{schedule}-{shared}"
            train(_config(iterations=3, schedule=schedule, shared_policy=shared,
                          final_eval_episodes=20), out)
            runs[schedule, shared] = (load_policy(out / "policy.npz").theta,
                                      [r["simulated_steps"] for r in rundir.read_history(
                                          out)])
    a, b = runs["per-agent", True], runs["joint", True]
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    c, d = runs["per-agent", False], runs["joint", False]
    assert not np.array_equal(c[0], d[0])


# --- restarts, polishing, selection by training steps per goal, short first estimates ---

def test_a_stalled_ascent_is_polished_then_restarted_reproducibly(tmp_path, processes_pool):
    """restart_patience 1 with an impossible restart_tol: every ascent stalls at once; the
    first is polished (polish_range), then restarted; the same with processes."""
    config = _config(world="3x3", iterations=6, restart_patience=1, restart_tol=0.99,
                     polish_range=8.0, polish_after=0)
    train(config, tmp_path / "a")
    rows = rundir.read_history(tmp_path / "a")
    assert [r["polishing"] for r in rows] == [0, 0, 1, 1, 0, 0]
    assert [r["restarts"] for r in rows] == [0, 0, 0, 0, 1, 1]
    events = (tmp_path / "a" / rundir.EVENTS).read_text()
    assert "polish with theta_range 8" in events and "restart (steps per goal" in events
    train(config, tmp_path / "b", executor=processes_pool)
    keys = [k for k in rows[0] if k not in TIMING_COLUMNS]
    assert [[r[k] for k in keys] for r in rows] == \
        [[r[k] for k in keys] for r in rundir.read_history(tmp_path / "b")]
    explore = config.replace(iterations=10, polish_after=2)   # two restarts, then polish
    train(explore, tmp_path / "d")
    rows = rundir.read_history(tmp_path / "d")
    first = next(r for r in rows if r["polishing"])
    assert first["restarts"] == 2 and rows[rows.index(first) - 1]["restarts"] == 2
    train(_config(world="3x3", iterations=4, restart_patience=0), tmp_path / "c")
    assert all(r["restarts"] == 0 and r["polishing"] == 0
               for r in rundir.read_history(tmp_path / "c"))


def test_a_polished_ascent_lengthens_its_estimates_while_the_gradient_is_noise():
    """While polishing, T's floor doubles (up to polish_t x t_min) after a line search whose
    first probe cannot tell the sign of p, and halves (down to t_min) when it can by far."""
    config = _config(world="3x3", polish_t=4.0)
    learner = MaGradAscent(runmod.task_of(config), config)
    schedule = learner.schedule
    noisy = SearchResult(1.0, None, None, [Probe(1.0, 0.5, 1.0)])
    clear = SearchResult(1.0, None, None, [Probe(1.0, 9.0, 1.0)])
    schedule.rescale(noisy, polishing=False)
    assert schedule.floor(False) == config.gpomdp.t_min      # not polishing: unchanged
    floors = []
    for result in (noisy, noisy, noisy, clear, clear, clear):
        schedule.rescale(result, polishing=True)
        floors.append(schedule.floor(True) // config.gpomdp.t_min)
    assert floors == [2, 4, 4, 2, 1, 1]
    assert schedule.floor(False) == config.gpomdp.t_min
    restored = MaGradAscent(runmod.task_of(config), config)
    schedule.rescale(noisy, polishing=True)
    restored.load_state_arrays(learner.state_arrays())
    assert restored.schedule.t_scale == schedule.t_scale == 2.0


def test_a_restarted_run_resumes_identically(tmp_path):
    config = _config(world="3x3", iterations=5, restart_patience=1, restart_tol=0.99)
    train(config, tmp_path / "a")
    train(config.replace(iterations=3), tmp_path / "b")
    train(config, tmp_path / "b", resume=True)
    ha, hb = rundir.read_history(tmp_path / "a"), rundir.read_history(tmp_path / "b")
    keys = [k for k in ha[0] if k not in TIMING_COLUMNS]
    assert [[r[k] for k in keys] for r in ha] == [[r[k] for k in keys] for r in hb]


def test_select_by_train_keeps_the_lowest_training_steps_per_goal(tmp_path):
    summary = train(_config(iterations=6, select_by="train"), tmp_path / "t")
    rows = rundir.read_history(tmp_path / "t")
    best = min(range(len(rows)), key=lambda i: rows[i]["train_steps_per_goal"])
    assert summary["best_iteration"] == best + 1
    assert summary["best_eval_steps_mean"] == rows[best]["eval_steps_mean"]
    with pytest.raises(ShapeformError):
        _config(select_by="luck")


def test_goals_start_makes_the_first_estimates_short(tmp_path):
    """Aiming for 20 goals instead of 1000 at the uniform policy: the first iteration's T
    is over 10 times shorter."""
    small = {"iterations": 2, "t_min": 200, "restart_patience": 0}
    train(_config(goals_start=20.0, **small), tmp_path / "s")
    train(_config(goals_start=0.0, **small), tmp_path / "p")
    s, p = rundir.read_history(tmp_path / "s"), rundir.read_history(tmp_path / "p")
    assert s[0]["estimate_steps"] * 10 < p[0]["estimate_steps"]
    assert s[0]["simulated_steps"] * 10 < p[0]["simulated_steps"]
    with pytest.raises(ShapeformError):
        _config(goals_growth=0.5)


@pytest.fixture(scope="module")
def processes_pool():
    with ProcessExecutor(2) as executor:
        yield executor


def test_a_saved_config_without_the_newer_learner_fields_reads_as_the_old_learner():
    """A nested config.json written before restarts existed was made by the old learner:
    read back, it is not the new defaults' configuration (so a study does not reuse it as
    one), and it resumes as it began."""
    data = TrainConfig().to_json()
    for name in ("restart_patience", "polish_range", "goals_start", "shrink_probes",
                 "polish_t", "polish_after", "chain_min"):
        del data["gpomdp"][name]
    del data["eval"]["select_by"]
    old = TrainConfig.from_json(data)
    assert old != TrainConfig()
    assert old == TrainConfig().replace(**VERSION_0_1)


def test_presets_are_config_values_that_flags_override(tmp_path):
    """``--preset NAME``: a ``TrainConfig`` value (``learn.config.PRESETS``); explicit flags
    win; config.json records the name and the preset's values; the run resumes."""
    from shapeform.learn.config import PAPER, PRESETS, preset

    paper = PRESETS["paper"]
    assert isinstance(paper, TrainConfig) and paper.preset == "paper"
    assert all(paper.flat()[k] == v for k, v in PAPER.items())
    assert PRESETS["defaults"] == TrainConfig()     # the label changes no number
    assert preset("one-chain").gpomdp.chains == 1
    assert preset("v0.1").flat()["restart_patience"] == 0
    with pytest.raises(ShapeformError):
        preset("fastest")
    out = tmp_path / "run"
    assert main(["train", "--preset", "paper", "--shape", "line2", "--world", "3x3",
                 "--iterations", "1", "--estimate-steps", "20000", "--eval-episodes", "20",
                 "--final-eval-episodes", "20", "--out", str(out), "--quiet"]) == 0
    saved = json.loads((out / rundir.CONFIG).read_text())
    assert saved["preset"] == "paper"
    assert saved["preset_values"]["estimate_steps"] == PAPER["estimate_steps"]
    config = rundir.read_config(out)
    assert config.gpomdp.estimate_steps == 20_000                    # the flag won
    assert config.gpomdp.schedule == "per-agent" and not config.gpomdp.step_reuse
    assert main(["train", "--out", str(out), "--resume", "--iterations", "2", "--quiet"]) == 0
    assert [r["iteration"] for r in rundir.read_history(out)] == [1, 2]
    assert main(["train", "--preset", "fastest", "--shape", "line2", "--out",
                 str(tmp_path / "bad")]) == 2


def test_the_continuation_preset_round_trips_and_bad_slow_zones_are_refused(tmp_path):
    """``--preset continuation`` (issue 25): the annealed floor with its slow zone, one
    ascent; the defaults keep every one of its fields off; its config.json reads back the
    same; a slow zone without an anneal, empty or at rate 0, or a negative restart_range
    is refused (exit 2)."""
    from shapeform.learn.config import CONTINUATION, PRESETS, preset, preset_changes

    config = preset("continuation", shape="line2", world="5x5", seed=3)
    assert all(config.flat()[k] == v for k, v in CONTINUATION.items())
    defaults = TrainConfig().flat()
    assert preset_changes("continuation") == {
        **{k: v for k, v in CONTINUATION.items() if defaults[k] != v}, "preset": "continuation"}
    assert {"anneal_start", "anneal_slow_from", "anneal_slow_to"} <= set(
        preset_changes("continuation"))
    assert PRESETS["defaults"] == TrainConfig() and TrainConfig().gpomdp.anneal_start == 0.0
    assert TrainConfig.from_json(json.loads(json.dumps(config.to_json()))) == config
    bad = {"from without an anneal": ["--anneal-slow-from", "4"],
           "an empty zone": ["--anneal-start", "0.5", "--anneal-slow-from", "4",
                             "--anneal-slow-to", "4"],
           "rate 0": ["--anneal-start", "0.5", "--anneal-slow-from", "4",
                      "--anneal-slow-to", "5", "--anneal-slow-rate", "0"],
           "a negative rate": ["--anneal-slow-rate", "-1"],
           "a negative restart range": ["--restart-range", "-1"]}
    for flags in bad.values():
        assert main(["train", "--shape", "line2", "--world", "3x3", *flags, "--out",
                     str(tmp_path / "bad"), "--quiet"]) == 2
    assert not (tmp_path / "bad").exists()


def test_the_projected_preset_round_trips_and_its_flag_is_a_switch(tmp_path):
    """``--preset projected`` (issue 25): the annealed floor, projected searches and
    restarts; the defaults keep floor_mask off; its config.json reads back the same;
    ``--floor-mask`` is the one switch (``--no-floor-mask`` wins over the preset)."""
    from shapeform.learn.config import PROJECTED, preset, preset_changes

    config = preset("projected", shape="line2", world="5x5", seed=3)
    assert all(config.flat()[k] == v for k, v in PROJECTED.items())
    defaults = TrainConfig().flat()
    assert preset_changes("projected") == {
        **{k: v for k, v in PROJECTED.items() if defaults[k] != v}, "preset": "projected"}
    assert "floor_mask" in preset_changes("projected")
    assert TrainConfig.from_json(json.loads(json.dumps(config.to_json()))) == config
    out = tmp_path / "run"
    assert main(["train", "--preset", "projected", "--no-floor-mask", "--shape", "line2",
                 "--world", "3x3", "--iterations", "1", "--estimate-steps", "2000",
                 "--out", str(out), "--quiet"]) == 0
    saved = rundir.read_config(out)
    assert saved.preset == "projected" and saved.gpomdp.floor_mask is False
    assert saved.gpomdp.anneal_start == 0.5


def test_the_readings_of_algorithm_1_change_the_search_as_documented(monkeypatch):
    """``step_reuse`` off: every search starts at step0; ``refresh all``: the estimate after
    an agent's search updates every agent's g; ``step_unit raw``: step0 is the multiple
    of the direction."""
    base = {"schedule": "per-agent", "shared_policy": False, "estimate_steps": 20_000,
            "iterations": 2}
    task = task_of(_config())
    firsts = {}
    original = conjpomdp.point
    for name, extra in {"reuse": {}, "fresh": {"step_reuse": False},
                        "raw": {"step_reuse": False, "step_unit": "raw", "step0": 0.01,
                                "step_min": 1e-9, "step_max": 1e9}}.items():
        learner = MaGradAscent(task, _config(**base, **extra))
        seen = []

        def spy(theta0, s, d, limit, seen=seen):
            seen.append(float(s * np.abs(d).max()))
            return original(theta0, s, d, limit)

        monkeypatch.setattr(conjpomdp, "point", spy)
        learner.iterate()
        before = len(seen)
        learner.iterate()
        firsts[name] = (seen[0], seen[before])
    assert firsts["fresh"][0] == pytest.approx(1.0) and firsts["fresh"][1] == pytest.approx(1.0)
    assert firsts["reuse"][1] != pytest.approx(1.0)
    assert firsts["raw"][0] < 1e-3                     # 0.01 d moves a parameter by 0.01 |d|
    own = MaGradAscent(task, _config(**base))
    every = MaGradAscent(task, _config(**base, refresh="all"))
    for learner in (own, every):
        learner.iterate()
    # after the last agent's search, "all" holds that estimate for both agents
    assert not np.array_equal(own.ascent.g[0], every.ascent.g[0])


class FastCpuClock:
    """``time`` as ``learn.run`` reads it, but each call of ``process_time`` 10 s later than
    the one before (wall time as it is): a process that burns CPU fast."""

    def __init__(self) -> None:
        import time

        self.perf_counter, self.now = time.perf_counter, 0.0

    def process_time(self) -> float:
        self.now += 10.0
        return self.now


def test_time_clock_cpu_stops_a_run_on_its_cpu_seconds_and_wall_on_its_wall_seconds(
        tmp_path, monkeypatch):
    monkeypatch.setattr(runmod, "time", FastCpuClock())
    quick = {"method": "hql", "hql_steps": 40_000, "hql_chunk": 10_000, "eval_episodes": 20,
             "final_eval_episodes": 20, "time_limit": 15.0}
    cpu = train(_config(**quick, time_clock="cpu"), tmp_path / "cpu")
    wall = train(_config(**quick), tmp_path / "wall")
    assert cpu["iterations"] == 2 and cpu["cpu_seconds"] == 20.0  # 10 CPU-s an iteration
    assert wall["iterations"] == 4  # well under 15 wall seconds: the whole of hql_steps
    assert json.loads((tmp_path / "cpu/config.json").read_text())["time_clock"] == "cpu"
    assert rundir.read_config(tmp_path / "wall").time_clock == "wall"


def test_time_clock_cpu_is_refused_with_workers_and_without_recorded_cpu_seconds(tmp_path):
    assert _config().time_clock == "wall"
    with pytest.raises(ShapeformError, match="unknown time_clock 'sundial'"):
        _config(time_clock="sundial")
    with pytest.raises(ShapeformError, match="needs backend serial, not processes"):
        _config(time_clock="cpu", backend="processes")
    with pytest.raises(ShapeformError, match="run: time_clock cpu .* needs backend serial, not processes"):
        Run(_config(time_clock="cpu"), tmp_path / "run", progress=False,
            executor=ProcessExecutor(1))  # not started: a pool starts on first use
    run = Run(_config(time_clock="cpu", time_limit=5.0), tmp_path / "run", progress=False)
    run.cpu = math.nan  # as resumed from a checkpoint written before CPU seconds were
    with pytest.raises(ShapeformError, match="holds no CPU seconds"):
        run.budget_left()


@pytest.mark.parametrize("flags, says", [
    (["--time-clock", "sundial"], "invalid choice: 'sundial'"),
    (["--time-clock", "cpu", "--backend", "processes"], "needs backend serial")])
def test_train_refuses_a_bad_time_clock_in_one_line(tmp_path, capsys, flags, says):
    assert main(["train", "--shape", "line2", "--iterations", "1", *flags, "--out",
                 str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[-1], err
    assert not (tmp_path / "run").exists()


def test_the_wide_polish_preset_widens_only_the_polished_floor(tmp_path):
    """``--preset wide-polish`` (issue 25, square4): the defaults but ``polish_range`` 12
    and ``polish_again``; the learner's unpolished floor stays at theta_range 5 and the
    polished one is 12 (8 with the defaults); its config.json reads back the same; the CLI
    takes the name."""
    from shapeform.learn.config import PRESETS, WIDE_POLISH, preset, preset_changes

    assert preset_changes("wide-polish") == {**WIDE_POLISH, "preset": "wide-polish"}
    assert WIDE_POLISH == {"polish_range": 12.0, "polish_again": True}
    assert TrainConfig().gpomdp.polish_range == 8.0 and not TrainConfig().gpomdp.polish_again
    config = preset("wide-polish", shape="square4", world="7x7", seed=1)
    assert config.gpomdp == dataclasses.replace(TrainConfig().gpomdp, polish_range=12.0,
                                                polish_again=True)
    assert PRESETS["wide-polish"].gpomdp.polish_range == 12.0
    assert TrainConfig.from_json(json.loads(json.dumps(config.to_json()))) == config
    task = task_of(config)
    ours, defaults = MaGradAscent(task, config), MaGradAscent(task, TrainConfig(
        shape="square4", world="7x7", seed=1))
    assert ours.theta_range(0) == defaults.theta_range(0) == 5.0
    assert (ours.polish_range(), defaults.polish_range()) == (12.0, 8.0)
    out = tmp_path / "run"
    assert main(["train", "--preset", "wide-polish", "--shape", "line2", "--world", "3x3",
                 "--iterations", "1", "--out", str(out), "--quiet"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["gpomdp"]["polish_range"] == 12.0 and saved["gpomdp"]["polish_again"]
    assert saved["preset"] == "wide-polish"
