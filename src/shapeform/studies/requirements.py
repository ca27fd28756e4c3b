"""The requirements study (issue 23): what must a robot guarantee for a trained group to work?

``shapeform study requirements --out DIR`` takes the trained groups of Table I (square4 and
plus5 in 7x7, ring8 in 5x5: the committed policies ``docs/reproduction/policies/<shape>-
beta0.9-seed0.npz``), the robust square4 group (``docs/robust/square4-robust.npz``), an HQL
square4 group (the paper-level one of Figs. 5-7, ``docs/reproduction/policies/paper/hql-0.npz``),
the groups trained to hold their formation (``docs/requirements/<shape>-hold.npz``) and the
square4 group trained under slips, misses and ghosts at once
(``docs/requirements/square4-noisy.npz``), those that exist, and the untrained group of every
shape, and evaluates each under every
perturbation (``shapeform.perturbations``) at each level (0, 1, 2, 5, 10 and 20 % by
default). It also trains square4 groups *with* each perturbation, at 5 and 10 %, and one
without any at the same budget (the control), from scratch with the learner's defaults
(Table I's), for ``pg_iterations`` iterations each, into ``DIR/runs`` (finished runs are
reused, as in the other studies).

A level is the perturbation's probability (``slip``, ``sensor_miss``, ``sensor_ghost``,
``wall_miss``, ``stall`` with ``STALL_STEPS`` frozen steps), except ``activation``, whose
level is the share of agents that *wait* at a step: ``activation = 1 - level``.

Every trained group is measured on the same ``episodes`` random starts (seed ``seed``; the
untrained groups, slow and only a reference, on ``random_episodes``): its steps
to goal (capped at ``max_steps``; a censored episode counts at the cap, so its mean is a
lower bound) and, for trained groups, its steps to a formation held for ``hold`` steps
(``evaluate.steps_to_hold``, capped at ``hold_max_steps``) and the share of first formations
that hold. HQL acts epsilon-greedily (0.1), as in the paper.

The rule of the table (``largest_level``): a group *works* at a level when its mean steps to
goal there is at most ``FACTOR`` (2) times its own mean at level 0, no episode is censored,
and it is below the untrained group's mean of its shape at that level. The table gives the
largest level up to which it works at every level from 0.

Outputs in ``DIR``: ``levels.csv`` (one row per group, perturbation and level),
``table.csv`` and ``study.md`` (the table, the groups, the budget), ``summary.json``, and a
figure per perturbation, ``<perturbation>.png`` (steps against level, log y, the untrained
groups dashed; a second panel with the share of first formations that hold).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal, steps_to_hold
from shapeform.figures import comparison
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.learn.run import ensure_trained
from shapeform.parallel import Executor
from shapeform.perturbations import Perturbations
from shapeform.policy import Policy, load_policy, policy_task
from shapeform.studies import frame
from shapeform.studies.frame import Execution, Results
from shapeform.studies.reporting import Rendered, fmt, markdown_table
from shapeform.task import Task, make_task
from shapeform.world import load_shape, load_world

PERTURBATIONS = ("slip", "sensor_miss", "sensor_ghost", "wall_miss", "activation", "stall")
"""The perturbations the study varies, one at a time (``shapeform.perturbations``)."""
WORDS = {"slip": "slip (a chosen move fails)",
         "sensor_miss": "sensor miss (an agent in view read as empty)",
         "sensor_ghost": "sensor ghost (an empty cell read as an agent)",
         "wall_miss": "wall miss (a wall read as empty)",
         "activation": "asynchrony (an agent waits instead of acting)",
         "stall": "stall (an agent freezes for 5 steps)"}
SENSING = ("sensor_miss", "sensor_ghost", "wall_miss")
"""The perturbations of observations only: an untrained (uniform) group reads no sensor
(the kernels draw no sensor error for it, ``kernels.simulator``), so its episodes under
these are its unperturbed ones, draw for draw (tested); the study measures them once."""
LEVELS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2)
TRAIN_LEVELS = (0.05, 0.1)
"""The levels at which square4 groups are trained with each perturbation."""
STALL_STEPS = 5
"""D of ``--stall P,D``: how many steps a stalled agent stays frozen."""
FACTOR = 2.0
"""A group works at a level if its steps there are at most this times its level-0 steps."""
HOLD_SHARE = 0.95
"""A group holds at a level if at least this share of its first formations hold (issue 23's
target for plus5, ring8 and square16)."""
HOLD, HOLD_MAX_STEPS, MAX_STEPS = 100, 2_000, 100_000
WORLDS = {"square4": "7x7", "plus5": "7x7", "ring8": "5x5"}
"""Table I's trained shapes and their worlds."""
KINDS = ("without", "with", "control", "robust", "hql", "noisy", "hold", "random")
KIND_WORDS = {"without": "trained without perturbations (Table I)",
              "with": "trained with the perturbation",
              "control": "trained without, at the study's budget",
              "robust": "trained over random worlds (robust)",
              "hql": "HQL (the paper's 5,000,000 steps)",
              "noisy": "trained with several perturbations at once",
              "hold": "trained to hold (--reward per-step)",
              "random": "untrained"}


