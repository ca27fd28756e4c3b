"""Robust groups: trained over a distribution of worlds, tested in worlds they never saw.

``shapeform study robust --out DIR`` trains ``groups`` square4 groups per learner (gradient
ascent and HQL) on the training distribution (``TRAINING``, ``shapeform.worldset``'s
generator; the Fig. 6 worlds are held out) and as many in the empty 7x7 world only, and
evaluates every group, and an untrained one, on ``episodes`` random starts in:

- the empty 7x7 world;
- the five Fig. 6 worlds, the two corner ones at all four corners (the group's preferred
  corner, from its corner report in the empty world, is marked);
- ``held_out`` random worlds of another seed (``HELD_OUT``: 6x6 to 9x9), none of them in
  the training set.

Outputs in ``DIR``: ``groups.csv`` (per group and world: mean, median, p90, max, sem,
censored), ``summary.json``, ``summary.md`` (the tables), ``robust.png`` (the Fig. 7-style
plot: group means per world on a log scale, robust groups filled, empty-world groups
hollow). New run folders go to ``DIR/runs`` (``<method>-<training>-<group>``), finished
ones are reused. An episode that reaches the step cap is censored and counted at the cap,
so a mean with censored episodes is a lower bound.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from shapeform.corner import corner_report
from shapeform.evaluate import DEFAULT_MAX_STEPS
from shapeform.figures import comparison
from shapeform.learn import rundir
from shapeform.learn.config import ONE_CHAIN, TrainConfig
from shapeform.learn.run import ensure_trained
from shapeform.parallel import Executor
from shapeform.policy import Policy, load_policy
from shapeform.studies import frame
from shapeform.studies.frame import Execution, GroupStudy, Results
from shapeform.studies.groups import (
    LABELS,
    METHODS,
    SHAPE,
    WORLD,
    evaluate_group,
    group_seed,
    group_stats,
)
from shapeform.studies.reporting import Rendered, fmt, markdown_table
from shapeform.task import make_task
from shapeform.world import CORNERS, World, load_shape, load_world
from shapeform.worldset import RandomWorlds, held_out_random, load_world_set

TRAINING = "random:size=5-9,count=500,seed=0,blocks=3,block=3,walls=1,gaps=1-2"
"""The training distribution of the study's robust groups (``shapeform.worldset``)."""
HELD_OUT = RandomWorlds(size=(6, 9), count=20, seed=1_000)
"""The held-out random worlds: another seed, 6x6 to 9x9, none in the training set."""
VALIDATION = RandomWorlds(size=(6, 9), count=20, seed=2_000)
"""Random worlds to choose between training settings on, so that the held-out ones stay
unseen by every choice (``benchmarks/robust.py --validation``)."""
RESET_AFTER = 2000
"""The study's training runs give up a start after this many steps (``reset_after``)."""
GPOMDP_SETTINGS = {"restart_patience": 0, "goals_per_estimate": 5000.0, "theta_range": 4.0,
                   **ONE_CHAIN}
"""Gradient ascent's settings in the study (both trainings): one ascent, no restarts (on a
world set the estimates are noisy and restarts threw away progress), longer estimates,
and a higher floor under every action's probability (fewer deadlocks; docs/robust.md); one
chain per estimate, as the settings were chosen with (groups run one per worker)."""
FIG6 = ("center-block", "vertical-wall", "horizontal-wall")
CORNER_FIG6 = ("corner-block", "near-corner-block")
TRAININGS = ("robust", "empty")
TRAINING_LABELS = {"robust": "world distribution", "empty": "empty 7x7 only",
                   "none": "untrained"}
OUTPUTS = ("groups.csv", "summary.md", rundir.SUMMARY, "robust.png")


def fixed_worlds() -> list[str]:
    """The named test worlds: the empty one, then Fig. 6's, corner ones at each corner."""
    return ([WORLD] + [f"{w}:{c}" for w in CORNER_FIG6 for c in CORNERS] + list(FIG6))


