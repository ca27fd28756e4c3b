"""Tables I and II: the paper's learner on each shape, within the shape's time.

``shapeform study table1 --out DIR`` trains every row (``ROWS``: the paper's shapes and
worlds, with our time limit, the target every seed must reach, a stretch target, and the
paper's own figure) for each seed with the learner's defaults but for the given changes,
in one process, evaluates the best policy on ``final_eval_episodes`` random starts, and
evaluates the untrained group of each row for the "before" figure. With ``--beta`` it is
Table II's other column.

Run folders (``shapeform.learn.rundir``) are kept as ``DIR/<setting>/<shape>-seed<seed>``,
``<setting>`` naming the changes (``defaults``, ``schedule=per-agent-shared_policy=False``,
``beta=0.5``); a finished run is reused, an unfinished one resumed, so the same command
run again trains only what is missing. ``benchmarks/table1.py`` (version 0.1) wrote the
same layout.

The report (``collect`` and ``report_markdown``; ``shapeform study table1 --report
ROOT...``) reads only the run folders: per row, setting and time limit, every seed's steps
to goal after training, their mean and worst, the longest training time (the time limit
is checked between iterations, so a long iteration overruns it) and how soon each seed's
per-iteration evaluation first reached the row's stretch target. Settings are described
from the runs' own configurations, so a table cannot name settings its runs did not have.
The study (``Table1``, a ``frame.Study``: a job per row's untrained group and per run)
writes it as ``DIR/table1.md`` and, with this invocation's runs and their "before"
figures, ``DIR/table1.json``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from shapeform.errors import ShapeformError
from shapeform.evaluate import StepsToGoal, steps_to_goal
from shapeform.learn import rundir
from shapeform.learn.config import EXECUTION_FIELDS, PRESETS, TrainConfig, flat_paths
from shapeform.learn.run import eval_seed, task_of, train_job
from shapeform.parallel import Executor, SerialExecutor
from shapeform.policy import uniform_policy
from shapeform.studies import frame
from shapeform.studies.frame import Execution, Results
from shapeform.studies.limits import Limit, gap, limit
from shapeform.studies.reporting import Rendered, markdown_table


@dataclass(frozen=True)
class Row:
    """A row of the paper's Table I and what we ask of it."""

    shape: str
    world: str
    time_limit: float
    """Training time here, seconds (scaled by ``time_scale``)."""
    must: float
    """Steps to goal every seed must reach within the time."""
    stretch: float
    """A harder target (the report gives the time each seed took to reach it)."""
    paper_after: str
    paper_time: str


ROWS = {row.shape: row for row in (
    Row("line2", "5x5", 30, 5, 4, "8", "1 h"),
    Row("square4", "7x7", 300, 20, 12, "36", "24 h"),
    Row("line4", "7x7", 300, 15, 9, "35", "24 h"),
    Row("plus5", "7x7", 900, 60, 35, "111", "24 h"),
    Row("ring8", "5x5", 1800, 100, 25, "4,689", "500 h"),
)}
BEFORE_SEED = 12345
"""The untrained group's evaluation uses the final-evaluation seed of this run seed."""
REPORT, RESULTS = "table1.md", "table1.json"
FIXED = ("shape", "world", "seed", "time_limit") + EXECUTION_FIELDS
"""Fields a change may not set: the row, the seed and the time are the table's own."""


# --- settings ---------------------------------------------------------------------------

def setting_changes(schedule: str | None = None, tables: str | None = None,
                    beta: float | None = None, other: dict[str, Any] | None = None
                    ) -> dict[str, Any]:
    """The configuration changes of a setting (flat names, in the folder name's order):
    ``tables`` is ``shared`` or ``independent``; ``other`` any further fields."""
    changes: dict[str, Any] = {}
    if schedule:
        changes["schedule"] = schedule
    if tables:
        if tables not in ("shared", "independent"):
            raise ShapeformError(f"unknown tables {tables!r} (use shared|independent)")
        changes["shared_policy"] = tables == "shared"
    if beta is not None:
        changes["beta"] = beta
    for name, value in (other or {}).items():
        if name in FIXED:
            raise ShapeformError(f"{name} is set by the table (rows, seeds, time scale, "
                                 "backend), not by a change")
        changes[name] = value
    TrainConfig.from_flat(changes, "table1 setting")      # refuse a bad change now
    return changes


