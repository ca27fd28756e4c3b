"""Fig. 5 study: how consistent are the groups a method learns?

``shapeform study consistency --out DIR [--groups 5] [--episodes 100]`` trains ``groups``
groups per method on square4 in 7x7 from scratch (gradient ascent with the learner's
defaults and ``--pg-iterations`` iterations, the paper's 10; HQL with the paper's settings,
5,000,000 steps), evaluates every group on the same ``episodes`` random starts (HQL
epsilon-greedily, as the paper), and writes into ``DIR``:

- ``episodes.csv``: one row per episode (method, group, training seed, episode, steps,
  censored, where the formation ended);
- ``groups.csv``: per group mean, median, p90, max, censored, preferred corner;
- ``fig5.png``: one box per group, like the paper's Fig. 5 (log scale; censored episodes
  as red crosses at the cap);
- ``summary.md`` and ``summary.json``: the group table, the per-method spread between
  groups and pooled tails with bootstrap intervals, and the paper's figures beside ours;
- ``runs/<method>-<g>`` (or under ``--runs-dir``): the run folders, reused when the
  study is run again.

Paper (section V-B, Fig. 5): similar medians (gradient ascent near 30, HQL 20-60) but HQL
with a larger spread between groups and longer tails (outliers up to about 1,600 steps,
gradient ascent's worst cases under about 100).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shapeform.atomic import write_json_atomic, write_text_atomic
from shapeform.corner import REGIONS, WALLS, preferred_corner
from shapeform.evaluate import DEFAULT_MAX_STEPS
from shapeform.figures import comparison
from shapeform.learn import rundir
from shapeform.parallel import Executor, SerialExecutor
from shapeform.studies.groups import (
    LABELS,
    METHODS,
    SHAPE,
    WORLD,
    Episodes,
    check_out,
    evaluate_group,
    group_seed,
    group_stats,
    train_group,
)
from shapeform.studies.reporting import bootstrap_ci, fmt, markdown_table, write_csv
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

OUTPUTS = ("episodes.csv", "groups.csv", "summary.md", rundir.SUMMARY, "fig5.png")
"""The files a consistency study writes into its folder (beside ``runs/``)."""
PAPER = {"gpomdp": "medians near 30, worst cases under about 100",
         "hql": "medians between about 20 and 60, outliers up to about 1,600"}


@dataclass(frozen=True)
class GroupJob:
    """One group's share of the study: train (or reuse) it, then evaluate it."""

    method: str
    group: int
    seed: int
    run_dir: Path
    overrides: dict
    episodes: int
    eval_seed: int
    max_steps: int


def run_group(job: GroupJob) -> tuple[Episodes, float]:
    """Train ``job``'s group and evaluate it; returns its episodes and training seconds
    (NaN for a finished run reused as it is).
    Module-level and seeded by the job alone, so any executor gives the same result."""
    start = time.perf_counter()
    finished = rundir.is_finished(job.run_dir)
    policy = train_group(job.method, job.seed, job.run_dir, job.overrides)
    seconds = float("nan") if finished else time.perf_counter() - start
    task = make_task(load_world(WORLD), load_shape(SHAPE))
    return evaluate_group(task, policy, job.episodes, job.eval_seed, job.max_steps), seconds