def outputs(summary: dict) -> list[str]:
    """The files a requirements study writes into its folder (beside ``runs/``)."""
    return ["levels.csv", "table.csv", rundir.SUMMARY, "study.md",
            *(f"{p}.png" for p in summary["perturbations"])]


def perturbation_at(name: str, level: float) -> Perturbations:
    """The perturbations of ``name`` at ``level`` (the module docstring: ``activation``'s
    level is the share of agents that wait)."""
    if name not in PERTURBATIONS:
        raise ShapeformError(f"unknown perturbation {name!r} (one of {', '.join(PERTURBATIONS)})")
    if not 0.0 <= level <= 1.0:
        raise ShapeformError(f"level {level!r} is outside [0, 1]")
    if name == "activation":
        return Perturbations(activation=1.0 - level)
    if name == "stall":
        return Perturbations(stall=level, stall_steps=STALL_STEPS)
    return Perturbations(**{name: level})


def check_choices(perturbations: Sequence[str], levels: Sequence[float],
                  train_levels: Sequence[float]) -> None:
    """Refuse, in one line, an unknown perturbation or a level outside [0, 1]; the levels
    must include 0 (each group's own noiseless steps)."""
    if not perturbations:
        raise ShapeformError("give at least one perturbation")
    for name in perturbations:
        perturbation_at(name, 0.0)
    for level in (*levels, *train_levels):
        if not (isinstance(level, (int, float)) and 0.0 <= level <= 1.0):
            raise ShapeformError(f"level {level!r} is outside [0, 1]")
    if 0.0 not in levels:
        raise ShapeformError("the levels must include 0 (each group's noiseless steps)")


def level_label(level: float) -> str:
    return f"{100 * level:g} %"


# --- the groups -------------------------------------------------------------------------

@dataclass(frozen=True)
class Subject:
    """A group the study measures: ``name`` (its label), ``kind`` (``KINDS``), its shape,
    and where its policy comes from: ``source`` (a policy file, a run folder to train or
    reuse, or ``untrained``), with ``train`` (flat ``TrainConfig`` fields) for a group the
    study trains."""

    name: str
    kind: str
    shape: str
    source: str
    train: dict = field(default_factory=dict)