def setting_label(changes: dict[str, Any]) -> str:
    """The folder name of a setting: ``defaults`` or ``name=value-name=value`` (with a
    ``preset``: ``preset=NAME`` and the fields that differ from the preset's)."""
    if changes.get("preset"):
        ours = PRESETS[changes["preset"]].flat()
        changes = {"preset": changes["preset"],
                   **{k: v for k, v in changes.items() if k != "preset" and v != ours[k]}}
    return "-".join(f"{k}={v}" for k, v in changes.items()) or "defaults"


def setting_of(config: TrainConfig) -> str:
    """A run's settings in words: schedule, tables, beta (CRN when off), then every other
    field that differs from the defaults (but the row, the seed, the time limit and where
    it ran)."""
    g = config.gpomdp
    if config.method == "gpomdp":
        words = [g.schedule, "shared" if g.shared_policy else "independent",
                 f"beta {g.beta:g}"] + ([] if g.crn else ["no CRN"])
        skip = {"schedule", "shared_policy", "beta", "crn"}
    else:
        words, skip = [config.method], set()
    defaults, other = TrainConfig().flat(), "hql" if config.method == "gpomdp" else "gpomdp"
    for key, value in config.flat().items():
        if key in skip or key in FIXED or key == "method" or flat_paths()[key][0] == other:
            continue
        if value != defaults[key]:
            words.append(f"{key} {value:g}" if isinstance(value, float) else f"{key} {value}")
    return ", ".join(words)


# --- training ---------------------------------------------------------------------------

@dataclass(frozen=True)
class RunResult:
    """One (row, seed) of a training invocation."""

    shape: str
    world: str
    seed: int
    setting: str
    folder: str
    before: dict[str, Any]
    """The untrained group's evaluation (``StepsToGoal.as_dict``)."""
    summary: dict[str, Any]
    """The run folder's summary."""
    seconds: float
    """Wall time here, with the evaluations (about 0 for a reused run)."""
    reused: bool

    @property
    def reached(self) -> bool:
        return self.summary["steps_to_goal_mean"] <= ROWS[self.shape].must


def run_folder(out: str | Path, changes: dict[str, Any], shape: str, seed: int) -> Path:
    return Path(out) / setting_label(changes) / f"{shape}-seed{seed}"


def before(shape: str, changes: dict[str, Any], episodes: int,
           executor: Executor | None = None) -> StepsToGoal:
    """Steps to goal of the untrained group of row ``shape`` on ``episodes`` random
    starts (a fixed seed; the step cap of the setting's ``eval_max_steps``)."""
    row = ROWS[shape]
    config = TrainConfig.from_flat({"shape": row.shape, "world": row.world, **changes})
    task = task_of(config)
    return steps_to_goal(task, uniform_policy(task), episodes, eval_seed(BEFORE_SEED, True),
                         config.eval.max_steps, executor=executor)


def plan_runs(out: str | Path, rows: Sequence[str], seeds: Sequence[int],
              changes: dict[str, Any], time_scale: float,
              execution: dict[str, Any] | None = None
              ) -> dict[tuple[str, int], tuple[TrainConfig, Path]]:
    """Every (row, seed) of ``train_table1`` -> its configuration and run folder
    (``changes`` as ``setting_changes`` made them; ``execution``: backend and workers, which
    change no number). A caller that trains these runs beforehand (``reproduce``'s one pool)
    leaves ``train_table1`` only finished runs to reuse."""
    changes = setting_changes(other=changes)
    return {(shape, seed): (TrainConfig.from_flat(
                {"shape": shape, "world": ROWS[shape].world, **changes, **(execution or {}),
                 "seed": seed, "time_limit": ROWS[shape].time_limit * time_scale}),
                run_folder(out, changes, shape, seed))
            for shape in rows for seed in seeds}


@dataclass(frozen=True)
class BeforeJob:
    """The untrained group of row ``shape`` on ``episodes`` starts (``before``)."""

    shape: str
    changes: dict[str, Any]
    episodes: int


@dataclass(frozen=True)
class RunJob:
    """One (row, seed): train it into ``folder`` (or reuse it: ``reused``, decided before
    any work)."""

    shape: str
    seed: int
    config: TrainConfig
    folder: str
    reused: bool


