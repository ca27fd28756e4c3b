"""What makes our Table I: from the paper's Algorithm 1 to our defaults, one change at a time.

Step 0 is the paper's MAGRADASCENT as the paper ran it (``PAPER_ALGORITHM``, the
``paper`` preset ``learn.config.PAPER``): the per-agent schedule, one table per agent, a
fixed ``T`` for every estimate, no floor under any action's probability (``theta_range``
0), no goal-rate guard in the line search, an independent simulation for each estimate (no
CRN), line searches free to halve and double as far as they like from a first step of 1
at every search, and none of version 0.2's learner changes (``learn.config.VERSION_0_1``).
Each later step adds one of our changes (``STEPS``), in order, so the last step is the
learner's defaults. The joint schedule comes before the shared table: with a shared table
the two schedules are one algorithm, so only there does the schedule's step test anything. Every configuration trains each row and seed
for the same wall-clock time; the table gives the final steps to goal (mean over seeds)
and each change's factor against the step before, so it says which changes carry the
headline.

Run folders: ``DIR/<step>/<shape>-seed<seed>`` (reused, resumed: ``ensure_trained``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shapeform.figures import comparison
from shapeform.learn.config import PAPER, PAPER_FIXED_T, TrainConfig
from shapeform.learn.run import train_job
from shapeform.parallel import Executor, SerialExecutor
from shapeform.studies.frame import Execution, Results
from shapeform.studies.groups import group_stats
from shapeform.studies.obstacles import MemberJob, run_member
from shapeform.studies.reporting import Rendered, fmt, markdown_table
from shapeform.studies.table1 import ROWS

PAPER_ALGORITHM = PAPER
"""Step 0, flat ``TrainConfig`` names: ``learn.config.PAPER``, the ``paper`` preset
(``VERSION_0_1``: none of the later learner's restarts, growing estimates or best-policy
choice; one chain per estimate, which every step keeps: chains change how an estimate is
cut up for the workers, not the algorithm)."""
_DEFAULTS = TrainConfig().flat()
STEPS = (
    ("paper's Algorithm 1", {}),
    ("+ joint schedule", {"schedule": "joint", "refresh": _DEFAULTS["refresh"]}),
    ("+ shared table", {"shared_policy": True}),
    ("+ adaptive T", {"estimate_steps": 0}),
    ("+ theta_range", {"theta_range": _DEFAULTS["theta_range"]}),
    ("+ rate_guard", {"rate_guard": _DEFAULTS["rate_guard"]}),
    ("+ CRN", {"crn": True}),
    ("+ step caps, first step reused, eps 1 s.e.", {k: _DEFAULTS[k] for k in (
        "step_min", "step_max", "max_brackets", "step_reuse", "sign_z")}),
    ("+ growing first estimates", {k: _DEFAULTS[k] for k in ("goals_start",
                                                             "shrink_probes")}),
    ("+ restarts on a stall", {k: _DEFAULTS[k] for k in ("restart_patience",
                                                         "polish_range", "polish_t",
                                                         "polish_after")}),
    ("+ best policy by training steps per goal (= our defaults)",
     {"select_by": _DEFAULTS["select_by"]}),
)
"""Each step's label and the changes it adds to the step before."""
ABLATION_SHAPES = ("square4", "ring8")


def step_changes(index: int, fixed_t: int = PAPER_FIXED_T) -> dict[str, Any]:
    """The flat configuration of step ``index`` (step 0, with ``fixed_t`` steps an
    estimate, plus every change up to it)."""
    changes = {**PAPER_ALGORITHM, "estimate_steps": fixed_t}
    for _, more in STEPS[1: index + 1]:
        changes.update(more)
    return changes


@dataclass(frozen=True)
class AblationRun:
    step: int
    shape: str
    seed: int
    after: float
    sem: float
    censored: int
    seconds: float
    iterations: int


