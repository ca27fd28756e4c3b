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
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shapeform.corner import REGIONS, WALLS, preferred_corner
from shapeform.evaluate import DEFAULT_MAX_STEPS
from shapeform.figures import comparison
from shapeform.learn import rundir
from shapeform.parallel import Executor
from shapeform.studies import frame
from shapeform.studies.frame import Execution, GroupStudy, Results
from shapeform.studies.groups import (
    LABELS,
    METHODS,
    SHAPE,
    WORLD,
    Episodes,
    evaluate_group,
    group_seed,
    group_stats,
    train_group,
)
from shapeform.studies.reporting import Rendered, bootstrap_intervals, fmt, markdown_table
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


@dataclass(frozen=True)
class Consistency(GroupStudy):
    """The study's settings: ``groups`` groups per method trained into ``runs_dir``
    (``overrides``: method -> flat ``TrainConfig`` changes), each evaluated on the same
    ``episodes`` starts of ``seed``; ``label`` (the training level) heads the figure's
    title. A ``frame.Study``."""

    overrides: dict = field(default_factory=dict)
    label: str = ""
    run_job = staticmethod(run_group)

    def plan(self) -> list[GroupJob]:
        return [GroupJob(method, g, group_seed(self.seed, method, g),
                         self.runs_dir / f"{method}-{g}", dict(self.overrides.get(method, {})),
                         self.episodes, self.seed, self.max_steps)
                for method in METHODS for g in range(self.groups)]

    def lines(self, job: GroupJob, outcome: tuple[Episodes, float]) -> list[str]:
        ep, seconds = outcome
        s = group_stats(ep)
        how = "reused its run" if np.isnan(seconds) else f"trained in {seconds:.0f} s"
        return [(f"{LABELS[job.method]} group {job.group} (seed {job.seed}): {how}; mean "
                f"{fmt(s['mean'])}, median {fmt(s['median'])}, max {fmt(s['max'])}, "
                f"censored {s['censored']}")]

    def collect(self, jobs: Sequence[GroupJob], outcomes: Sequence[tuple[Episodes, float]],
                execution: Execution) -> Results[dict[tuple[str, int], Episodes]]:
        """Per group: its statistics and preferred corner; per method: the spread between
        its groups and the pooled tails with bootstrap intervals."""
        episodes = {(j.method, j.group): ep for j, (ep, _) in zip(jobs, outcomes)}
        per_group = [group_row(j, ep, seconds) for j, (ep, seconds) in zip(jobs, outcomes)]
        per_method = {}
        for method in METHODS:
            rows = [r for r in per_group if r["method"] == method]
            samples = [episodes[(method, g)].steps for g in range(self.groups)]
            per_method[method] = method_spread(rows, samples)
        summary = {"shape": SHAPE, "world": WORLD, "groups": self.groups,
                   "episodes": self.episodes, "seed": self.seed, "max_steps": self.max_steps,
                   "per_group": per_group, "per_method": per_method, **execution.fields(),
                   "label": self.label}
        return Results(summary, episodes)

    def render(self, results: Results[dict[tuple[str, int], Episodes]]) -> Rendered:
        summary, episodes = results.summary, results.data
        seeds = {(r["method"], r["group"]): r["seed"] for r in summary["per_group"]}
        rows = [(method, g, seeds[(method, g)], e, int(ep.steps[e]), int(ep.censored[e]),
                 ep.regions[e]) for (method, g), ep in episodes.items() for e in range(ep.n)]
        keys = ("method", "group", "seed", "mean", "median", "p90", "max", "sem", "censored",
                "preferred_corner", "in_corner", "train_seconds")
        return Rendered(
            tables={"episodes.csv": (("method", "group", "train_seed", "episode", "steps",
                                      "censored", "region"), rows),
                    "groups.csv": (keys, [[r[k] for k in keys] for r in summary["per_group"]])},
            summary=summary, texts={"summary.md": summary_markdown(summary)},
            figures={"fig5.png": lambda path: comparison.fig5_boxes(path, episodes, summary)})