def run_table1_job(job: BeforeJob | RunJob, executor: Executor | None = None
                   ) -> dict[str, Any] | tuple[dict[str, Any], float]:
    """A job of the study: a ``BeforeJob``'s ``StepsToGoal.as_dict``, or a ``RunJob``'s
    ``(summary, seconds)`` (``learn.run.train_job``); ``executor`` runs the job's estimates
    and evaluations (it changes no number)."""
    if isinstance(job, BeforeJob):
        return before(job.shape, job.changes, job.episodes, executor).as_dict()
    return train_job((job.config, job.folder), executor)


@dataclass(frozen=True)
class Table1:
    """Tables I and II as a ``frame.Study``: a job per row's untrained group, then per
    (row, seed) run (``plan_runs``), trained one after another here with ``executor``
    running each run's estimates, or, with ``runs_at_once`` on a process pool of several
    workers, one per worker at once, each serial inside (with one chain an estimate cannot
    be split, and runs on separate cores keep their wall-clock budgets). Its results' data
    are this invocation's ``RunResult``s; it renders the report of every finished run under
    ``out`` (``collect``), beside the rows' exact limits when ``limits_cache`` is given
    (``limits_for``)."""

    out: Path
    rows: Sequence[str]
    seeds: Sequence[int]
    changes: dict[str, Any]
    time_scale: float
    before_episodes: int
    executor: Executor
    runs_at_once: bool = False
    limits_cache: Path | None = None
    logged: dict[str, dict[str, Any]] = field(default_factory=dict, compare=False)
    """The untrained groups' figures as their jobs end (``lines``): a row's runs end after
    it (the plan lists them first, run in order here), so their lines give its figure."""

    @property
    def at_once(self) -> bool:
        return (self.runs_at_once and self.executor.backend == "processes"
                and self.executor.workers > 1)

    @property
    def run_job(self) -> Callable[[BeforeJob | RunJob], Any]:
        return run_table1_job if self.at_once else partial(run_table1_job,
                                                           executor=self.executor)

    def plan(self) -> list[BeforeJob | RunJob]:
        execution = {"backend": self.executor.backend, "workers": self.executor.workers}
        planned = plan_runs(self.out, self.rows, self.seeds, self.changes, self.time_scale,
                            execution)
        jobs: list[BeforeJob | RunJob] = [BeforeJob(shape, self.changes, self.before_episodes)
                                          for shape in dict.fromkeys(s for s, _ in planned)]
        for (shape, seed), (config, folder) in planned.items():
            reused = rundir.state(config, folder) == "finished"  # refuse another run now
            if self.at_once:
                config = config.replace(backend="serial", workers=0)
            jobs.append(RunJob(shape, seed, config, str(folder), reused))
        return jobs

    def lines(self, job: BeforeJob | RunJob, outcome: Any) -> list[str]:
        if isinstance(job, BeforeJob):
            self.logged[job.shape] = outcome
            return []
        if self.at_once:
            return [f"{job.shape} seed {job.seed}: "
                    + ("reused" if job.reused else
                       f"trained ({outcome[0]['wall_seconds']:.0f} s training)")]
        return [run_line(self._result(job, outcome, self.logged))]

    def _result(self, job: RunJob, outcome: tuple[dict[str, Any], float],
                befores: dict[str, dict[str, Any]]) -> RunResult:
        summary, seconds = outcome
        return RunResult(job.shape, job.config.world, job.seed, setting_label(self.changes),
                         job.folder, befores.get(job.shape) or {"mean": math.nan,
                                                                "episodes": 0},
                         summary, seconds, job.reused)

    def collect(self, jobs: Sequence[BeforeJob | RunJob], outcomes: Sequence[Any],
                execution: Execution) -> Results[list[RunResult]]:
        befores = {j.shape: o for j, o in zip(jobs, outcomes) if isinstance(j, BeforeJob)}
        results = [self._result(j, o, befores) for j, o in zip(jobs, outcomes)
                   if isinstance(j, RunJob)]
        groups = collect([self.out])
        limits = limits_for(groups, self.limits_cache) if self.limits_cache else {}
        return Results({"groups": groups, "limits": limits, **execution.fields()}, results)

    def render(self, results: Results[list[RunResult]]) -> Rendered:
        groups, limits = results.summary["groups"], results.summary["limits"]
        return Rendered(texts={REPORT: report_markdown(groups, limits),
                               RESULTS: report_json(groups, results.data, limits)})