@dataclass(frozen=True)
class GroupTraining:
    """Each group's training: gradient ascent's wall time, HQL's steps, and the training
    run's ``reset_after`` (both learners, both trainings)."""

    gpomdp_seconds: float = 240.0
    hql_steps: int = 1_100_000_000
    reset_after: int = RESET_AFTER

    def changes(self, method: str) -> dict:
        if method == "gpomdp":
            return {"time_limit": self.gpomdp_seconds, "reset_after": self.reset_after,
                    **GPOMDP_SETTINGS}
        return {"hql_steps": self.hql_steps, "hql_chunk": self.hql_steps,
                "reset_after": self.reset_after}


@dataclass(frozen=True)
class Member:
    """One group of the study: how it is trained (``training`` none: untrained), where its
    run folder is, and how it is evaluated."""

    method: str
    training: str
    group: int
    folder: str
    seed: int
    budget: GroupTraining
    episodes: int
    eval_seed: int
    max_steps: int
    corner_episodes: int
    worlds: str = TRAINING


def member_config(m: Member) -> TrainConfig:
    """The run of a trained member: square4 saved with the 7x7 world, the learner's
    defaults (one shared table for gradient ascent), trained over ``TRAINING`` or in 7x7."""
    flat = {"method": m.method, "shape": SHAPE, "world": WORLD, "seed": m.seed,
            **m.budget.changes(m.method)}
    if m.training == "robust":
        flat["worlds"] = m.worlds
    return TrainConfig.from_flat(flat, "robust study group")


def plan(runs_dir: Path, groups: int, seed: int, budget: GroupTraining, episodes: int,
         max_steps: int,
         corner_episodes: int, worlds: str = TRAINING) -> list[Member]:
    members = []
    for method in METHODS:
        for training in TRAININGS:
            for g in range(groups):
                members.append(Member(
                    method, training, g, str(runs_dir / f"{method}-{training}-{g}"),
                    group_seed(seed, method, g) + (50 if training == "empty" else 0),
                    budget, episodes, seed, max_steps, corner_episodes, worlds))
    members.append(Member("random", "none", 0, "", 0, budget, episodes, seed, max_steps,
                          corner_episodes, worlds))
    return members


@lru_cache(maxsize=4)
def evaluation_worlds(worlds: str = TRAINING, random: RandomWorlds = HELD_OUT
                      ) -> tuple[tuple[str, World], ...]:
    """``(label, world)`` of every test world, the held-out random ones (``random``'s, not
    in the training set ``worlds``) last. Cached: generating the training set to avoid
    it is the costly part, and every group of a study is tested in the same worlds."""
    shape = load_shape(SHAPE)
    named = [(name, load_world(name)) for name in fixed_worlds()]
    training = load_world_set(worlds, shape)
    held = held_out_random(random, shape, training)
    return tuple(named + [(f"held-out-{k}", w) for k, w in enumerate(held)])


def evaluate_everywhere(policy: Policy | None, episodes: int, seed: int, max_steps: int,
                        worlds: str = TRAINING, random: RandomWorlds = HELD_OUT
                        ) -> list[dict]:
    """``policy`` (None: untrained) on ``episodes`` random starts of every test world
    (``evaluation_worlds(worlds, random)``): one row of statistics per world, labelled
    ``world``."""
    shape = load_shape(SHAPE)
    rows = []
    for label, world in evaluation_worlds(worlds, random):
        ep = evaluate_group(make_task(world, shape), policy, episodes, seed, max_steps)
        rows.append({"world": label, **group_stats(ep)})
    return rows