@dataclass(frozen=True)
class Ablation:
    """The study's settings: every step, shape and seed trained for ``seconds`` into
    ``runs_dir/step<k>/<shape>-seed<seed>`` (``extra``: more flat fields for every run,
    e.g. smaller evaluations; step 0 with ``fixed_t`` steps an estimate). A
    ``frame.Study``: its jobs are ``(config, folder)`` for ``learn.run.train_job``, each
    on one core, so running as many at once as there are free cores keeps the wall-clock
    budgets equal."""

    runs_dir: Path
    shapes: tuple[str, ...] = ABLATION_SHAPES
    seeds: tuple[int, ...] = (0, 1, 2)
    seconds: float = 60.0
    extra: dict = field(default_factory=dict)
    fixed_t: int = PAPER_FIXED_T
    run_job = staticmethod(train_job)

    def keys(self) -> list[tuple[int, str, int]]:
        """``(step, shape, seed)`` of every run, in the jobs' order."""
        return [(index, shape, seed) for index in range(len(STEPS)) for shape in self.shapes
                for seed in self.seeds]

    def plan(self) -> list[tuple[TrainConfig, str]]:
        jobs = []
        for index, shape, seed in self.keys():
            flat = {**step_changes(index, self.fixed_t), **self.extra, "shape": shape,
                    "world": ROWS[shape].world, "seed": seed, "time_limit": self.seconds}
            jobs.append((TrainConfig.from_flat(flat, "ablation"),
                         str(self.runs_dir / f"step{index}" / f"{shape}-seed{seed}")))
        return jobs

    def lines(self, job: tuple[TrainConfig, str], outcome: tuple[dict[str, Any], float]
              ) -> list[str]:
        config, s = job[0], outcome[0]
        index = int(Path(job[1]).parent.name.removeprefix("step"))   # plan's folder
        return [(f"ablation step {index} ({STEPS[index][0]}) {config.shape} seed "
                 f"{config.seed}: {s['steps_to_goal_mean']:.2f} steps after "
                 f"{s['iterations']} iterations in {s['wall_seconds']:.0f} s")]

    def collect(self, jobs: Sequence[tuple[TrainConfig, str]],
                outcomes: Sequence[tuple[dict[str, Any], float]],
                execution: Execution) -> Results[list[AblationRun]]:
        """Every run's final evaluation, and per step and shape the mean over seeds and
        its factor against the step before (``summarise``)."""
        runs = [AblationRun(index, shape, seed, s["steps_to_goal_mean"],
                            s["steps_to_goal_sem"], s["censored"], s["wall_seconds"],
                            s["iterations"])
                for (index, shape, seed), (s, _) in zip(self.keys(), outcomes)]
        return Results({"rows": summarise(runs), **execution.fields()}, runs)

    def render(self, results: Results[list[AblationRun]]) -> Rendered:
        runs = results.data
        return Rendered(
            tables={"ablation.csv": (("step", "label", "shape", "seed", "after_mean",
                                      "after_sem", "censored", "train_seconds", "iterations"),
                                     [(r.step, STEPS[r.step][0], r.shape, r.seed, r.after,
                                       r.sem, r.censored, r.seconds, r.iterations)
                                      for r in runs])},
            figures={"ablation.png": lambda path: comparison.ablation_steps(
                path, runs, [label for label, _ in STEPS])})


def _obstacle_job(job: tuple[str, int, int, int]) -> dict[str, Any]:
    """One square4 ablation run's policy in every obstacle world: ``(folder, episodes,
    max_steps, corner_episodes)`` -> mean steps and censored episodes per world."""
    folder, episodes, max_steps, corner_episodes = job
    _, per_world, _ = run_member(MemberJob("gpomdp", 0, folder, None, {}, episodes, 0,
                                           max_steps, corner_episodes))
    return {w: group_stats(ep) for w, ep in per_world.items()}


def score_obstacles(out: str | Path, runs: Sequence[AblationRun], episodes: int,
                    max_steps: int, corner_episodes: int,
                    executor: Executor | None = None) -> list[dict[str, Any]]:
    """The square4 runs of the ablation scored on the obstacle study too: each policy in
    the empty world and the five obstacle worlds of Fig. 6 (corner worlds at its preferred
    corner), ``episodes`` starts each. One row per run and world."""
    mine = [r for r in runs if r.shape == "square4"]
    jobs = [(str(Path(out) / f"step{r.step}" / f"{r.shape}-seed{r.seed}"), episodes,
             max_steps, corner_episodes) for r in mine]
    executor = executor or SerialExecutor()
    with executor:
        results = executor.map(_obstacle_job, jobs)
    return [{"step": r.step, "seed": r.seed, "world": w, "mean": st["mean"],
             "censored": int(st["censored"]), "episodes": episodes}
            for r, per_world in zip(mine, results) for w, st in per_world.items()]