def run_consistency(out: Path, groups: int = 5, episodes: int = 100, seed: int = 0,
                    max_steps: int = DEFAULT_MAX_STEPS, pg_overrides: dict | None = None,
                    hql_overrides: dict | None = None, log=print,
                    runs_dir: Path | None = None, executor: Executor | None = None,
                    label: str = "") -> dict:
    """Train, evaluate, and write the study's outputs into ``out`` (run folders into
    ``runs_dir``, default ``out/runs``); returns the summary. The groups run on
    ``executor`` (default: one after another here); ``label`` (the training level) heads
    the figure's title."""
    study = Consistency(out / "runs" if runs_dir is None else runs_dir, groups, episodes,
                        seed, max_steps, {"gpomdp": dict(pg_overrides or {}),
                                          "hql": dict(hql_overrides or {})}, label)
    return frame.run(study, out, executor, log).summary


def group_mean_cv(sample: list[np.ndarray], _pooled: np.ndarray) -> float:
    """The coefficient of variation of the group means (0 when their mean is 0)."""
    means = np.array([group.mean() for group in sample])
    return means.std(ddof=1) / means.mean() if means.mean() > 0 else 0.0


def group_cv_ci(samples: list[np.ndarray], rounds: int = 2000,
                seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of the coefficient of variation of the group means: resample
    the groups, then the episodes within each (``report.bootstrap_ci``'s two levels)."""
    if len(samples) < 2:
        return (0.0, 0.0)
    return bootstrap_intervals(samples, {"cv": group_mean_cv}, rounds, seed)["cv"]


def group_row(job: GroupJob, ep: Episodes, train_seconds: float) -> dict:
    """One group's line of the summary: its statistics, where its formations end and its
    training seconds (NaN: a finished run reused)."""
    counts = {r: ep.regions.count(r) for r in REGIONS}
    corner, basis = preferred_corner(counts)
    in_corner = sum(counts[c] for c in ("tl", "tr", "bl", "br"))
    return {"method": job.method, "group": job.group, "seed": job.seed, **group_stats(ep),
            "preferred_corner": corner, "corner_basis": basis, "in_corner": in_corner / ep.n,
            "on_wall": sum(counts[w] for w in WALLS) / ep.n, "train_seconds": train_seconds}


def method_spread(rows: list[dict], samples: list[np.ndarray]) -> dict:
    """One method's spread between its groups (``rows``: their summary lines) and its
    pooled tails (``samples``: each group's steps), with bootstrap intervals."""
    groups = len(rows)
    pooled = np.concatenate(samples).astype(np.float64)
    means = np.array([r["mean"] for r in rows])
    medians = np.array([r["median"] for r in rows])
    statistics = {     # one pass over the bootstrap resamples for every interval
        "pooled_median_ci": lambda _, x: np.median(x),
        "pooled_p90_ci": lambda _, x: np.percentile(x, 90),
        "pooled_p99_ci": lambda _, x: np.percentile(x, 99),
        "share_over_100_ci": lambda _, x: float(np.mean(x > 100)),
    }
    if len(samples) >= 2:
        statistics["group_mean_cv_ci"] = group_mean_cv
    cis = {"group_mean_cv_ci": (0.0, 0.0), **bootstrap_intervals(samples, statistics)}
    return {
        "group_mean_min": float(means.min()), "group_mean_max": float(means.max()),
        "group_mean_ratio": float(means.max() / means.min()),
        "group_mean_cv": float(means.std(ddof=1) / means.mean()) if groups > 1 else 0.0,
        "group_median_min": float(medians.min()),
        "group_median_max": float(medians.max()),
        "pooled_median": float(np.median(pooled)),
        "pooled_median_ci": cis["pooled_median_ci"],
        "pooled_p90": float(np.percentile(pooled, 90)),
        "pooled_p90_ci": cis["pooled_p90_ci"],
        "pooled_p99": float(np.percentile(pooled, 99)),
        "pooled_p99_ci": cis["pooled_p99_ci"],
        "share_over_100_ci": cis["share_over_100_ci"],
        "group_mean_cv_ci": cis["group_mean_cv_ci"],
        "pooled_max": float(pooled.max()),
        "share_over_100": float(np.mean(pooled > 100)),
        "censored": int(sum(r["censored"] for r in rows)),
        "corners": sorted({r["preferred_corner"] for r in rows}),
        "in_corner": float(np.mean([r["in_corner"] for r in rows])),
    }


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