def run_member(m: Member) -> tuple[dict, list[dict], list[str]]:
    """``(group info, per-world statistics, log lines)`` of one member; seeded by the
    member alone, so any executor gives the same numbers."""
    lines = []
    shape = load_shape(SHAPE)
    policy: Policy | None = None
    seconds = float("nan")
    if m.method != "random":
        summary = ensure_trained(member_config(m), m.folder)
        seconds = float(summary["wall_seconds"])
        policy = load_policy(Path(m.folder) / rundir.POLICY)
        report = corner_report(make_task(load_world(WORLD), shape), policy,
                               m.corner_episodes, m.eval_seed)
        corner = report.preferred
        lines.append(f"{LABELS[m.method]} ({TRAINING_LABELS[m.training]}) group {m.group}: "
                     f"trained {seconds:.0f} s; preferred corner {corner}")
    else:
        corner = ""
    rows = [{"method": m.method, "training": m.training, "group": m.group, **row}
            for row in evaluate_everywhere(policy, m.episodes, m.eval_seed, m.max_steps,
                                           m.worlds)]
    lines.append(f"  7x7 {fmt(rows[0]['mean'])}; worst Fig. 6 world "
                 f"{fmt(max(r['mean'] for r in rows[1:len(fixed_worlds())]))}; "
                 f"held-out random mean {fmt(held_out_mean(rows))}")
    info = {"method": m.method, "training": m.training, "group": m.group, "folder": m.folder,
            "corner": corner, "train_seconds": seconds}
    return info, rows, lines


@dataclass(frozen=True)
class Robust(GroupStudy):
    """The study's settings: ``groups`` groups per learner and training (over ``worlds``
    or in the empty world) with ``budget`` each, into ``out/runs``, and an untrained group,
    each evaluated on ``episodes`` starts of ``seed`` in every test world. A
    ``frame.Study``."""

    budget: GroupTraining = GroupTraining()
    corner_episodes: int = 500
    worlds: str = TRAINING
    run_job = staticmethod(run_member)

    def plan(self) -> list[Member]:
        return plan(self.runs_dir, self.groups, self.seed, self.budget, self.episodes,
                    self.max_steps, self.corner_episodes, self.worlds)

    def lines(self, job: Member, outcome: tuple[dict, list[dict], list[str]]) -> list[str]:
        return outcome[2]

    def collect(self, jobs: Sequence[Member],
                outcomes: Sequence[tuple[dict, list[dict], list[str]]],
                execution: Execution) -> Results[None]:
        """Per group: its figure per column and its worst ratio to the untrained group;
        every group's statistics per world."""
        info, rows = [o[0] for o in outcomes], [r for o in outcomes for r in o[1]]
        by_group: dict[tuple, list[dict]] = {}
        for r in rows:
            by_group.setdefault((r["method"], r["training"], r["group"]), []).append(r)
        untrained = by_group[("random", "none", 0)]
        table = []
        for i in info:
            mine = by_group[(i["method"], i["training"], i["group"])]
            table.append({**i, **group_row(i, mine),
                          "worst_fig6_ratio": worst_ratio(mine, untrained)})
        b = self.budget
        summary = {"shape": SHAPE, "training": self.worlds, "held_out": HELD_OUT.spec(),
                   "groups": self.groups, "episodes": self.episodes, "seed": self.seed,
                   "max_steps": self.max_steps,
                   "budget": {"gpomdp_seconds": b.gpomdp_seconds, "hql_steps": b.hql_steps,
                              "reset_after": b.reset_after},
                   "table": table, "per_world": rows, **execution.fields()}
        return Results(summary, None)

    def render(self, results: Results[None]) -> Rendered:
        summary = results.summary
        keys = ("method", "training", "group", "world", "mean", "median", "p90", "max",
                "sem", "censored")
        return Rendered(
            tables={"groups.csv": (keys, [[r[k] for k in keys] for r in summary["per_world"]])},
            summary=summary, texts={"summary.md": summary_markdown(summary)},
            figures={"robust.png": lambda path: comparison.robust_groups(path, summary,
                                                                         columns())})


def run_robust(out: Path, groups: int = 3, episodes: int = 200, seed: int = 0,
               max_steps: int = DEFAULT_MAX_STEPS, budget: GroupTraining | None = None,
               corner_episodes: int = 500, worlds: str = TRAINING, log=print,
               executor: Executor | None = None) -> dict:
    """Train and evaluate every member (on ``executor``), write the outputs; returns the
    summary."""
    study = Robust(out / "runs", groups, episodes, seed, max_steps,
                   budget or GroupTraining(),
                   corner_episodes, worlds)
    return frame.run(study, out, executor, log).summary


