"""The comparison studies, end to end on tiny budgets: consistency (Fig. 5) trains and
evaluates groups; obstacles (Fig. 7) reuses those run folders; requirements (issue 23)
measures the committed groups under a perturbation."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from shapeform.cli import main
from shapeform.evaluate import episode_steps
from shapeform.parallel import ProcessExecutor
from shapeform.perturbations import Perturbations
from shapeform.policy import load_policy, uniform_policy
from shapeform.studies import groups, requirements
from shapeform.studies.consistency import group_cv_ci, run_consistency
from shapeform.studies.groups import find_runs
from shapeform.studies.obstacles import WORLDS, run_obstacles
from shapeform.studies.reporting import bootstrap_ci
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

TINY_PG = {"iterations": 1, "estimate_steps": 20_000, "eval_episodes": 20,
           "final_eval_episodes": 20}
TINY_HQL = {"hql_steps": 30_000, "hql_chunk": 10_000, "eval_episodes": 20,
            "final_eval_episodes": 20}


@pytest.fixture(scope="module")
def consistency_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("consistency")
    summary = run_consistency(out, groups=2, episodes=12, seed=0, max_steps=4000,
                              pg_overrides=TINY_PG, hql_overrides=TINY_HQL,
                              log=lambda *_: None)
    return out, summary


def _rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_consistency_writes_every_episode_and_the_plot(consistency_out):
    out, summary = consistency_out
    rows = _rows(out / "episodes.csv")
    assert len(rows) == 2 * 2 * 12
    assert {(r["method"], r["group"]) for r in rows} == {
        ("gpomdp", "0"), ("gpomdp", "1"), ("hql", "0"), ("hql", "1")}
    for r in rows:
        steps, censored = int(r["steps"]), int(r["censored"])
        assert 0 <= steps <= 4000 and censored in (0, 1)
        assert (r["region"] == "unfinished") == bool(censored)
        assert not censored or steps == 4000          # censored: kept, at the cap
    assert len(_rows(out / "groups.csv")) == 4
    assert (out / "fig5.png").read_bytes()[:4] == b"\x89PNG"
    text = (out / "summary.md").read_text()
    assert "pooled p90" in text and "HQL" in text and "gradient ascent" in text
    saved = json.loads((out / "summary.json").read_text())
    assert set(saved["per_method"]) == {"gpomdp", "hql"}
    assert summary["episodes"] == 12


def test_group_statistics_are_those_of_the_episodes(consistency_out):
    """Every group's figures, and each method's spread between groups, recomputed from
    episodes.csv (censored episodes at the cap)."""
    out, _ = consistency_out
    steps: dict[tuple[str, int], list[int]] = {}
    for r in _rows(out / "episodes.csv"):
        steps.setdefault((r["method"], int(r["group"])), []).append(int(r["steps"]))
    groups = {(r["method"], int(r["group"])): r for r in _rows(out / "groups.csv")}
    assert set(groups) == set(steps)
    for key, values in steps.items():
        x = np.array(values, dtype=float)
        row = groups[key]
        assert float(row["mean"]) == pytest.approx(x.mean())
        assert float(row["median"]) == pytest.approx(np.median(x))
        assert float(row["max"]) == x.max()
        assert float(row["sem"]) == pytest.approx(x.std(ddof=1) / np.sqrt(len(x)))
    saved = json.loads((out / "summary.json").read_text())
    for method, m in saved["per_method"].items():
        means = [np.mean(v) for (k, _), v in steps.items() if k == method]
        pooled = np.concatenate([v for (k, _), v in steps.items() if k == method])
        assert m["group_mean_min"] == pytest.approx(min(means))
        assert m["group_mean_max"] == pytest.approx(max(means))
        assert m["group_mean_ratio"] == pytest.approx(max(means) / min(means))
        assert m["pooled_median"] == pytest.approx(np.median(pooled))
        assert m["pooled_max"] == pooled.max()


def test_groups_are_distinct_and_runs_reusable(consistency_out):
    out, _ = consistency_out
    runs = find_runs([out / "runs"])
    assert [m for m, _ in runs] == ["gpomdp", "gpomdp", "hql", "hql"]
    pg0, pg1, hql = (load_policy(runs[i][1] / "policy.npz") for i in (0, 1, 2))
    assert not np.array_equal(pg0.theta, pg1.theta)
    assert hql.method == "hql" and hql.kind == "q"


def test_rerun_reuses_the_trained_groups(consistency_out, tmp_path):
    out, summary = consistency_out
    again = run_consistency(out, groups=2, episodes=12, seed=0, max_steps=4000,
                            pg_overrides=TINY_PG, hql_overrides=TINY_HQL, log=lambda *_: None)
    assert [g["mean"] for g in again["per_group"]] == [g["mean"] for g in summary["per_group"]]


def test_obstacles_from_the_cli_reusing_runs(consistency_out, tmp_path, capsys):
    out, _ = consistency_out
    dest = tmp_path / "obstacles"
    assert main(["study", "obstacles", "--out", str(dest), "--groups", "2", "--episodes",
                 "6", "--runs", str(out / "runs"), "--max-steps", "3000",
                 "--corner-episodes", "20"]) == 0
    printed = capsys.readouterr().out
    assert "paper: gradient ascent" in printed and "near-corner block" in printed
    rows = _rows(dest / "episodes.csv")
    assert len(rows) == (2 + 2 + 1) * len(WORLDS) * 6
    for r in rows:
        if r["world"] in ("corner-block", "near-corner-block"):
            assert r["world_spec"] == f"{r['world']}:{r['preferred_corner']}"
    assert any(r["censored"] == "1" for r in rows)   # the untrained group at 3,000 steps
    assert (dest / "fig7.png").read_bytes()[:4] == b"\x89PNG"
    assert not (dest / "runs").exists()              # nothing trained: all reused


def test_study_bad_input(tmp_path, capsys):
    assert main(["study", "obstacles", "--out", str(tmp_path), "--runs",
                 str(tmp_path / "missing")]) == 2
    assert "missing" in capsys.readouterr().err


def test_bootstrap_interval_covers_the_statistic():
    rng = np.random.default_rng(0)
    groups = [rng.geometric(1 / 30, 100) for _ in range(5)]
    lo, hi = bootstrap_ci(groups, np.median, rounds=300)
    assert lo <= np.median(np.concatenate(groups)) <= hi


def test_the_two_level_resamples_are_rng_choice_per_picked_group():
    """The intervals in docs/ were drawn with ``rng.choice``: the faster index draws give
    them exactly (and the group-CV interval draws the same resamples)."""
    rng = np.random.default_rng(1)
    groups = [rng.geometric(1 / 30, size).astype(float) for size in (40, 7, 100, 1)]
    draw = np.random.default_rng(3)
    values, cvs = [], []
    for _ in range(50):             # the resampling as it was written before
        picked = draw.integers(0, len(groups), len(groups))
        sample = [draw.choice(groups[g], len(groups[g])) for g in picked]
        values.append(np.percentile(np.concatenate(sample), 90))
        means = np.array([s.mean() for s in sample])
        cvs.append(means.std(ddof=1) / means.mean())
    expected = tuple(float(x) for x in np.percentile(values, [2.5, 97.5]))
    assert bootstrap_ci(groups, lambda x: np.percentile(x, 90), 50, 3) == expected
    assert group_cv_ci(groups, 50, 3) == tuple(float(x) for x in np.percentile(cvs, [2.5, 97.5]))


def test_parallel_groups_give_the_same_numbers(consistency_out, tmp_path):
    """The groups as jobs on worker processes: the same results as one after another."""
    out, serial = consistency_out
    parallel = run_consistency(tmp_path / "c", groups=2, episodes=12, seed=0, max_steps=4000,
                               pg_overrides=TINY_PG, hql_overrides=TINY_HQL,
                               log=lambda *_: None, executor=ProcessExecutor(2))
    assert parallel["per_group"] == [
        {**row, "train_seconds": p["train_seconds"]}
        for row, p in zip(serial["per_group"], parallel["per_group"])]
    kwargs = {"groups": 2, "episodes": 5, "max_steps": 3000, "runs": [out / "runs"],
              "corner_episodes": 20, "log": lambda *_: None}
    a = run_obstacles(tmp_path / "o1", **kwargs)
    b = run_obstacles(tmp_path / "o2", executor=ProcessExecutor(2), **kwargs)
    assert a["per_group"] == b["per_group"]
    assert json.dumps(a["groups_info"]) == json.dumps(b["groups_info"])   # NaN-safe


def test_an_evaluation_is_read_back_from_its_cache_only_for_the_same_key(tmp_path, monkeypatch):
    """``evaluate_group(cache=...)``: a second evaluation of the same group, world, starts
    and cap reads the episodes back (nothing is run); changing any of them runs anew."""

    task = make_task(load_world("corner-block:tr"), load_shape("square4"))
    policy = uniform_policy(task)
    first = groups.evaluate_group(task, policy, 12, 3, 400, tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    ran = []
    real = groups.formation_episodes

    def counting(*args, **kwargs):
        ran.append(args[2:])
        return real(*args, **kwargs)

    monkeypatch.setattr(groups, "formation_episodes", counting)
    again = groups.evaluate_group(task, policy, 12, 3, 400, tmp_path)
    assert ran == [] and np.array_equal(again.raw, first.raw)
    assert again.regions == first.regions and again.max_steps == 400
    fresh = groups.evaluate_group(task, policy, 12, 3, 400)     # no cache: run, the same
    assert np.array_equal(fresh.raw, first.raw) and fresh.regions == first.regions
    other_world = make_task(load_world("corner-block:tl"), load_shape("square4"))
    for args in [(task, policy, 12, 4, 400), (task, policy, 13, 3, 400),
                 (task, policy, 12, 3, 401), (other_world, policy, 12, 3, 400),
                 (task, None, 12, 3, 400),
                 (task.perturbed(Perturbations(slip=0.1)), policy, 12, 3, 400)]:
        groups.evaluate_group(*args, tmp_path)
    assert len(ran) == 1 + 6 and len(list(tmp_path.glob("*.npz"))) == 1 + 6


# --- the requirements study (issue 23) ----------------------------------------------------

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _works_up_to(rows, randoms):
    """The table's rule, recomputed from the rows: the largest level up to which the group
    stays within 2x its level-0 steps, uncensored and below the untrained group."""
    rows = sorted(rows, key=lambda r: float(r["level"]))
    base = float(rows[0]["mean"])
    best = ""
    for r in rows:
        random_mean = float(randoms[r["level"]]["mean"])
        if int(r["censored"]) or float(r["mean"]) > 2 * base or \
                not float(r["mean"]) < random_mean:
            break
        best = r["level"]
    return best


def test_requirements_command_end_to_end(tmp_path, capsys):
    out = tmp_path / "req"
    assert main(["study", "requirements", "--out", str(out), "--docs", str(DOCS),
                 "--quick"]) == 0
    printed = capsys.readouterr().out
    assert "works up to" in printed and "square4 trained at 20 %" in printed
    for name in ("levels.csv", "table.csv", "summary.json", "study.md"):
        assert (out / name).is_file()
    assert (out / "slip.png").read_bytes()[:4] == b"\x89PNG"
    rows = _rows(out / "levels.csv")
    names = {r["group"] for r in rows}
    assert {"square4", "plus5", "ring8", "square4 robust", "square4 HQL", "square4 control",
            "square4 trained at 20 %", "square4 untrained"} <= names
    assert {(r["group"], r["level"]) for r in rows} == {(g, x) for g in names
                                                        for x in ("0.0", "0.2")}
    for r in rows:
        assert 0 < float(r["mean"]) <= 20_000 and r["perturbation"] == "slip"
        held = float(r["share_held"])
        assert (r["kind"] == "random") == np.isnan(held)
        assert np.isnan(held) or 0.0 <= held <= 1.0
    table = _rows(out / "table.csv")
    assert {t["group"] for t in table} == names - {f"{s} untrained" for s in
                                                    ("square4", "plus5", "ring8")}
    for t in table:
        mine = [r for r in rows if r["group"] == t["group"]]
        randoms = {r["level"]: r for r in rows
                   if r["kind"] == "random" and r["shape"] == t["shape"]}
        assert t["largest_level"] == _works_up_to(mine, randoms)
        held = [r["level"] for r in sorted(mine, key=lambda r: float(r["level"]))]
        holding = [float(r["share_held"]) >= 0.95 for r in
                   sorted(mine, key=lambda r: float(r["level"]))]
        expect = held[holding.index(False) - 1] if False in holding else held[-1]
        assert t["holds_up_to"] == ("" if not holding[0] else expect)
        assert float(t["steps_at_0"]) == float(mine[0]["mean"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["levels"] == [0.0, 0.2] and summary["hold"] == 100


@pytest.mark.parametrize("args, words", [
    (["--perturbations", "wheel-fire"], "unknown perturbation"),
    (["--levels", "0", "1.5"], "outside [0, 1]"),
    (["--levels", "0.1"], "must include 0"),
])
def test_requirements_bad_input(tmp_path, capsys, args, words):
    code = main(["study", "requirements", "--out", str(tmp_path / "x"), "--docs",
                 str(DOCS), *args])
    err = capsys.readouterr().err
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_an_untrained_group_reads_no_sensor():
    """The requirements study measures the untrained groups once under the sensing
    perturbations (``requirements.SENSING``): their episodes are the unperturbed ones."""
    task = make_task(load_world("5x5"), load_shape("square4"))
    off = episode_steps(task, None, 30, 3, 5000)
    for name in requirements.SENSING:
        noisy = task.perturbed(requirements.perturbation_at(name, 0.3))
        assert np.array_equal(episode_steps(noisy, None, 30, 3, 5000), off)
    slipping = task.perturbed(requirements.perturbation_at("slip", 0.3))
    assert not np.array_equal(episode_steps(slipping, None, 30, 3, 5000), off)