def obstacle_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Per step: the mean over seeds of the mean over the five obstacle worlds, the empty
    world's, and the share of obstacle-world episodes censored."""
    head = ("step", "seeds", "empty world: mean", "obstacle worlds: mean of means",
            "obstacle episodes censored")
    lines = []
    for index, (label, _) in enumerate(STEPS):
        r = [x for x in rows if x["step"] == index]
        if not r:
            continue
        obst = [x for x in r if x["world"] != "7x7"]
        empty = [x["mean"] for x in r if x["world"] == "7x7"]
        share = sum(x["censored"] for x in obst) / max(1, sum(x["episodes"] for x in obst))
        lines.append((label, len(empty), fmt(float(np.mean(empty))),
                      fmt(float(np.mean([x["mean"] for x in obst]))),
                      f"{100 * share:.0f} %"))
    return "\n".join([
        ("The square4 runs of every step, scored on the obstacle study (Fig. 7's worlds, "
         "corner worlds at each policy's preferred corner; censored episodes at the cap, so "
         "a mean with censored episodes is a lower bound)."), "",
        markdown_table(head, lines), ""])


def summarise(runs: Sequence[AblationRun]) -> list[dict[str, Any]]:
    """Per step and shape: the mean over seeds, its factor against the step before
    (below 1: the change helped) and whether it is the change that helped that shape most."""
    rows = []
    shapes = list(dict.fromkeys(r.shape for r in runs))
    for shape in shapes:
        previous = math.nan
        mine = []
        for index, (label, _) in enumerate(STEPS):
            afters = [r.after for r in runs if r.step == index and r.shape == shape]
            if not afters:
                continue
            mean = float(np.mean(afters))
            factor = mean / previous if math.isfinite(previous) and previous > 0 else math.nan
            seconds = [r.seconds for r in runs if r.step == index and r.shape == shape]
            mine.append({"step": index, "label": label, "shape": shape, "mean": mean,
                         "worst": float(max(afters)), "seeds": len(afters),
                         "train_seconds": float(np.mean(seconds)),
                         "factor": factor, "censored": sum(
                             r.censored for r in runs if r.step == index and r.shape == shape)})
            previous = mean
        factors = [r["factor"] for r in mine if math.isfinite(r["factor"])]
        best = min(factors) if factors else math.nan
        for r in mine:
            r["carries"] = bool(math.isfinite(r["factor"]) and r["factor"] < 0.5
                                or r["factor"] == best and best < 1)
        rows += mine
    return rows


def markdown(rows: Sequence[dict[str, Any]], seconds: float) -> str:
    head = ("step", "shape", "seeds", "training s (mean)", "steps to goal (mean)",
            "worst seed", "x the step before", "carries the headline")
    lines = [(r["label"], r["shape"], r["seeds"], f"{r.get('train_seconds', math.nan):.0f}",
              fmt(r["mean"]) + (f" ({r['censored']} censored: a lower bound)"
                                if r["censored"] else ""), fmt(r["worst"]),
              "-" if math.isnan(r["factor"]) else f"{r['factor']:.2f}",
              "**yes**" if r["carries"] else "") for r in rows]
    return "\n".join([
        (f"Every configuration trained each shape and seed for {seconds:g} s of wall-clock "
         "time; steps to goal of the best policy on the final evaluation. A factor below 1 "
         "is an improvement; 'carries' marks a change that at least halves the steps or "
         "is the shape's largest improvement. A run stops at the end of the first iteration "
         "past its budget: where one iteration takes longer than the budget (adaptive T on "
         "a barely trained ring8), the training-time column shows the overrun."), "",
        markdown_table(head, lines), ""])