def columns() -> list[str]:
    """The table's and the plot's world columns: 7x7, each Fig. 6 world (corner ones at
    the preferred corner), then the worst corner variant and the held-out mean."""
    return [WORLD, *CORNER_FIG6, *FIG6, "worst corner variant", "held-out random"]


def group_row(info: dict, rows: list[dict]) -> dict[str, float]:
    """One group's figure per column (``columns``); corner worlds at its preferred corner
    (the untrained group: the mean over the four)."""
    by = {r["world"]: r for r in rows}
    out = {WORLD: by[WORLD]["mean"]}
    corner_means = []
    for w in CORNER_FIG6:
        four = [by[f"{w}:{c}"]["mean"] for c in CORNERS]
        corner_means += four
        out[w] = by[f"{w}:{info['corner']}"]["mean"] if info["corner"] else float(np.mean(four))
    for w in FIG6:
        out[w] = by[w]["mean"]
    out["worst corner variant"] = max(corner_means)
    out["held-out random"] = held_out_mean(rows)
    out["censored"] = int(sum(r["censored"] for r in rows))
    return out


def held_out_mean(rows: list[dict]) -> float:
    """The mean of one group's means over the held-out (or validation) random worlds."""
    return float(np.mean([r["mean"] for r in rows if r["world"].startswith("held-out")]))


def worst_ratio(rows: list[dict], untrained: list[dict]) -> float:
    """The largest ratio of a group's mean to the untrained group's (``untrained``: its
    rows) over the Fig. 6 worlds and every corner variant."""
    mine = {r["world"]: r["mean"] for r in rows}
    base = {r["world"]: r["mean"] for r in untrained}
    return max(mine[w] / base[w] for w in fixed_worlds()[1:])


def _label(t: dict) -> str:
    if t["method"] == "random":
        return "untrained"
    return f"{LABELS[t['method']]}, {TRAINING_LABELS[t['training']]}, group {t['group']}"


def summary_markdown(summary: dict) -> str:
    cols = columns()
    head = ("group", "corner", *cols, "worst / untrained", "censored", "training s")
    rows = [(_label(t), t["corner"] or "-", *(fmt(t[c]) for c in cols),
             f"{t['worst_fig6_ratio']:.3f}", t["censored"],
             "-" if t["method"] == "random" else f"{t['train_seconds']:.0f}")
            for t in summary["table"]]
    b = summary["budget"]
    return "\n".join([
        (f"# Robust groups: {summary['shape']}, trained over a world distribution or in "
         "the empty 7x7 world"), "",
        (f"Training distribution: `{summary['training']}`; held-out random worlds: "
         f"`{summary['held_out']}` (none in the training set). Mean steps to goal over "
         f"{summary['episodes']} random starts per world (seed {summary['seed']}), step cap "
         f"{summary['max_steps']:,}; a censored episode counts at the cap. Corner worlds at "
         "the group's preferred corner (untrained: the mean of the four); 'worst corner "
         "variant' is the worst of all eight; 'worst / untrained' is the largest ratio to "
         "the untrained group over every Fig. 6 world and corner variant. HQL acts "
         "epsilon-greedily (0.1)."), "",
        (f"Budgets: gradient ascent {b['gpomdp_seconds']:.0f} s of training per group "
         f"(restart_patience 0, goals_per_estimate 5,000, theta_range 4), HQL "
         f"{b['hql_steps']:,} steps "
         "(its measured seconds are in the last column); every training run gives up a "
         f"start after {b['reset_after']:,} steps (reset_after)."), "",
        markdown_table(head, rows), "",
        (f"Study wall time: {summary.get('wall_seconds', float('nan')):,.0f} s, groups on the "
         f"{summary.get('backend')} executor ({summary.get('workers')} at a time)."), "",
    ])


__all__ = ["HELD_OUT", "OUTPUTS", "TRAINING", "VALIDATION", "GroupTraining",
           "evaluate_everywhere",
           "evaluation_worlds", "held_out_mean", "run_robust", "summary_markdown",
           "worst_ratio"]