def committed_subjects(docs: Path) -> list[Subject]:
    """The committed groups under the folder ``docs`` (a missing one is refused)."""
    pol = docs / "reproduction" / "policies"
    subjects = [Subject(shape, "without", shape, str(pol / f"{shape}-beta0.9-seed0.npz"))
                for shape in WORLDS]
    subjects.append(Subject("square4 robust", "robust", "square4",
                            str(docs / "robust" / "square4-robust.npz")))
    subjects.append(Subject("square4 HQL", "hql", "square4", str(pol / "paper" / "hql-0.npz")))
    for s in subjects:
        if not Path(s.source).is_file():
            raise ShapeformError(f"{s.source}: missing (the study's {KIND_WORDS[s.kind]} "
                                 "group; give --docs the repository's docs folder)")
    noisy = docs / "requirements" / "square4-noisy.npz"
    if noisy.is_file():
        subjects.append(Subject("square4 noisy", "noisy", "square4", str(noisy)))
    for shape in WORLDS:
        path = docs / "requirements" / f"{shape}-hold.npz"
        if path.is_file():
            subjects.append(Subject(f"{shape} hold", "hold", shape, str(path)))
    return subjects


def trained_subject(runs_dir: Path, perturbation: str | None, level: float, iterations: int,
                    seed: int) -> Subject:
    """A square4 group the study trains: with ``perturbation`` at ``level`` (None: the
    control, without any), the learner's defaults, ``iterations`` iterations."""
    changes: dict[str, Any] = {"shape": "square4", "world": WORLDS["square4"],
                               "seed": seed, "iterations": iterations}
    if perturbation is None:
        return Subject("square4 control", "control", "square4", str(runs_dir / "control"),
                       changes)
    p = perturbation_at(perturbation, level)
    value = p.as_dict()
    settings = ({"stall": f"{p.stall!r},{p.stall_steps}"} if perturbation == "stall"
                else {perturbation: value[perturbation]})
    tag = f"{perturbation}-{100 * level:g}"
    return Subject(f"square4 trained at {level_label(level)}", "with", "square4",
                   str(runs_dir / tag), {**changes, **settings})


def random_subjects() -> list[Subject]:
    return [Subject(f"{shape} untrained", "random", shape, "untrained") for shape in WORLDS]


def subject_policy(subject: Subject) -> tuple[Task, Policy | None, str]:
    """The subject's task (its shape in its world, unperturbed), policy (None: untrained)
    and how it was obtained (for the log)."""
    if subject.kind == "random":
        return make_task(load_world(WORLDS[subject.shape]), load_shape(subject.shape)), None, ""
    if subject.train:
        start = time.perf_counter()
        finished = rundir.is_finished(subject.source)
        config = TrainConfig.from_flat(subject.train, "requirements group")
        ensure_trained(config, subject.source)
        how = ("reused its finished run" if finished else
               f"trained in {time.perf_counter() - start:.0f} s")
        policy = load_policy(Path(subject.source) / rundir.POLICY)
    else:
        policy, how = load_policy(subject.source), ""
    task = policy_task(policy, source=subject.source)
    return task, policy, how


# --- the jobs ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Measure:
    """One job's evaluation settings (the same for every job)."""

    levels: tuple[float, ...]
    episodes: int
    seed: int
    max_steps: int
    hold: int
    hold_max_steps: int
    random_episodes: int


@dataclass(frozen=True)
class LevelJob:
    """A group measured under ``perturbations``, each at every level of ``measure``."""

    subject: Subject
    perturbations: tuple[str, ...]
    measure: Measure


