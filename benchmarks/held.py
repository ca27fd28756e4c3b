"""The held-policy curve: what each run would return at training time t, measured well.

``benchmarks.deeprl --held`` has every run write the policy it holds at each ``--at`` time
(``shapeform.learn.snapshots``: its best choice among the iterations or checkpoints
finished by then; a time after the run's end: the returned policy). This module measures
those files by one measure for every method:

- exactly where the task's absorbing chain is small enough (``shapeform.exact``: line2
  in 5x5), so that no evaluation's luck is in the figure;
- else on ``episodes`` random starts of one fixed seed (``SEED``, Table I's; the same
  starts for every method, time and seed), step cap ``max_steps``.

Unlike the best-so-far curve of the per-iteration evaluations (200 starts, a different
measure for PPO and for our learner), a difference here is a difference of the policies.
"""

from __future__ import annotations

import math
from pathlib import Path

from benchmarks.anytime import wins
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.exact import build_chain, exact_steps
from shapeform.policy import load_policy
from shapeform.task import Task

SEED = 2
"""The starts' seed (``shapeform eval --episodes 10000 --seed 2``: Table I's figures)."""
MAX_STEPS = 1_000_000
"""The step cap of a sampled measure (``shapeform eval``'s)."""


class Measure:
    """One task's measure of a policy: exact where the chain builds, else sampled."""

    def __init__(self, task: Task, episodes: int, max_steps: int) -> None:
        self.task, self.episodes, self.max_steps = task, episodes, max_steps
        try:
            self.chain = build_chain(task)
        except ShapeformError:
            self.chain = None

    @property
    def label(self) -> str:
        return "exact" if self.chain is not None else f"{self.episodes:,} starts (seed {SEED})"

    def __call__(self, path: Path) -> float:
        policy = load_policy(path)
        if self.chain is not None:
            return exact_steps(self.task, policy, chain=self.chain)
        return steps_to_goal(self.task, policy, self.episodes, SEED, self.max_steps).mean


def held_curve(files: dict[float, Path], times: list[float], measure: Measure) -> list[float]:
    """A run's held policies (``learn.snapshots.read_snapshots``) at each of ``times``
    measured (nan: no file for that time, no iteration had finished by then)."""
    return [measure(files[t]) if t in files else math.nan for t in times]


def report(curves: dict[tuple[str, str], list[list[float]]], labels: dict[str, str],
           tasks: list[str], methods: list[str], times: list[float],
           peers: tuple[str, ...]) -> dict[str, dict]:
    """Print the held-policy table (mean over the seeds with a file at every time) and
    the "gpomdp <= peer" rows; returns "task method" -> {"measure", "seeds", "mean",
    "per_seed"} for ``--json``."""
    found: dict[str, dict] = {}
    print("\nheld policy at training time t (what the run returns if stopped at t), mean "
          "over the seeds, each measured exactly (line2) or on the same random starts")
    print("| task | method | measure | seeds | " + " | ".join(f"{t:g} s" for t in times) + " |")
    print("|---|---|---|---|" + "---|" * len(times))
    for name in tasks:
        means: dict[str, list[float]] = {}
        for method in methods:
            runs = curves.get((name, method), [])
            if not runs:
                continue
            mean = [math.nan if any(math.isnan(r[i]) for r in runs) else
                    sum(r[i] for r in runs) / len(runs) for i in range(len(times))]
            means[method] = mean
            found[f"{name} {method}"] = {
                "measure": labels[name], "seeds": len(runs),
                "mean": [None if math.isnan(v) else v for v in mean],
                "per_seed": [[None if math.isnan(v) else v for v in r] for r in runs]}
            print(f"| {name} | {method} | {labels[name]} | {len(runs)} | " + " | ".join(
                "-" if math.isnan(v) else f"{v:,.4f}" for v in mean) + " |")
        for peer in (m for m in means if m in peers):
            if "gpomdp" in means:
                print(f"| {name} | gpomdp <= {peer} | | | "
                      + " | ".join(wins(means["gpomdp"], means[peer])) + " |")
    return found
