"""The reproduction report's deep-RL peers (``studies.deeprl_peers``): committed benchmark
runs read as they are, grouped beside Table I, missing ones shown as not measured, and
``reproduce --refresh-peers`` rewriting that section alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import deeprl
from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.studies import deeprl_peers
from shapeform.studies.reproduce_limits import refresh_peers

pytestmark = pytest.mark.unit


def ppo_run(root: Path, task: str, method: str, seed: int, mean: float,
            seconds: float = 900.0) -> None:
    folder = root / f"{task}-{method}-seed{seed}"
    folder.mkdir(parents=True)
    summary = {"method": method, "task": task, "seed": seed, "seconds": seconds,
               "clock": "cpu", "steps_to_goal_mean": mean, "steps_to_goal_sem": 0.05,
               "censored": 0, "final_eval_episodes": 1000, "eval_max_steps": 10_000}
    (folder / "summary.json").write_text(json.dumps(summary))


def runs(tmp_path: Path) -> Path:
    root = tmp_path / "runs"
    ppo_run(root, "square4", "ppo-puffer", 1, 8.1)
    ppo_run(root, "square4", "ppo-puffer", 0, 7.9)
    ppo_run(root, "square4", "ppo-sb3", 0, 8.0, seconds=300.0)
    hql = root / "ring8-hql-seed2"
    hql.mkdir()
    rundir.write_config(hql, TrainConfig.from_flat({
        "shape": "ring8", "method": "hql", "seed": 2, "time_limit": 300.0,
        "time_clock": "cpu"}))
    (hql / "summary.json").write_text(json.dumps({
        "steps_to_goal_mean": 9.5, "steps_to_goal_sem": 0.2, "censored": 3,
        "final_eval_episodes": 1000, "eval_max_steps": 1_000_000}))
    (root / "line2-ppo-sb3-seed0").mkdir()  # unfinished: no summary yet
    return root


TABLE1 = [{"shape": "square4", "world": "7x7", "beta": "0.9", "preset": "defaults",
           "seed": s, "after_mean": m, "censored": 0, "time_limit": 300.0,
           "episodes": 1000, "max_steps": 1_000_000} for s, m in ((0, 8.2), (1, 8.3))]


def test_the_tasks_are_the_benchmarks():
    assert deeprl_peers.TASKS == {name: world for name, (_, world) in deeprl.TASKS.items()}


def test_committed_runs_stand_beside_table1_and_missing_ones_are_not_measured(tmp_path):
    peers = deeprl_peers.collect(runs(tmp_path))
    assert [(p["task"], p["method"], p["seed"]) for p in peers] == [
        ("ring8", "hql", 2), ("square4", "ppo-puffer", 0), ("square4", "ppo-puffer", 1),
        ("square4", "ppo-sb3", 0)]
    rows = {(r[0], r[2]): r for r in deeprl_peers.peer_rows(peers, TABLE1)}
    ours = rows["square4", "gradient ascent (this report's Table I)"]
    assert ours[3:7] == ("300 wall s", "0, 1", "8.20; 8.30", "8.25")
    assert rows["square4", "PPO (PufferLib)"][3:] == ("900 CPU s", "0, 1", "7.90; 8.10",
                                                      "8.00", "1,000, cap 10,000")
    assert rows["square4", "PPO (SB3)"][3:7] == ("300 CPU s", "0", "8.00", "8.00")
    assert rows["ring8", "HQL (the benchmark's run)"][3:6] == ("300 CPU s", "2",
                                                               "9.50 (3 censored)")
    for task in ("line2", "ring8", "square16"):
        for library in ("PPO (PufferLib)", "PPO (SB3)"):
            assert rows[task, library][5] == "not measured"
    assert ("line2", "gradient ascent (this report's Table I)") not in rows
    assert deeprl_peers.collect(tmp_path / "nowhere") == []
    assert "no committed runs found" in deeprl_peers.section([], TABLE1)[2]


def test_a_run_that_is_not_what_its_folder_says_is_refused(tmp_path):
    root = tmp_path / "runs"
    ppo_run(root, "square4", "ppo-puffer", 0, 7.9)
    (root / "square4-ppo-puffer-seed0").rename(root / "square4-ppo-puffer-seed5")
    with pytest.raises(ShapeformError, match="its summary is of square4 ppo-puffer seed 0"):
        deeprl_peers.collect(root)
    ppo_run(tmp_path / "other", "square4", "ppo-puffer", 0, 7.9)
    (tmp_path / "other/square4-ppo-puffer-seed0").rename(tmp_path / "other/square4-ppo")
    with pytest.raises(ShapeformError, match="not a deep-RL benchmark run"):
        deeprl_peers.collect(tmp_path / "other")


def test_every_committed_run_reads():
    peers = deeprl_peers.collect()
    assert {p["seed"] for p in peers if (p["task"], p["method"]) == ("square4", "ppo-puffer")} \
        == {0, 1, 2}
    for p in peers:
        folder = deeprl_peers.COMMITTED / Path(p["folder"]).name
        stage = deeprl_peers.last_stage(folder)  # a curriculum's: its last stage's summary
        summary = rundir.read_summary(stage if stage is not None else folder)
        assert p["mean"] == summary["steps_to_goal_mean"]
    assert {p["seed"] for p in peers if p["method"] == "curriculum"} == {0, 1, 2}


def test_refresh_peers_rewrites_the_section_alone(tmp_path, capsys):
    out = tmp_path / "repro"
    out.mkdir()
    (out / "results.json").write_text(json.dumps({"table1": TABLE1}))
    report = ["# title", "", "## Table II: beta", "", "text", "", "## Fig. 1: agents", "",
              "figure"]
    (out / "report.md").write_text("\n".join(report))
    root = runs(tmp_path)
    for _ in range(2):  # inserted once, then replaced
        refresh_peers(out, log=lambda line: None, root=root)
    text = (out / "report.md").read_text()
    assert text.count("## Deep-RL peers") == 1 and text.count("--refresh-peers") == 1
    assert text.index("## Table II") < text.index("## Deep-RL peers") < text.index("## Fig. 1")
    assert text.startswith("# title\n\n## Table II: beta\n\ntext\n\n") and \
        text.endswith("## Fig. 1: agents\n\nfigure")
    assert "| square4 | 7x7 | PPO (PufferLib) | 900 CPU s | 0, 1 | 7.90; 8.10 |" in text
    assert len(json.loads((out / "results.json").read_text())["deeprl"]) == 4
    assert (out / "report.html").is_file()
    assert main(["reproduce", "--out", str(tmp_path / "none"), "--refresh-peers"]) == 2
    assert "no finished reproduction here" in capsys.readouterr().err


def curriculum_run(root: Path, seed: int, mean: float | None) -> Path:
    """A square16 curriculum run folder as the benchmark leaves one (two stages; the last
    stage's summary only if ``mean`` is given: otherwise unfinished)."""
    folder = root / f"square16-gpomdp-seed{seed}"
    stages = []
    for k, (name, world, limit) in enumerate((("5x5", "5x5", 150.0), ("6x6", "6x6", 300.0))):
        config = TrainConfig.from_flat({"shape": "benchmarks/shapes/square16.txt",
                                        "world": world, "seed": seed, "time_limit": limit,
                                        "time_clock": "cpu"})
        stages.append({"name": name, "folder": f"{k + 1:02d}-{name}", "config": config.to_json()})
        (folder / stages[-1]["folder"]).mkdir(parents=True)
    (folder / "curriculum.json").write_text(json.dumps({"source": "x.toml", "stages": stages}))
    if mean is not None:
        (folder / "02-6x6" / "summary.json").write_text(json.dumps({
            "steps_to_goal_mean": mean, "steps_to_goal_sem": 0.2, "censored": 0,
            "final_eval_episodes": 1000, "eval_max_steps": 1_000_000}))
    return folder


def test_a_curriculum_run_is_read_from_its_last_stage_at_its_stages_budget(tmp_path):
    root = tmp_path / "runs"
    curriculum_run(root, 0, 12.5)
    curriculum_run(root, 1, 11.5)
    curriculum_run(root, 2, None)  # unfinished: passed over
    peers = deeprl_peers.collect(root)
    assert [(p["method"], p["seed"], p["budget"], p["clock"]) for p in peers] == [
        ("curriculum", 0, 450.0, "cpu"), ("curriculum", 1, 450.0, "cpu")]
    rows = [r for r in deeprl_peers.peer_rows(peers, []) if r[0] == "square16"]
    assert ("square16", "6x6", "gradient ascent (the benchmark's curriculum run)", "450 CPU s",
            "0, 1", "12.50; 11.50", "12.00", "1,000, cap 1,000,000") in rows
    (root / "square16-gpomdp-seed0" / "curriculum.json").write_text("{}")
    with pytest.raises(ShapeformError, match="not a curriculum record"):
        deeprl_peers.collect(root)