def run_levels(job: LevelJob) -> tuple[list[dict], list[str]]:
    """``(rows, log lines)``: one row per perturbation and level. Module-level and seeded by
    the job alone, so any executor gives the same result."""
    s, m = job.subject, job.measure
    task, policy, how = subject_policy(s)
    episodes = m.episodes if policy is not None else m.random_episodes
    lines = [f"{s.name}: {how}"] if how else []
    rows = []
    for name in job.perturbations:
        start = time.perf_counter()
        mine = []
        measured: dict[float, Any] = {}
        for level in m.levels:
            # an untrained group reads no sensor: under SENSING its episodes are level 0's
            key = 0.0 if policy is None and name in SENSING else level
            here = task.perturbed(perturbation_at(name, key))
            if key not in measured:
                measured[key] = steps_to_goal(here, policy, episodes, m.seed, m.max_steps)
            goal = measured[key]
            row = {"group": s.name, "kind": s.kind, "shape": s.shape, "source": s.source,
                   "perturbation": name, "level": level, "mean": goal.mean,
                   "median": goal.median, "sem": goal.sem, "censored": goal.censored,
                   "episodes": goal.episodes, "held_mean": math.nan, "held_censored": -1,
                   "share_held": math.nan}
            if policy is not None and m.hold > 0:
                held = steps_to_hold(here, policy, m.episodes, m.seed, m.hold,
                                     m.hold_max_steps)
                row.update(held_mean=held.steps.mean, held_censored=held.steps.censored,
                           share_held=held.share_held)
            mine.append(row)
        rows += mine
        lines.append(f"{s.name:<24} {name:<12} " + "  ".join(
            f"{level_label(r['level'])}: {fmt(r['mean'])}"
            + (f" ({r['censored']} cens.)" if r["censored"] else "") for r in mine)
            + f"  ({time.perf_counter() - start:.0f} s)")
    return rows, lines


# --- the table's rule -------------------------------------------------------------------

def works(row: dict, base: dict, random_row: dict | None) -> bool:
    """A group works at ``row``'s level: steps at most ``FACTOR`` times its level-0 steps
    (``base``), none censored, and fewer than the untrained group's (``random_row``, its
    shape at that level; None: not measured, not required)."""
    return (row["censored"] == 0 and row["mean"] <= FACTOR * base["mean"]
            and (random_row is None or row["mean"] < random_row["mean"]))


def largest_level(rows: Sequence[dict], random_rows: Sequence[dict]) -> float | None:
    """The largest level up to which the group (``rows``: its rows of one perturbation)
    works at every level from 0 (``works``); None if it does not work even at 0."""
    by_level = sorted(rows, key=lambda r: r["level"])
    if not by_level or by_level[0]["level"] != 0.0:
        raise ShapeformError("a group's rows must include level 0")
    randoms = {r["level"]: r for r in random_rows}
    best = None
    for row in by_level:
        if not works(row, by_level[0], randoms.get(row["level"])):
            break
        best = row["level"]
    return best


def holds_up_to(rows: Sequence[dict]) -> float | None:
    """The largest level up to which at least ``HOLD_SHARE`` of the group's first
    formations (``rows``: its rows of one perturbation) held, at every level from 0; None
    if not even at 0 (or not measured)."""
    best = None
    for row in sorted(rows, key=lambda r: r["level"]):
        if not row["share_held"] >= HOLD_SHARE:     # NaN (not measured) fails too
            break
        best = row["level"]
    return best


def table_rows(rows: Sequence[dict]) -> list[dict]:
    """One line per trained group and perturbation: its noiseless steps, its steps at the
    largest level measured, and the largest level up to which it works."""
    out = []
    groups = dict.fromkeys((r["group"], r["perturbation"]) for r in rows
                           if r["kind"] != "random")
    for group, name in groups:
        mine = [r for r in rows if r["group"] == group and r["perturbation"] == name]
        shape = mine[0]["shape"]
        randoms = [r for r in rows if r["kind"] == "random" and r["shape"] == shape
                   and r["perturbation"] == name]
        top = max(mine, key=lambda r: r["level"])
        base = min(mine, key=lambda r: r["level"])
        out.append({"perturbation": name, "group": group, "kind": mine[0]["kind"],
                    "shape": shape, "steps_at_0": base["mean"],
                    "top_level": top["level"], "steps_at_top": top["mean"],
                    "censored_at_top": top["censored"],
                    "largest_level": largest_level(mine, randoms),
                    "held_at_0": base["share_held"], "held_at_top": top["share_held"],
                    "holds_up_to": holds_up_to(mine)})
    return out


def largest_text(level: float | None, top: float) -> str:
    if level is None:
        return "none"
    return f">= {level_label(level)}" if level == top else level_label(level)


# --- the study --------------------------------------------------------------------------

