"""Level (b) taken apart: which of its changes make gradient ascent fail in the obstacle
worlds (issue 21).

Level (b) of the reproduction trains square4 groups with our defaults, which change many
settings of the paper's Algorithm 1 at once. This study trains ``groups`` groups of each of
a few configurations (``ARMS``) for level (b)'s time, with the same training seeds and the
same evaluation starts, and reports for each group:

- how deterministic it is: the smallest probability of its chosen (most probable) action
  over the observations it visits, and the mean entropy of its action distribution over
  those visits (``determinism``: visits counted by simulating its own episodes in the
  empty world);
- its deadlock rate in each world: the share of its evaluation episodes censored at the
  step cap (``obstacles``' worlds, each group's corner worlds drawn at its preferred
  corner), and its mean steps.

Outputs in ``OUT``: ``factorial.csv`` (one row per arm, group and world) and
``factorial.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shapeform.learn import rundir
from shapeform.parallel import Executor
from shapeform.policy import Policy, load_policy
from shapeform.studies import frame
from shapeform.studies.frame import Execution, GroupStudy, Results
from shapeform.studies.groups import group_seed, group_stats
from shapeform.studies.obstacles import WORLDS, MemberJob, run_member
from shapeform.studies.reporting import Rendered, markdown_table
from shapeform.studies.roles import VISIT_GROUPS, VISIT_STEPS, visit_counts

MIN_VISITS = 20
"""The smallest P(chosen) is taken over the observations visited at least this often (a
row visited once or twice is still near its initial, uniform, value)."""


def determinism(policy: Policy, seed: int = 0, steps: int = VISIT_STEPS,
                groups: int = VISIT_GROUPS) -> dict[str, float]:
    """Over the (agent, observation) pairs a policy visits in its own episodes in the
    empty 7x7 world (``roles.visit_counts``: ``groups`` groups of ``steps`` steps each,
    fresh starts after every goal, at most 1,000 steps an episode): the smallest
    probability of the chosen (most probable) action over the observations visited at least
    ``MIN_VISITS`` times, its visit-weighted mean, the visit-weighted mean of the least
    probable action's probability (the floor: near 0, the agent is frozen in its choice)
    and the visit-weighted mean entropy (nats) of the action distribution."""
    probs, visits = visit_counts(policy, seed, steps, groups)
    seen = visits > 0
    often = visits >= MIN_VISITS
    if not often.any():
        often = seen
    chosen = probs.max(axis=-1)
    entropy = -np.sum(np.where(probs > 0, probs * np.log(np.maximum(probs, 1e-300)), 0.0),
                      axis=-1)
    w = visits[seen] / visits[seen].sum()
    return {"min_chosen": float(chosen[often].min()),
            "mean_chosen": float(np.sum(w * chosen[seen])),
            "mean_floor": float(np.sum(w * probs.min(axis=-1)[seen])),
            "mean_entropy": float(np.sum(w * entropy[seen])),
            "visited_observations": int(seen.sum())}


@dataclass(frozen=True)
class Arm:
    name: str
    words: str
    overrides: dict[str, Any]


def arms(paper: dict[str, Any], ours: dict[str, Any]) -> list[Arm]:
    """The factorial's configurations from the paper preset's and level (b)'s gradient
    ascent overrides (both with level (b)'s time limit)."""
    return [
        Arm("paper-long", "the paper preset, trained as long as level (b)", paper),
        Arm("ours", "level (b): our defaults (one shared table, joint schedule)", ours),
        Arm("ours-independent", "our defaults with one table per agent",
            {**ours, "shared_policy": False}),
        Arm("ours-independent-per-agent", "our defaults, one table per agent, the per-agent "
            "schedule", {**ours, "shared_policy": False, "schedule": "per-agent"}),
        Arm("ours-no-floor", "our defaults with theta_range and polish_range off",
            {**ours, "theta_range": 0.0, "polish_range": 0.0}),
    ]


@dataclass(frozen=True)
class FactorialJob:
    """One group of one arm: its obstacle-study member and the seed of its visits."""

    arm: str
    member: MemberJob
    visit_seed: int


def run_group(job: FactorialJob) -> tuple[dict, dict, dict[str, float], list[str]]:
    """The group's obstacle-study share (trained or reused), its statistics per world and
    its determinism; seeded by the job alone."""
    info, episodes, lines = run_member(job.member)
    policy = load_policy(Path(job.member.source) / rundir.POLICY)
    stats = {w: group_stats(ep) for w, ep in episodes.items()}
    return info, stats, determinism(policy, job.visit_seed), lines


Outcome = tuple[dict, dict, dict[str, float], list[str]]
"""A group's share: its obstacle-study info, statistics per world, determinism, log."""


@dataclass(frozen=True)
class Factorial(GroupStudy):
    """The study's settings: ``groups`` gradient-ascent groups per arm (seeds as the
    obstacle study's: ``group_seed``) trained into ``runs_dir/<arm>`` (``reuse``: arm name
    -> a folder holding that arm's ``gpomdp-<g>`` runs already, level (b)'s), each
    evaluated in every world on the same starts. A ``frame.Study``."""

    arms: tuple[Arm, ...] = ()
    corner_episodes: int = 500
    reuse: dict = field(default_factory=dict)
    cache: Path | None = None
    """A folder of evaluations to reuse (``groups.evaluate_group``: a reused arm's groups
    were evaluated on these starts by the obstacle study), or None."""
    run_job = staticmethod(run_group)

    def plan(self) -> list[FactorialJob]:
        jobs = []
        for arm in self.arms:
            base = self.reuse.get(arm.name, self.runs_dir / arm.name)
            for g in range(self.groups):
                source = Path(base) / f"gpomdp-{g}"
                member = MemberJob("gpomdp", g, str(source), group_seed(self.seed, "gpomdp", g),
                                   arm.overrides, self.episodes, self.seed, self.max_steps,
                                   self.corner_episodes,
                                   None if self.cache is None else str(self.cache))
                jobs.append(FactorialJob(arm.name, member, self.seed + g))
        return jobs

    def lines(self, job: FactorialJob, outcome: Outcome) -> list[str]:
        return [f"factorial {job.arm} group {job.member.group}: " + "; ".join(outcome[3][:1])]

    def collect(self, jobs: Sequence[FactorialJob], outcomes: Sequence[Outcome],
                execution: Execution) -> Results[None]:
        """One row per arm, group and world: its mean, censored share, determinism and
        training."""
        rows = []
        for job, (info, stats, det, _) in zip(jobs, outcomes):
            g = job.member.group
            summary = rundir.read_summary(Path(info["source"]))
            for world in WORLDS:
                st = stats[world]
                rows.append({"arm": job.arm, "group": g, "world": world,
                             "corner": info["corner"], "mean": st["mean"],
                             "censored": int(st["censored"]), "episodes": self.episodes,
                             "censored_share": st["censored"] / self.episodes,
                             **{key: det[key] for key in ("min_chosen", "mean_chosen",
                                                          "mean_floor", "mean_entropy")},
                             "train_seconds": summary["wall_seconds"],
                             "iterations": summary["iterations"]})
        return Results({"rows": rows}, None)

    def render(self, results: Results[None]) -> Rendered:
        rows = results.summary["rows"]
        columns = tuple(rows[0]) if rows else ()
        return Rendered(tables={"factorial.csv": (columns, [[r[c] for c in columns]
                                                            for r in rows])},
                        texts={"factorial.md": markdown(rows, list(self.arms),
                                                        self.max_steps)})


def run_factorial(out: Path, arm_list: list[Arm], groups: int, episodes: int, seed: int,
                  max_steps: int, corner_episodes: int, runs_dir: Path,
                  executor: Executor | None = None,
                  log: Callable[[str], None] = print,
                  reuse: dict[str, Path] | None = None,
                  cache: Path | None = None) -> list[dict[str, Any]]:
    """Train (or reuse) ``groups`` gradient-ascent groups per arm, evaluate each in every
    world on the same starts, measure its determinism and write ``factorial.csv`` and
    ``factorial.md`` into ``out`` (``Factorial``; ``cache``: ``Factorial.cache``). Returns
    one row per arm, group and world."""
    study = Factorial(runs_dir, groups, episodes, seed, max_steps, tuple(arm_list),
                      corner_episodes, dict(reuse or {}), cache)
    return frame.run(study, out, executor, log).summary["rows"]


def markdown(rows: list[dict[str, Any]], arm_list: list[Arm], max_steps: int) -> str:
    """Per arm and group: determinism, training, and the share censored in each world."""
    head = ("arm", "group", "training s (iterations)", "smallest P(chosen)",
            "mean P(chosen)", "mean floor", "mean entropy (nats)",
            *(f"{w}: censored" for w in WORLDS), "mean steps over worlds")
    lines = []
    for arm in arm_list:
        for g in sorted({r["group"] for r in rows if r["arm"] == arm.name}):
            mine = [r for r in rows if r["arm"] == arm.name and r["group"] == g]
            by = {r["world"]: r for r in mine}
            first = mine[0]
            lines.append((arm.name, g, f"{first['train_seconds']:.0f} ({first['iterations']})",
                          f"{first['min_chosen']:.4f}", f"{first['mean_chosen']:.3f}",
                          f"{first['mean_floor']:.2e}",
                          f"{first['mean_entropy']:.3f}",
                          *(f"{100 * by[w]['censored_share']:.0f} %" for w in WORLDS),
                          f"{np.mean([by[w]['mean'] for w in WORLDS]):,.0f}"))
    words = "\n".join(f"- `{a.name}`: {a.words}" for a in arm_list)
    return "\n".join([
        "# Level (b) taken apart", "",
        ("Gradient-ascent groups of square4 in 7x7 per configuration (arm), the same "
         "training seeds and the same evaluation starts; every group trained for level "
         "(b)'s time. \"P(chosen)\" is the probability of the most probable action at an "
         "observation the group visits in its own episodes (empty world; the smallest over "
         f"observations visited at least {MIN_VISITS} times); \"floor\" the probability of "
         "the least probable action; the mean and the entropy are visit-weighted. \"censored\" is the share of the world's episodes that did not "
         f"finish within {max_steps:,} steps (a deadlock or a near one)."), "",
        words, "", markdown_table(head, lines), ""])


def arm_summary(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per arm: the smallest P(chosen) and mean entropy over its groups, the share of
    obstacle-world episodes censored and of empty-world ones."""
    out = {}
    for arm in dict.fromkeys(r["arm"] for r in rows):
        mine = [r for r in rows if r["arm"] == arm]
        obst = [r for r in mine if r["world"] != "7x7"]
        empty = [r for r in mine if r["world"] == "7x7"]
        out[arm] = {
            "min_chosen": float(min(r["min_chosen"] for r in mine)),
            "mean_entropy": float(np.mean([r["mean_entropy"] for r in mine])),
            "mean_chosen": float(np.mean([r["mean_chosen"] for r in mine])),
            "mean_floor": float(np.mean([r["mean_floor"] for r in mine])),
            "obstacle_censored_share": (sum(r["censored"] for r in obst)
                                        / max(1, sum(r["episodes"] for r in obst))),
            "empty_censored_share": (sum(r["censored"] for r in empty)
                                     / max(1, sum(r["episodes"] for r in empty))),
            "obstacle_mean": float(np.mean([r["mean"] for r in obst])) if obst else math.nan}
    return out