def run_consistency(out: Path, groups: int = 5, episodes: int = 100, seed: int = 0,
                    max_steps: int = DEFAULT_MAX_STEPS, pg_overrides: dict | None = None,
                    hql_overrides: dict | None = None, log=print,
                    runs_dir: Path | None = None, executor: Executor | None = None,
                    label: str = "") -> dict:
    """Train, evaluate, and write the study's outputs into ``out`` (run folders into
    ``runs_dir``, default ``out/runs``); returns the summary. The groups run on
    ``executor`` (default: one after another here); ``label`` (the training level) heads
    the figure's title."""
    check_out(out)
    began = time.perf_counter()
    runs_dir = out / "runs" if runs_dir is None else runs_dir
    overrides = {"gpomdp": dict(pg_overrides or {}), "hql": dict(hql_overrides or {})}
    jobs = [GroupJob(method, g, group_seed(seed, method, g), runs_dir / f"{method}-{g}",
                     overrides[method], episodes, seed, max_steps)
            for method in METHODS for g in range(groups)]

    def report(i: int, result: tuple[Episodes, float]) -> None:
        job, (ep, seconds) = jobs[i], result
        s = group_stats(ep)
        how = "reused its run" if np.isnan(seconds) else f"trained in {seconds:.0f} s"
        log(f"{LABELS[job.method]} group {job.group} (seed {job.seed}): {how}; mean "
            f"{fmt(s['mean'])}, median {fmt(s['median'])}, max {fmt(s['max'])}, censored "
            f"{s['censored']}")

    executor = executor or SerialExecutor()
    with executor:
        outcomes = executor.map(run_group, jobs, on_result=report)
    results = {(j.method, j.group): ep for j, (ep, _) in zip(jobs, outcomes)}
    seeds = {(j.method, j.group): j.seed for j in jobs}
    train_seconds = {(j.method, j.group): t for j, (_, t) in zip(jobs, outcomes)}
    summary = summarise(results, seeds, train_seconds, groups, episodes, seed, max_steps)
    summary["wall_seconds"] = time.perf_counter() - began
    summary["backend"], summary["workers"] = executor.backend, executor.workers
    summary["label"] = label
    write_outputs(out, results, seeds, summary)
    return summary