@dataclass(frozen=True)
class Requirements:
    """The study's settings (the module docstring). A ``frame.Study``."""

    runs_dir: Path
    docs: Path
    perturbations: tuple[str, ...] = PERTURBATIONS
    levels: tuple[float, ...] = LEVELS
    train_levels: tuple[float, ...] = TRAIN_LEVELS
    pg_iterations: int = 150
    episodes: int = 200
    random_episodes: int = 100
    seed: int = 0
    max_steps: int = MAX_STEPS
    hold: int = HOLD
    hold_max_steps: int = HOLD_MAX_STEPS
    run_job = staticmethod(run_levels)

    def measure(self) -> Measure:
        return Measure(tuple(self.levels), self.episodes, self.seed, self.max_steps,
                       self.hold, self.hold_max_steps, self.random_episodes)

    def plan(self) -> list[LevelJob]:
        """The trained-here groups first (the longest jobs), then every committed group
        per perturbation, then the untrained groups."""
        check_choices(self.perturbations, self.levels, self.train_levels)
        m, perts = self.measure(), tuple(self.perturbations)
        jobs = [LevelJob(trained_subject(self.runs_dir, name, level, self.pg_iterations,
                                         self.seed), (name,), m)
                for name in perts for level in self.train_levels]
        jobs.append(LevelJob(trained_subject(self.runs_dir, None, 0.0, self.pg_iterations,
                                             self.seed), perts, m))
        jobs += [LevelJob(s, (name,), m) for s in committed_subjects(self.docs)
                 for name in perts]
        jobs += [LevelJob(s, (name,), m) for s in random_subjects() for name in perts]
        return jobs

    def lines(self, job: LevelJob, outcome: tuple[list[dict], list[str]]) -> list[str]:
        return outcome[1]

    def collect(self, jobs: Sequence[LevelJob],
                outcomes: Sequence[tuple[list[dict], list[str]]],
                execution: Execution) -> Results[list[dict]]:
        rows = [r for rows, _ in outcomes for r in rows]
        summary = {"perturbations": list(self.perturbations), "levels": list(self.levels),
                   "train_levels": list(self.train_levels),
                   "pg_iterations": self.pg_iterations, "episodes": self.episodes,
                   "random_episodes": self.random_episodes,
                   "seed": self.seed, "max_steps": self.max_steps, "hold": self.hold,
                   "hold_max_steps": self.hold_max_steps, "stall_steps": STALL_STEPS,
                   "factor": FACTOR, "table": table_rows(rows), **execution.fields()}
        return Results(summary, rows)

    def render(self, results: Results[list[dict]]) -> Rendered:
        summary, rows = results.summary, results.data
        keys = ("group", "kind", "shape", "perturbation", "level", "mean", "median", "sem",
                "censored", "episodes", "held_mean", "held_censored", "share_held", "source")
        tkeys = ("perturbation", "group", "kind", "shape", "steps_at_0", "top_level",
                 "steps_at_top", "censored_at_top", "largest_level", "held_at_0",
                 "held_at_top", "holds_up_to")
        figures = {f"{name}.png": _figure(rows, summary, name)
                   for name in summary["perturbations"]}
        return Rendered(
            tables={"levels.csv": (keys, [[r[k] for k in keys] for r in rows]),
                    "table.csv": (tkeys, [["" if r[k] is None else r[k] for k in tkeys]
                                          for r in summary["table"]])},
            summary=summary, texts={"study.md": study_markdown(summary)}, figures=figures)


def _figure(rows: list[dict], summary: dict, name: str):
    mine = [r for r in rows if r["perturbation"] == name]
    title = (f"{WORDS[name]}: mean steps over {summary['episodes']} random starts; "
             f"held for {summary['hold']} steps")
    return lambda path: comparison.requirement_levels(path, mine, title, summary["hold"])