def train_table1(out: str | Path, rows: Sequence[str] = tuple(ROWS),
                 seeds: Sequence[int] = (0,), changes: dict[str, Any] | None = None,
                 time_scale: float = 1.0, before_episodes: int = 1000,
                 executor: Executor | None = None, runs_at_once: bool = False,
                 log: Callable[[str], None] = print,
                 limits_cache: str | Path | None = None) -> list[RunResult]:
    """Train (or reuse, or resume) every (row, seed) into ``out``'s run folders, evaluate
    each row's untrained group and write the report of ``out``'s finished runs
    (``out/table1.md``, ``out/table1.json``; the rows' limits from ``limits_cache``, if
    given): the study ``Table1`` on ``frame.run``. ``log`` gets one line per run as it
    ends; returns this invocation's runs, in the plan's order."""
    changes = setting_changes(other=changes)
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        raise ShapeformError(f"unknown rows {unknown} (use {' '.join(ROWS)})")
    if not time_scale > 0:
        raise ShapeformError(f"time scale must be greater than 0, got {time_scale}")
    if before_episodes < 1:
        raise ShapeformError(f"before episodes must be at least 1, got {before_episodes}")
    executor = executor or SerialExecutor()
    study = Table1(Path(out), tuple(rows), tuple(seeds), changes, time_scale, before_episodes,
                   executor, runs_at_once, None if limits_cache is None else Path(limits_cache))
    results = frame.run(study, Path(out), executor if study.at_once else None, log).data
    if study.at_once:
        for result in results:
            log(run_line(result))
    return results


def run_line(r: RunResult) -> str:
    """One line per run: before and after, times, iterations, targets, the paper's."""
    row, s, b = ROWS[r.shape], r.summary, r.before
    how = "reused" if r.reused else f"{r.seconds:.0f} s with evaluations"
    return (f"{r.shape:8s} {r.world} seed {r.seed}: before {b['mean']:,.1f} "
            f"({b['episodes']} starts) -> after {s['steps_to_goal_mean']:.2f} +- "
            f"{s['steps_to_goal_sem']:.2f} ({s['final_eval_episodes']} starts, "
            f"{s['censored']} censored) in {s['wall_seconds']:.0f} s training ({how}), "
            f"{s['iterations']} iterations, {s['simulated_steps']:,} simulated steps; must "
            f"reach <= {row.must:g}: {'ok' if r.reached else 'MISSED'}; stretch <= "
            f"{row.stretch:g}; paper {row.paper_after} in {row.paper_time}")


# --- the report -------------------------------------------------------------------------

@dataclass(frozen=True)
class SeedResult:
    """A finished run as the report sees it."""

    seed: int
    folder: str
    after: float
    sem: float
    censored: int
    trained: float
    """Training seconds."""
    to_stretch: float
    """Training seconds at the first evaluation at or under the stretch target (NaN:
    never)."""


@dataclass(frozen=True)
class Group:
    """The runs of one row, setting and time limit, seeds in order."""

    shape: str
    setting: str
    time_limit: float
    shared: bool = True
    """One table for all agents (the limit to compare with is that of shared tables)."""
    runs: list[SeedResult] = field(default_factory=list)

    @property
    def afters(self) -> list[float]:
        return [r.after for r in self.runs]


def first_reached(history: list[dict[str, float]], threshold: float) -> float:
    """Training seconds at the first iteration whose evaluation was <= threshold (NaN:
    never)."""
    for row in history:
        if row.get("eval_steps_mean", math.nan) <= threshold:
            return row["wall_seconds"]
    return math.nan


def table_runs(roots: Sequence[str | Path]) -> list[Path]:
    """Finished run folders under each root: the root itself, its run folders, or those
    of its setting folders (``ROOT/<setting>/<run>``)."""
    folders: set[Path] = set()
    for root in map(Path, roots):
        if not root.is_dir():
            raise ShapeformError(f"{root}: no such folder")
        settings = [p for p in root.iterdir() if p.is_dir()]
        folders.update(rundir.find_finished([root, *settings]))
    return sorted(folders)


