"""Fig. 7 study: how do trained groups cope with obstacles they never saw?

``shapeform study obstacles --out DIR [--groups 3] [--runs PATH ...]`` takes ``groups``
trained groups per method (from the run folders given with ``--runs``, for example a
consistency study's ``runs/``; missing ones are trained into ``DIR/runs``) and an
untrained group, finds each group's preferred corner in the empty 7x7 world (the corner
report, ``shapeform corner``), and evaluates every group on ``episodes`` random starts in
the empty world and in the five worlds of the paper's Fig. 6, the two corner worlds
mirrored to the group's preferred corner (the untrained group has none: it gets the
drawn, top-left, orientation; by symmetry any corner gives it the same distribution).

Outputs in ``DIR``: ``episodes.csv`` (one row per episode: method, group, preferred
corner, world, episode, steps, censored, where it ended), ``groups.csv`` (per group and
world: mean, median, max, censored), ``fig7.png`` (group means per world on a log scale,
like Fig. 7, the paper's ranges as shaded bars; a group with censored episodes is drawn as
a hollow upward triangle, its mean a lower bound), ``summary.md`` / ``summary.json`` (the
paper's figures beside ours, each method's worst world).

An episode that reaches the step cap is censored: kept, counted at the cap, flagged.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shapeform.corner import CORNER_WALLS, corner_report
from shapeform.evaluate import DEFAULT_MAX_STEPS
from shapeform.figures import comparison
from shapeform.learn import rundir
from shapeform.parallel import Executor
from shapeform.policy import Policy, load_policy
from shapeform.studies import frame
from shapeform.studies.frame import Execution, GroupStudy, Results
from shapeform.studies.groups import (
    LABELS,
    METHODS,
    SHAPE,
    WORLD,
    Episodes,
    evaluate_group,
    find_runs,
    group_seed,
    group_stats,
    train_group,
)
from shapeform.studies.reporting import Rendered, fmt, markdown_table
from shapeform.task import make_task
from shapeform.world import CORNER_WORLDS, load_shape, load_world

WORLDS = ("7x7", "corner-block", "near-corner-block", "center-block", "vertical-wall",
          "horizontal-wall")
WORLD_LABELS = {"7x7": "no obstacle", "corner-block": "corner block",
                "near-corner-block": "near-corner block", "center-block": "center block",
                "vertical-wall": "vertical wall", "horizontal-wall": "horizontal wall"}
PAPER = {
    # world: (gradient ascent, HQL, untrained), as read off Fig. 7 (../shared/paper)
    "7x7": ("35-50", "30-120", "~9,000"),
    "corner-block": ("1,000-2,000", "80-130", "~4,500"),
    "near-corner-block": ("13,000-20,000 (its worst)", "1,500-10,000", "~6,000"),
    "center-block": ("100-130", "500-1,500", "~9,000"),
    "vertical-wall": ("1,000-2,000", "200-400", "~9,000"),
    "horizontal-wall": ("1,000-2,500", "400; 25,000; 500,000 (its worst)", "~9,000"),
}
PAPER_RANGES = {
    "7x7": ((35, 50), (30, 120), (9000, 9000)),
    "corner-block": ((1000, 2000), (80, 130), (4500, 4500)),
    "near-corner-block": ((13000, 20000), (1500, 10000), (6000, 6000)),
    "center-block": ((100, 130), (500, 1500), (9000, 9000)),
    "vertical-wall": ((1000, 2000), (200, 400), (9000, 9000)),
    "horizontal-wall": ((1000, 2500), (400, 500000), (9000, 9000)),
}
KINDS = METHODS + ("random",)
OUTPUTS = ("episodes.csv", "groups.csv", "summary.md", rundir.SUMMARY, "fig7.png")
"""The files an obstacle study writes into its folder (beside ``runs/``)."""


def world_spec(world: str, corner: str) -> str:
    return f"{world}:{corner}" if world in CORNER_WORLDS else world


@dataclass(frozen=True)
class MemberJob:
    """One group's share of the study: its policy (a run folder to reuse, one to train,
    or none: untrained), its preferred corner, its evaluation in every world."""

    method: str
    group: int
    source: str
    train_seed: int | None
    overrides: dict
    episodes: int
    seed: int
    max_steps: int
    corner_episodes: int
    cache: str | None = None
    """A folder of evaluations to reuse (``groups.evaluate_group``), or None."""


def plan_members(runs_dir: Path, groups: int, seed: int, runs: list[Path],
                 overrides: dict[str, dict], episodes: int, max_steps: int,
                 corner_episodes: int, cache: str | None = None) -> list[MemberJob]:
    """``groups`` groups per method, run folders found under ``runs`` first (sorted by
    path), then new ones to train into ``runs_dir``; and the untrained group (``cache``:
    ``MemberJob.cache``)."""
    found = find_runs(runs)
    jobs = []
    for method in METHODS:
        mine = [path for m, path in found if m == method][:groups]
        for g in range(groups):
            reuse = g < len(mine)
            jobs.append(MemberJob(
                method, g, str(mine[g] if reuse else runs_dir / f"{method}-{g}"),
                None if reuse else group_seed(seed, method, g), overrides.get(method, {}),
                episodes, seed, max_steps, corner_episodes, cache))
    jobs.append(MemberJob("random", 0, "untrained", None, {}, episodes, seed, max_steps,
                          corner_episodes, cache))
    return jobs


def run_member(job: MemberJob) -> tuple[dict, dict[str, Episodes], list[str]]:
    """``(group info, episodes per world, log lines)`` of one group. Module-level and
    seeded by the job alone, so any executor gives the same result."""
    lines = []
    shape = load_shape(SHAPE)
    policy: Policy | None = None
    if job.method != "random":
        if job.train_seed is None:
            policy = load_policy(Path(job.source) / rundir.POLICY)
        else:
            start = time.perf_counter()
            finished = rundir.is_finished(job.source)
            policy = train_group(job.method, job.train_seed, Path(job.source), job.overrides)
            lines.append(f"{LABELS[job.method]} group {job.group}: "
                         + (f"reused the finished run in {job.source}" if finished else
                            f"trained in {time.perf_counter() - start:.0f} s"))
    if policy is None:
        corner, basis, in_corner, on_walls = "tl", "none", float("nan"), float("nan")
        lines.append("untrained group: no preferred corner; corner worlds as drawn (tl)")
    else:
        base = make_task(load_world(WORLD), shape)
        report = corner_report(base, policy, job.corner_episodes, job.seed)
        corner, basis = report.preferred, report.basis
        walls = CORNER_WALLS[corner]
        along = report.counts[walls[0]] + report.counts[walls[1]]
        in_corner = report.counts[corner] / report.episodes
        on_walls = along / report.episodes
        lines.append(f"{LABELS[job.method]} group {job.group}: preferred corner {corner} "
                     f"({basis}; {report.counts[corner]} of {report.episodes} formations; "
                     f"along its walls {along})")
    info = {"method": job.method, "group": job.group, "source": job.source,
            "corner": corner, "basis": basis, "in_corner": in_corner, "on_walls": on_walls}
    episodes = {}
    cache = None if job.cache is None else Path(job.cache)
    for world in WORLDS:
        spec = world_spec(world, corner)
        start = time.perf_counter()
        task = make_task(load_world(spec), shape)
        episodes[world] = ep = evaluate_group(task, policy, job.episodes, job.seed,
                                              job.max_steps, cache)
        s = group_stats(ep)
        lines.append(f"  {spec:<22} mean {fmt(s['mean']):>10}  max {fmt(s['max']):>10}  "
                     f"censored {s['censored']:>3}  ({time.perf_counter() - start:.0f} s)")
    return info, episodes, lines


@dataclass(frozen=True)
class Obstacles(GroupStudy):
    """The study's settings: ``groups`` groups per method (run folders found under
    ``runs`` first, the missing ones trained into ``runs_dir`` with ``overrides``: method
    -> flat changes) and the untrained group, each evaluated on ``episodes`` starts of
    ``seed`` in every world. A ``frame.Study``."""

    runs: tuple[Path, ...] = ()
    corner_episodes: int = 500
    overrides: dict = field(default_factory=dict)
    label: str = ""
    cache: Path | None = None
    """A folder of evaluations to reuse (``groups.evaluate_group``), or None."""
    run_job = staticmethod(run_member)

    def plan(self) -> list[MemberJob]:
        return plan_members(self.runs_dir, self.groups, self.seed, list(self.runs),
                            self.overrides, self.episodes, self.max_steps,
                            self.corner_episodes,
                            None if self.cache is None else str(self.cache))

    def lines(self, job: MemberJob, outcome: tuple[dict, dict[str, Episodes], list[str]]
              ) -> list[str]:
        return outcome[2]

    def collect(self, jobs: Sequence[MemberJob],
                outcomes: Sequence[tuple[dict, dict[str, Episodes], list[str]]],
                execution: Execution) -> Results[dict[tuple[str, int, str], Episodes]]:
        """Per group and world: its statistics; per method: its means per world, its
        worst obstacle world and group, and whether every episode completed."""
        info = [o[0] for o in outcomes]
        episodes = {(j.method, j.group, world): ep
                    for j, o in zip(jobs, outcomes) for world, ep in o[1].items()}
        corner_of = {(r["method"], r["group"]): r["corner"] for r in info}
        per_group = [{"method": method, "group": g, "world": world,
                      "world_spec": world_spec(world, corner_of[(method, g)]),
                      **group_stats(ep)} for (method, g, world), ep in episodes.items()]
        summary = {"shape": SHAPE, "groups": self.groups, "episodes": self.episodes,
                   "seed": self.seed, "max_steps": self.max_steps, "groups_info": info,
                   "per_group": per_group,
                   "per_method": {kind: method_worlds([r for r in per_group
                                                       if r["method"] == kind])
                                  for kind in KINDS},
                   **execution.fields(), "label": self.label}
        return Results(summary, episodes)

    def render(self, results: Results[dict[tuple[str, int, str], Episodes]]) -> Rendered:
        summary = results.summary
        corner_of = {(r["method"], r["group"]): r["corner"] for r in summary["groups_info"]}
        rows = [(method, g, corner_of[(method, g)], world,
                 world_spec(world, corner_of[(method, g)]), e, int(ep.steps[e]),
                 int(ep.censored[e]), ep.regions[e])
                for (method, g, world), ep in results.data.items() for e in range(ep.n)]
        keys = ("method", "group", "world", "world_spec", "mean", "median", "p90", "max",
                "sem", "censored")
        return Rendered(
            tables={"episodes.csv": (("method", "group", "preferred_corner", "world",
                                      "world_spec", "episode", "steps", "censored",
                                      "region"), rows),
                    "groups.csv": (keys, [[r[k] for k in keys] for r in summary["per_group"]])},
            summary=summary, texts={"summary.md": summary_markdown(summary)},
            figures={"fig7.png": lambda path: comparison.fig7_worlds(
                path, summary, WORLDS, WORLD_LABELS, PAPER_RANGES)})


def run_obstacles(out: Path, groups: int = 3, episodes: int = 100, seed: int = 0,
                  max_steps: int = DEFAULT_MAX_STEPS, runs: list[Path] | None = None,
                  corner_episodes: int = 500, overrides: dict[str, dict] | None = None,
                  log=print, runs_dir: Path | None = None,
                  executor: Executor | None = None, label: str = "",
                  cache: Path | None = None) -> dict:
    """Gather the groups, evaluate them in every world, write the outputs into ``out``
    (new run folders into ``runs_dir``, default ``out/runs``); returns the summary. The
    groups run on ``executor`` (default: one after another here); ``cache``: a folder of
    evaluations to reuse (``groups.evaluate_group``)."""
    study = Obstacles(out / "runs" if runs_dir is None else runs_dir, groups, episodes, seed,
                      max_steps, tuple(runs or ()), corner_episodes, dict(overrides or {}),
                      label, cache)
    return frame.run(study, out, executor, log).summary


def method_worlds(rows: list[dict]) -> dict:
    """One method's groups (``rows``: their lines per world): the means per world, the
    worst obstacle world and group, and whether every episode completed."""
    by_world = {}
    for world in WORLDS:
        w = [r for r in rows if r["world"] == world]
        by_world[world] = {"means": [r["mean"] for r in w],
                           "censored": int(sum(r["censored"] for r in w)),
                           "mean_of_means": float(np.mean([r["mean"] for r in w]))}
    obstacle = [w for w in WORLDS if w != "7x7"]
    worst = max(obstacle, key=lambda w: by_world[w]["mean_of_means"])
    worst_group = max(rows, key=lambda r: r["mean"])
    return {"by_world": by_world, "worst_world": worst,
            "worst_group": {k: worst_group[k] for k in ("group", "world", "mean", "censored")},
            "all_completed": all(r["censored"] == 0 for r in rows)}


def _means(m: dict, world: str) -> str:
    w = m["by_world"][world]
    text = ", ".join(fmt(x) for x in w["means"])
    return text + (f" ({w['censored']} censored)" if w["censored"] else "")


def summary_markdown(summary: dict) -> str:
    pm = summary["per_method"]
    head = ("world", "paper: gradient ascent", "ours: gradient ascent", "paper: HQL",
            "ours: HQL", "paper: untrained", "ours: untrained")
    rows = [(WORLD_LABELS[w], PAPER[w][0], _means(pm["gpomdp"], w), PAPER[w][1],
             _means(pm["hql"], w), PAPER[w][2], _means(pm["random"], w)) for w in WORLDS]
    ghead = ("group", "source", "preferred corner", "basis", "formations in that corner",
             "along its two walls")
    grows = [(f"{LABELS[r['method']]} {r['group']}", r["source"], r["corner"], r["basis"],
              "-" if r["method"] == "random" else f"{100 * r['in_corner']:.0f} %",
              "-" if r["method"] == "random" else f"{100 * r['on_walls']:.0f} %")
             for r in summary["groups_info"]]
    whead = ("method", "worst obstacle world (mean of group means)", "worst group",
             "every episode completed")
    wrows = []
    for kind in KINDS:
        m = pm[kind]
        wg = m["worst_group"]
        wrows.append((LABELS[kind],
                      (f"{WORLD_LABELS[m['worst_world']]} "
                      f"({fmt(m['by_world'][m['worst_world']]['mean_of_means'])})"),
                      (f"{wg['group']} in {WORLD_LABELS[wg['world']]}: {fmt(wg['mean'])}"
                      f"{' (censored ' + str(wg['censored']) + ')' if wg['censored'] else ''}"),
                      "yes" if m["all_completed"] else "no"))
    return "\n".join([
        f"# Obstacle study (Fig. 7): {summary['shape']}, trained in an empty 7x7 grid",
        "",
        (f"Mean steps to goal per group over {summary['episodes']} random starts (seed "
        f"{summary['seed']}), step cap {summary['max_steps']:,}: a censored episode counts "
        "at the cap, so a mean with censored episodes is a lower bound. Corner worlds are "
        "mirrored to each group's preferred corner. HQL acts epsilon-greedily (0.1)."),
        "", markdown_table(head, rows), "", "## Groups", "", markdown_table(ghead, grows),
        "", "## Worst cases", "", markdown_table(whead, wrows), "",
        (f"Study wall time: {summary.get('wall_seconds', float('nan')):,.0f} s, groups on the "
        f"{summary.get('backend')} executor ({summary.get('workers')} at a time)."), "",
    ])


