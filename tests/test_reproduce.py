"""``shapeform reproduce``: the smoke budget end to end, and the pieces its report is made of
(budgets, the ablation's steps, the verdicts, the self-contained HTML)."""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import fields
from pathlib import Path

from conftest import share_limits

from shapeform.cli import main
from shapeform.evaluate import steps_to_goal
from shapeform.learn import rundir
from shapeform.learn.config import ONE_CHAIN, TrainConfig
from shapeform.learn.run import eval_seed, train_job
from shapeform.parallel import make_executor
from shapeform.policy import load_policy, policy_task
from shapeform.studies import ablation, claims, reproduce_report
from shapeform.studies.reporting import to_html
from shapeform.studies.reproduce import (
    BUDGETS,
    TABLE1_COLUMNS,
    Budget,
    expected_seconds,
    independent_jobs,
    run_tables,
)
from shapeform.studies.reproduce_more import fig2_jobs, run_fig2_paper
from shapeform.studies.table1 import ROWS

OUTPUTS = ["report.md", "report.html", "table1.csv", "claims.csv", "config.json"] + [
    f"figures/fig{k}.png" for k in range(1, 8)] + ["figures/ablation.png",
                                                   "figures/episode.gif"]


def test_the_budgets_grow_from_smoke_to_paper():
    smoke, quick, paper = BUDGETS["smoke"], BUDGETS["quick"], BUDGETS["paper"]
    assert smoke.time_scale < quick.time_scale == 0.1 < paper.time_scale == 1.0
    assert len(quick.seeds) == len(paper.seeds) == 3
    assert paper.paper_iterations == quick.paper_iterations == 10
    assert paper.hql_steps == 5_000_000 and paper.train == quick.train == ONE_CHAIN
    for b in BUDGETS.values():
        TrainConfig.from_flat({**b.train, **b.ablation_changes})   # valid changes
    names = {f.name for f in fields(Budget)}
    assert {"ablation_seconds", "groups", "modelbased_horizons"} <= names


def test_the_ablation_goes_from_the_papers_algorithm_to_our_defaults():
    first, last = ablation.step_changes(0), ablation.step_changes(len(ablation.STEPS) - 1)
    assert first["schedule"] == "per-agent" and first["shared_policy"] is False
    assert first["estimate_steps"] > 0 and first["crn"] is False
    defaults = {**TrainConfig().flat(), **ONE_CHAIN}   # every step: one chain an estimate
    assert all(defaults[k] == v for k, v in last.items())     # every change undone
    assert set(ablation.PAPER_ALGORITHM) <= set(last)
    for k in range(1, len(ablation.STEPS)):       # one change at a time
        before, after = ablation.step_changes(k - 1), ablation.step_changes(k)
        changed = {key for key in after if after[key] != before[key]}
        assert changed and changed <= set(ablation.STEPS[k][1])


def _row(shape, beta, after, sem=1.0, paper_after="36", paper_table2="44"):
    return {"shape": shape, "beta": beta, "after_mean": after, "after_sem": sem,
            "before_mean": 9000.0, "paper_before": "9,290", "paper_after": paper_after,
            "paper_table2": paper_table2, "paper_time": "24 h", "train_seconds": 30.0}


def test_verdicts_come_from_the_numbers():
    table = [_row("square4", "0.9", 12.0), _row("square4", "0.5", 30.0),
             _row("line4", "0.9", 20.0), _row("line4", "0.5", 10.0)]
    assert claims.beta_claim(table, "cmd").verdict == claims.PARTLY
    table[1] = _row("square4", "0.5", 5.0)
    assert claims.beta_claim(table, "cmd").verdict == claims.HOLDS
    assert claims.beta_claim([], "cmd").verdict == claims.UNMEASURED
    level = {c.id: c.verdict for c in claims.table_claims(table[:1], "cmd")}
    assert level == {"T1-square4-learns-ours": claims.HOLDS,
                     "T1-square4-level-ours": claims.HOLDS, "T2-beta-ours": claims.UNMEASURED}
    assert claims.corner_claim("c", {"a": 0.95, "b": 0.6}, "x", "").verdict == claims.PARTLY
    assert claims.corner_claim("c", {"a": 0.95}, "x", "").verdict == claims.HOLDS
    assert claims.corner_claim("c", {"a": 0.2}, "x", "").verdict == claims.FAILS