def collect(roots: Sequence[str | Path]) -> list[Group]:
    """The finished Table I runs under ``roots`` grouped by (row, setting, time limit),
    in the table's row order; runs of other tasks are left out."""
    groups: dict[tuple[str, str, float], Group] = {}
    for folder in table_runs(roots):
        config = rundir.read_config(folder)
        row = ROWS.get(config.shape)
        if row is None or row.world != config.world:
            continue
        summary = rundir.read_summary(folder)
        run = SeedResult(config.seed, str(folder), summary["steps_to_goal_mean"],
                         summary["steps_to_goal_sem"], summary["censored"],
                         summary["wall_seconds"],
                         first_reached(rundir.read_history(folder), row.stretch))
        key = (config.shape, setting_of(config), config.time_limit)
        groups.setdefault(key, Group(*key, config.gpomdp.shared_policy)).runs.append(run)
    order = list(ROWS)
    for group in groups.values():
        group.runs.sort(key=lambda r: (r.seed, r.folder))
    return [groups[k] for k in sorted(groups, key=lambda k: (order.index(k[0]), k[2], k[1]))]


def _seconds(x: float) -> str:
    return "never" if math.isnan(x) else f"{x:.0f}"


Limits = dict[tuple[str, bool], Limit | None]
"""``(shape, shared)`` -> the row's limit (``studies.limits``; None where it cannot be
computed)."""


def limits_for(groups: Sequence[Group], cache: str | Path | None = None) -> Limits:
    """The limit of every row and table kind in ``groups`` (exact, where it fits)."""
    wanted = sorted({(g.shape, g.shared) for g in groups})
    return {(shape, shared): limit(shape, ROWS[shape].world, shared, cache)
            for shape, shared in wanted}


def _gap(steps: float, best: Limit | None) -> str:
    above = gap(steps, best)
    return "-" if above is None else f"{100 * above:+.1f} %"


def report_markdown(groups: Sequence[Group], limits: Limits | None = None) -> str:
    """The report: one line per row, setting and time limit, then the paper's rows. With
    ``limits``: the row's limit (the best memoryless policy's exact steps to goal, for the
    group's kind of tables) and how far the mean and the worst seed are above it."""
    limits = limits or {}
    head = ("row", "settings", "time limit", "longest run", "seeds", "after, per seed",
            "mean", "worst", "s to stretch, per seed", "limit (exact)",
            "mean / worst above it")
    lines = []
    for g in groups:
        row, afters = ROWS[g.shape], g.afters
        best = limits.get((g.shape, g.shared))
        mean = sum(afters) / len(afters)
        censored = sum(r.censored for r in g.runs)
        note = f" ({censored} censored)" if censored else ""
        lines.append((
            f"{g.shape} {row.world} (<= {row.must:g}, stretch {row.stretch:g})", g.setting,
            f"{g.time_limit:g} s", f"{max(r.trained for r in g.runs):.0f} s",
            " ".join(str(r.seed) for r in g.runs),
            " / ".join(f"{a:.2f}" for a in afters) + note,
            f"{mean:.2f}", f"{max(afters):.2f}",
            " / ".join(_seconds(r.to_stretch) for r in g.runs),
            "-" if best is None else f"{best.value:.3f} ({'shared' if g.shared else 'per agent'})",
            "-" if best is None else f"{_gap(mean, best)} / {_gap(max(afters), best)}"))
    shown = [s for s in ROWS if any(g.shape == s for g in groups)]
    paper = [(f"{s}, {ROWS[s].world}", f"{ROWS[s].paper_after} / {ROWS[s].paper_time}",
              f"<= {ROWS[s].must:g} / {ROWS[s].time_limit:,.0f} s", f"<= {ROWS[s].stretch:g}")
             for s in shown]
    paper_head = ("shape, world", "paper: after / time",
                  "must reach / within (time scale 1)", "stretch")
    return "\n".join([markdown_table(head, lines), "", markdown_table(paper_head, paper), ""])


def _limit_dict(best: Limit | None) -> dict[str, Any] | None:
    return None if best is None else asdict(best)


def _nan_free(value: Any) -> Any:
    """JSON has no NaN: NaN becomes null (a run that never reached its stretch target)."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _nan_free(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_nan_free(v) for v in value]
    return value


def report_json(groups: Sequence[Group], results: Sequence[RunResult] = (),
                limits: Limits | None = None) -> str:
    """``table1.json``: the report's groups, their limits and ``results`` (an
    invocation's runs), NaN as null."""
    limits = limits or {}
    data = {"groups": [{**asdict(g), "mean": sum(g.afters) / len(g.afters),
                        "worst": max(g.afters),
                        "limit": _limit_dict(limits.get((g.shape, g.shared)))}
                       for g in groups],
            "runs": [asdict(r) for r in results]}
    return json.dumps(_nan_free(data), indent=2, sort_keys=True) + "\n"