def run_requirements(out: Path, docs: Path, runs_dir: Path | None = None,
                     executor: Executor | None = None, log=print, **settings) -> dict:
    """Train, measure and write the study's outputs into ``out`` (run folders into
    ``runs_dir``, default ``out/runs``; the committed groups read under ``docs``); returns
    the summary. ``settings``: ``Requirements``' other fields."""
    study = Requirements(out / "runs" if runs_dir is None else runs_dir, docs, **settings)
    study.plan()   # refuse bad settings before anything runs
    return frame.run(study, out, executor, log).summary


def study_markdown(summary: dict) -> str:
    """The study's table, one section per perturbation, with its budget."""
    levels = summary["levels"]
    top = max(levels)
    out = ["# Requirements study: trained groups under perturbations", "",
           (f"Mean steps to goal over {summary['episodes']} random starts (the untrained "
            f"groups: {summary['random_episodes']}; seed {summary['seed']}, cap "
            f"{summary['max_steps']:,}) at each level "
            f"({', '.join(level_label(x) for x in levels)}). A group *works* at a level when "
            f"its mean is at most {summary['factor']:g}x its own at level 0, no episode is "
            "censored, and it is below the untrained group of its shape at that level; the "
            "last column is the largest level up to which it works at every level. Groups "
            f"trained here: square4, learner defaults, {summary['pg_iterations']} iterations, "
            f"with each perturbation at {', '.join(level_label(x) for x in summary['train_levels'])}"
            " and once without. Stalls freeze an agent for "
            f"{summary['stall_steps']} steps; asynchrony's level is the share of agents that "
            "wait at a step."), ""]
    groups = list(dict.fromkeys(t["group"] for t in summary["table"]
                                if t["kind"] != "with"))
    works_at = {(t["group"], t["perturbation"]): largest_text(t["largest_level"], top)
                for t in summary["table"]}
    matrix = [(g, *(works_at.get((g, name), "-") for name in summary["perturbations"]))
              for g in groups]
    for level in summary["train_levels"]:
        label = f"square4 trained at {level_label(level)}"
        matrix.append((f"square4 trained with it at {level_label(level)}",
                       *(works_at.get((label, name), "-")
                         for name in summary["perturbations"])))
    out += ["## Works up to: every group, every perturbation", "",
            markdown_table(("group", *summary["perturbations"]), matrix), ""]
    if summary["hold"] > 0:
        held = {(t["group"], t["perturbation"]): t for t in summary["table"]}

        def cell(group: str, name: str) -> str:
            t = held.get((group, name))
            if t is None:
                return "-"
            return (f"{largest_text(t['holds_up_to'], top)} "
                    f"({100 * t['held_at_0']:.0f} % at 0)")

        out += [f"## Formations that hold {summary['hold']} steps", "",
                (f"The largest level up to which at least {100 * HOLD_SHARE:.0f} % of a "
                 f"group's first formations held for {summary['hold']} steps (cap "
                 f"{summary['hold_max_steps']:,} steps), at every level from 0; in brackets, "
                 "the share at level 0."), "",
                markdown_table(("group", *summary["perturbations"]),
                               [(g, *(cell(g, name) for name in summary["perturbations"]))
                                for g in groups]), ""]
    head = ("group", "kind", "steps at 0", f"steps at {level_label(top)}",
            "works up to")
    for name in summary["perturbations"]:
        lines = [(t["group"], KIND_WORDS[t["kind"]], fmt(t["steps_at_0"]),
                  fmt(t["steps_at_top"]) + (f" ({t['censored_at_top']} censored)"
                                            if t["censored_at_top"] else ""),
                  largest_text(t["largest_level"], top))
                 for t in summary["table"] if t["perturbation"] == name]
        out += [f"## {WORDS[name]}", "", f"![{name}]({name}.png)", "",
                markdown_table(head, lines), ""]
    out += [(f"Study wall time: {summary['wall_seconds']:,.0f} s, jobs on the "
             f"{summary['backend']} executor ({summary['workers']} at a time)."), ""]
    return "\n".join(out)