def group_cv_ci(samples: list[np.ndarray], rounds: int = 2000,
                seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of the coefficient of variation of the group means: resample
    the groups, then the episodes within each (``report.bootstrap_ci``'s two levels)."""
    if len(samples) < 2:
        return (0.0, 0.0)
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(rounds):
        picked = rng.integers(0, len(samples), len(samples))
        means = np.array([rng.choice(samples[g], len(samples[g])).mean() for g in picked])
        values.append(means.std(ddof=1) / means.mean() if means.mean() > 0 else 0.0)
    lo, hi = np.percentile(values, [2.5, 97.5])
    return float(lo), float(hi)


def summarise(results: dict[tuple[str, int], Episodes], seeds: dict, train_seconds: dict,
              groups: int, episodes: int, seed: int, max_steps: int) -> dict:
    per_group = []
    for (method, g), ep in results.items():
        counts = {r: ep.regions.count(r) for r in REGIONS}
        corner, basis = preferred_corner(counts)
        in_corner = sum(counts[c] for c in ("tl", "tr", "bl", "br"))
        per_group.append({"method": method, "group": g, "seed": seeds[(method, g)],
                          **group_stats(ep), "preferred_corner": corner,
                          "corner_basis": basis, "in_corner": in_corner / ep.n,
                          "on_wall": sum(counts[w] for w in WALLS) / ep.n,
                          "train_seconds": train_seconds[(method, g)]})
    per_method = {}
    for method in METHODS:
        rows = [r for r in per_group if r["method"] == method]
        samples = [results[(method, g)].steps for g in range(groups)]
        pooled = np.concatenate(samples).astype(np.float64)
        means = np.array([r["mean"] for r in rows])
        medians = np.array([r["median"] for r in rows])
        per_method[method] = {
            "group_mean_min": float(means.min()), "group_mean_max": float(means.max()),
            "group_mean_ratio": float(means.max() / means.min()),
            "group_mean_cv": float(means.std(ddof=1) / means.mean()) if groups > 1 else 0.0,
            "group_median_min": float(medians.min()),
            "group_median_max": float(medians.max()),
            "pooled_median": float(np.median(pooled)),
            "pooled_median_ci": bootstrap_ci(samples, np.median),
            "pooled_p90": float(np.percentile(pooled, 90)),
            "pooled_p90_ci": bootstrap_ci(samples, lambda x: np.percentile(x, 90)),
            "pooled_p99": float(np.percentile(pooled, 99)),
            "pooled_p99_ci": bootstrap_ci(samples, lambda x: np.percentile(x, 99)),
            "share_over_100_ci": bootstrap_ci(samples, lambda x: float(np.mean(x > 100))),
            "group_mean_cv_ci": group_cv_ci(samples),
            "pooled_max": float(pooled.max()),
            "share_over_100": float(np.mean(pooled > 100)),
            "censored": int(sum(r["censored"] for r in rows)),
            "corners": sorted({r["preferred_corner"] for r in rows}),
            "in_corner": float(np.mean([r["in_corner"] for r in rows])),
        }
    return {"shape": SHAPE, "world": WORLD, "groups": groups, "episodes": episodes,
            "seed": seed, "max_steps": max_steps, "per_group": per_group,
            "per_method": per_method}


def write_outputs(out: Path, results: dict[tuple[str, int], Episodes], seeds: dict,
                  summary: dict) -> None:
    rows = []
    for (method, g), ep in results.items():
        for e in range(ep.n):
            rows.append((method, g, seeds[(method, g)], e, int(ep.steps[e]),
                         int(ep.censored[e]), ep.regions[e]))
    write_csv(out / "episodes.csv",
              ("method", "group", "train_seed", "episode", "steps", "censored", "region"), rows)
    keys = ("method", "group", "seed", "mean", "median", "p90", "max", "sem", "censored",
            "preferred_corner", "in_corner", "train_seconds")
    write_csv(out / "groups.csv", keys, [[r[k] for k in keys] for r in summary["per_group"]])
    write_json_atomic(out / rundir.SUMMARY, summary)
    write_text_atomic(out / "summary.md", summary_markdown(summary))
    comparison.fig5_boxes(out / "fig5.png", results, summary)


def summary_markdown(summary: dict) -> str:
    head = ("group", "seed", "mean", "median", "p90", "max", "censored", "corner",
            "in a corner")
    group_rows = [(f"{LABELS[r['method']]} {r['group']}", r["seed"], fmt(r["mean"]),
                   fmt(r["median"]), fmt(r["p90"]), fmt(r["max"]), r["censored"],
                   r["preferred_corner"], f"{100 * r['in_corner']:.0f} %")
                  for r in summary["per_group"]]
    mhead = ("method", "group means (min-max)", "max/min", "CV of means",
             "group medians", "pooled median [95 % CI]", "pooled p90 [95 % CI]",
             "pooled p99", "pooled max", "> 100 steps", "censored", "paper")
    mrows = []
    for method, m in summary["per_method"].items():
        mrows.append((
            LABELS[method], f"{fmt(m['group_mean_min'])}-{fmt(m['group_mean_max'])}",
            f"{m['group_mean_ratio']:.2f}", f"{m['group_mean_cv']:.2f}",
            f"{fmt(m['group_median_min'])}-{fmt(m['group_median_max'])}",
            (f"{fmt(m['pooled_median'])} [{fmt(m['pooled_median_ci'][0])}, "
            f"{fmt(m['pooled_median_ci'][1])}]"),
            (f"{fmt(m['pooled_p90'])} [{fmt(m['pooled_p90_ci'][0])}, "
            f"{fmt(m['pooled_p90_ci'][1])}]"),
            fmt(m["pooled_p99"]), fmt(m["pooled_max"]), f"{100 * m['share_over_100']:.1f} %",
            m["censored"], PAPER[method]))
    return "\n".join([
        f"# Consistency study (Fig. 5): {summary['shape']} in {summary['world']}",
        "",
        (f"{summary['groups']} groups per method, {summary['episodes']} random starts each "
        f"(the same starts' seed {summary['seed']} for every group), step cap "
        f"{summary['max_steps']:,} (censored episodes count at the cap). HQL is evaluated "
        "epsilon-greedily (epsilon 0.1), as in the paper."),
        "", "## Per group", "", markdown_table(head, group_rows),
        "", "## Per method: spread between groups and tails", "",
        markdown_table(mhead, mrows),
        "", ("Intervals: two-level bootstrap (groups, then episodes), 2,000 rounds. "
        f"Study wall time: {summary.get('wall_seconds', float('nan')):,.0f} s, groups on "
        f"the {summary.get('backend')} executor ({summary.get('workers')} at a time)."), "",
    ])