def test_the_html_is_self_contained(tmp_path):
    from PIL import Image

    Image.new("RGB", (4, 4)).save(tmp_path / "f.png")
    page = to_html("# T\n\n| a | b |\n|---|---|\n| **1** | `x` |\n\n![f](f.png)\n\n- item"
                   "\n\n![g](gone.png) <script>x</script>", tmp_path, "A & B")
    assert "<table>" in page and "<strong>1</strong>" in page and "<code>x</code>" in page
    assert 'alt="f" src="data:image/png;base64,' in page and "<li>item</li>" in page
    assert "<em>missing figure gone.png</em>" in page and "<script>" not in page
    assert "<title>A &amp; B</title>" in page and "<h1>T</h1>" in page


def _csv(path):
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_smoke_reproduction_writes_every_output_and_resumes(tmp_path, capsys, line2_limits):
    out = tmp_path / "repro"
    share_limits(line2_limits, out)      # line2's exact limit, computed once a session
    assert main(["reproduce", "--budget", "smoke", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "[2/8] Tables I and II" in printed and "[8/8] claims and report" in printed
    for name in OUTPUTS:
        assert (out / name).is_file(), name
    rows = _csv(out / "table1.csv")
    assert set(TABLE1_COLUMNS) <= set(rows[0])
    assert {r["shape"] for r in rows if r["beta"] == "0.9"} == set(ROWS)
    assert {r["shape"] for r in rows if r["beta"] == "0.5"} == {"square4", "line4"}
    assert {r["preset"] for r in rows} == {"defaults", "paper"}       # Tables I-II at both
    assert len({r["policy"] for r in rows}) == len(rows)
    for r in rows:          # each shipped policy replays its run's final evaluation exactly
        policy = load_policy(out / r["policy"])
        assert (out / r["policy"]).stat().st_size < 300_000      # a shared table, once
        stats = steps_to_goal(policy_task(policy), policy, int(r["episodes"]),
                              eval_seed(int(r["seed"]), True), int(r["max_steps"]))
        assert math.isclose(stats.mean, float(r["after_mean"]), rel_tol=1e-12), r["policy"]
        assert math.isclose(stats.sem, float(r["after_sem"]), rel_tol=1e-9), r["policy"]
    for r in rows:          # the limit where the chain fits (line2 in 5x5), else empty
        assert (r["limit"] != "") == (r["shape"] == "line2" and r["preset"] == "defaults")
        if r["limit"]:
            limit, exact = float(r["limit"]), float(r["exact_after"])
            assert math.isclose(float(r["above_limit"]), exact / limit - 1)
            assert exact >= limit * (1 - 1e-6)      # no policy beats the best found by much
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "limit (exact)" in report
    assert "## Studies beyond the paper" in report and "(docs/requirements.md)" in report
    assert "## Deep-RL peers" in report and "| square4 | 7x7 | PPO (PufferLib) |" in report
    verdicts = {r["verdict"] for r in _csv(out / "claims.csv")}
    assert verdicts <= {claims.HOLDS, claims.PARTLY, claims.FAILS, claims.UNMEASURED}
    ids = {r["id"] for r in _csv(out / "claims.csv")}
    assert {"T2-beta-ours", "T2-beta-paper", "F5-tails-paper", "F5-tails-plateau",
            "F7-adapts-paper", "F3-corner-plateau", "VC-5x5-better", "VC-model-size",
            "VA-counts", "F2-slow-tail", "P32-robust-paper"} <= ids
    factorial = _csv(out / "studies" / "factorial" / "factorial.csv")
    assert {r["arm"] for r in factorial} >= {"paper-long", "ours", "ours-no-floor"}
    assert all(0 < float(r["min_chosen"]) <= 1 for r in factorial)
    assert (out / "studies" / "ablation" / "obstacles.csv").is_file()
    paper = json.loads((out / "runs" / "fig2-paper" / "line4-seed0" / "config.json").read_text())
    assert paper["preset"] == "paper"
    page = (out / "report.html").read_text(encoding="utf-8")
    assert not re.search(r'src="(?!data:)', page) and page.count("data:image/") >= 10
    assert json.loads((out / "config.json").read_text())["budget"]["name"] == "smoke"
    # the one pool trained every independent run as its stage builds it: each is finished
    # under the configuration the stage would train it with (another would be refused)
    assert "[1/8] the independent runs, longest first" in printed
    for config, folder in independent_jobs(out, BUDGETS["smoke"]):
        assert rundir.state(config, folder) == "finished", folder
    # resuming: the tables' stage again reuses every finished run (the reproduction is not
    # run a second time; each stage reuses its runs the same way, through ensure_trained)
    def run_files():        # every run folder's files (the study's own report aside)
        return {p: p.stat().st_mtime_ns for p in (out / "runs" / "table1").rglob("*")
                if p.parent != out / "runs" / "table1"}

    before = run_files()
    lines: list[str] = []
    run_tables(out, BUDGETS["smoke"], {"backend": "serial", "workers": 0}, lines.append)
    assert any("(reused)" in line for line in lines)
    assert run_files() == before and len(before) > 20
    # --refresh-limits rewrites the table and the report from results.json, training nothing
    limit_row = next(r for r in rows if r["limit"])
    assert main(["reproduce", "--out", str(out), "--refresh-limits"]) == 0
    again = next(r for r in _csv(out / "table1.csv") if r["policy"] == limit_row["policy"])
    assert again["above_limit"] == limit_row["above_limit"]      # the cached limit: the same
    assert "exact limits recomputed at commit" in (out / "report.md").read_text(encoding="utf-8")
    assert run_files() == before


def test_the_studies_beyond_the_paper_are_committed():
    root = Path(__file__).resolve().parents[1]
    for _, page, command, _ in reproduce_report.BEYOND:
        assert (root / page).is_file(), page
        assert command.startswith("shapeform study ")
    assert any("[docs/requirements.md](docs/requirements.md)" in line
               for line in reproduce_report.beyond_section())


def test_an_unknown_budget_is_refused(tmp_path, capsys):
    assert main(["reproduce", "--budget", "huge", "--out", str(tmp_path)]) == 2


def test_runs_trained_beforehand_in_one_pool_give_the_stages_the_same_numbers(tmp_path):
    """Fig. 2's paper-preset runs (iteration-limited, so reproducible draw for draw): trained
    by the stage itself, or first in a two-worker pool in ``expected_seconds`` order and
    then reused by the stage, they give the same curves and final evaluations."""
    b = BUDGETS["smoke"]
    alone = run_fig2_paper(tmp_path / "alone", b, {"backend": "serial", "workers": 0},
                           print, [{"shape": s, "before_mean": 1.0} for s in ROWS])
    jobs = sorted(fig2_jobs(tmp_path / "pool", b)[1], key=lambda j: -expected_seconds(j[0]))
    assert [j[0].shape for j in jobs] == ["ring8", "line4"]       # 8 agents cost more
    with make_executor("processes", 2) as executor:
        executor.map(train_job, jobs)
    pooled = run_fig2_paper(tmp_path / "pool", b, {"backend": "serial", "workers": 0},
                            print, [{"shape": s, "before_mean": 1.0} for s in ROWS])
    strip = [{k: v for k, v in r.items() if k != "folder"} for r in alone]
    assert strip == [{k: v for k, v in r.items() if k != "folder"} for r in pooled]
