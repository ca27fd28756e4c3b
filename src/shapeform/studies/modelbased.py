"""The model-based comparison (paper section V-C; issue 5): ``shapeform study modelbased``.

For ``line2`` in 3x3 and in 5x5 and each horizon, every planner runs on the explicit model
with a wall-time budget: brute force, JESP, DICEPS (default settings), the paper's GMAA with
alternating maximisation (``gmaa-am``: GMAA with Q_MDP payoffs, each stage's Bayesian game
solved by AM with 10 restarts) and GMAA*-ICE (``gmaa-ice``: Q_BG payoffs, exact Bayesian
games; a finished run is a certified optimum, an unfinished one reports its certified upper
bound). The table reports the best value each found, its wall time, and whether it
finished. Beside them: the exact value, on the same model and horizon, of a policy-gradient
group's memoryless policy (a policy file per world), or of the uniform random policy when no
file is given.

The exact solvers (brute force, GMAA*-ICE) are not run again at a longer horizon once they
have failed to finish (they only get slower); the approximate planners run at every horizon
and report the best policy found in the budget. The study is a ``frame.Study``
(``ModelBased``: a job per world). Outputs in ``--out``: ``modelbased.csv``,
``modelbased.md``, ``modelbased.png`` and ``config.json`` (the study's configuration,
``StudyConfig``).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from shapeform.decpomdp.model import DecPOMDP, shape_formation_model
from shapeform.decpomdp.planners import memoryless_value, solve
from shapeform.errors import ShapeformError
from shapeform.figures import comparison
from shapeform.policy import load_policy
from shapeform.studies import frame
from shapeform.studies.frame import Execution, Results
from shapeform.studies.reporting import Rendered, csv_text
from shapeform.world import load_shape, load_world

WORLDS = ("3x3", "5x5")
SOLVERS = ("brute", "jesp", "diceps", "gmaa-am", "gmaa-ice")
"""The study's planners; ``gmaa-am`` and ``gmaa-ice`` are :data:`GMAA_SETTINGS`."""
GMAA_SETTINGS = {
    "gmaa-am": {"solver": "gmaa", "heuristic": "qmdp", "bg_solver": "am", "restarts": 10},
    "gmaa-ice": {"solver": "gmaa-ice", "heuristic": "qbg", "bg_solver": "exact"},
}
EXACT = ("brute", "gmaa-ice")
"""Planners not run again at a longer horizon once they have failed to finish."""
NAMES = {"brute": "brute force", "jesp": "JESP", "diceps": "DICEPS",
         "gmaa-am": "GMAA-AM", "gmaa-ice": "GMAA*-ICE"}
SHAPE = "line2"
STUDY_CONFIG = "config.json"
"""The study's own configuration (a ``StudyConfig``; not a training run's)."""
OUTPUTS = ("modelbased.md", "modelbased.csv", "modelbased.png", STUDY_CONFIG)
"""The files the study writes; its configuration is named as a run's (``StudyConfig``)."""


@dataclass(frozen=True)
class StudyConfig:
    """Everything that defines a run of the study."""

    out: str
    time_limit: float = 600.0
    """Wall-time budget per planner run, seconds."""
    horizons: tuple[int, ...] = tuple(range(1, 9))
    solvers: tuple[str, ...] = SOLVERS
    seed: int = 0
    policies: dict[str, str] = field(default_factory=dict)
    """World name -> policy file of a policy-gradient group (else the uniform policy)."""


@dataclass
class Row:
    world: str
    horizon: int
    method: str
    value: float
    seconds: float
    status: str
    """'finished', 'did not finish', 'not run' or 'exact' (a policy's value)."""
    upper: float = math.nan
    """GMAA*-ICE: its certified upper bound on the optimum (the value, once finished)."""


def parse_horizons(text: str) -> tuple[int, ...]:
    """``"1-8"`` or ``"1,2,5"`` -> horizons."""
    try:
        if "-" in text:
            lo, hi = (int(x) for x in text.split("-", 1))
            out = tuple(range(lo, hi + 1))
        else:
            out = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise ShapeformError(f"--horizons {text!r}: use a range like 1-8 or a list like "
                             "1,2,3") from None
    if not out or min(out) < 1:
        raise ShapeformError(f"--horizons {text!r}: horizons must be at least 1")
    return out


def policy_probabilities(path: str | None, model: DecPOMDP) -> tuple[np.ndarray, str]:
    """Action probabilities ``(n_agents, 6561, 5)`` of a policy file, or the uniform policy."""
    if path is None:
        return np.full((model.n_agents, 6561, 5), 0.2), "uniform random policy"
    policy = load_policy(path)
    if policy.n_agents != model.n_agents:
        raise ShapeformError(
            f"{path}: policy has {policy.n_agents} agents, the model {model.n_agents}")
    return policy.probabilities(), f"policy {Path(path).name} ({policy.method})"


@dataclass(frozen=True)
class WorldJob:
    """The study's job in one world: every horizon and planner there, in order (a planner
    that gave up at one horizon is not run at the next, so a world is one job)."""

    world: str
    config: StudyConfig


@dataclass
class WorldOutcome:
    rows: list[Row]
    label: str
    """What the ``policy`` rows evaluated (``policy_probabilities``'s label)."""


def run_world(job: WorldJob, log: Callable[[str], None] | None = None) -> WorldOutcome:
    """Every horizon and planner in ``job.world``; ``log`` (if given) gets a line as each
    planner run ends (progress: a run can take ``time_limit`` seconds)."""
    config = job.config
    model = shape_formation_model(load_world(job.world), load_shape(SHAPE))
    probs, label = policy_probabilities(config.policies.get(job.world), model)
    say = log or (lambda line: None)
    rows: list[Row] = []
    gave_up: set[str] = set()
    for h in config.horizons:
        start = time.perf_counter()
        value = memoryless_value(model, probs, h)
        rows.append(Row(job.world, h, "policy", value, time.perf_counter() - start, "exact"))
        for solver in config.solvers:
            if solver in gave_up:
                rows.append(Row(job.world, h, solver, math.nan, 0.0, "not run"))
                continue
            settings = GMAA_SETTINGS.get(solver, {"solver": solver})
            options = {k: v for k, v in settings.items() if k != "solver"}
            result = solve(model, settings["solver"], h, seed=config.seed,
                           time_limit=config.time_limit, **options)
            status = "finished" if result.finished else "did not finish"
            if not result.finished and solver in EXACT:
                gave_up.add(solver)
            upper = result.stats.get("upper_bound", math.nan) if solver == "gmaa-ice" \
                else math.nan
            rows.append(Row(job.world, h, solver, result.value, result.seconds, status, upper))
            say(f"{SHAPE} {job.world} h={h} {solver}: {result.value:.6g} "
                f"({result.seconds:.1f} s, {status})")
        say(f"{SHAPE} {job.world} h={h} {label}: {value:.6g}")
    return WorldOutcome(rows, label)


@dataclass(frozen=True)
class ModelBased:
    """The study as a ``frame.Study``: a job per world (``run_world``), run here with the
    progress lines as they come; its results' data are the table's rows."""

    config: StudyConfig
    log: Callable[[str], None] | None = None

    @property
    def run_job(self) -> Callable[[WorldJob], WorldOutcome]:
        return partial(run_world, log=self.log)

    def plan(self) -> list[WorldJob]:
        return [WorldJob(world, self.config) for world in WORLDS]

    def lines(self, job: WorldJob, outcome: WorldOutcome) -> list[str]:
        return []                           # ``run_world`` logged every planner run

    def collect(self, jobs: Sequence[WorldJob], outcomes: Sequence[WorldOutcome],
                execution: Execution) -> Results[list[Row]]:
        labels = {job.world: o.label for job, o in zip(jobs, outcomes)}
        rows = [row for o in outcomes for row in o.rows]
        return Results({"labels": labels, **execution.fields()}, rows)

    def render(self, results: Results[list[Row]]) -> Rendered:
        return render(results.data, self.config, results.summary["labels"])


def run_study(config: StudyConfig, log: Callable[[str], None] = print) -> list[Row]:
    """Run the comparison (``ModelBased`` on ``frame.run``, in this process) and write its
    outputs into ``config.out``; returns the table's rows."""
    for path in config.policies.values():
        load_policy(path)                     # refuse a bad file before hours of planning
    return frame.run(ModelBased(config, log), Path(config.out), log=log).data


def render(rows: list[Row], config: StudyConfig, labels: dict[str, str]) -> Rendered:
    """The study's files: its table as CSV and markdown, its configuration, its plot."""
    return Rendered(
        texts={"modelbased.csv": format_csv(rows),
               "modelbased.md": format_markdown(rows, config, labels),
               STUDY_CONFIG: json.dumps(asdict(config), indent=2) + "\n"},
        figures={"modelbased.png": lambda path: comparison.planner_values(
            path, rows, SHAPE, WORLDS, NAMES, labels)})


def format_csv(rows: list[Row]) -> str:
    def number(x: float) -> str:
        return "" if math.isnan(x) or math.isinf(x) else f"{x:.10g}"

    return csv_text(("shape", "world", "horizon", "method", "value", "seconds", "status",
                     "upper_bound"),
                    [(SHAPE, r.world, r.horizon, r.method, number(r.value),
                      f"{r.seconds:.3f}", r.status, number(r.upper)) for r in rows])


def _cell(r: Row) -> str:
    if r.status == "not run":
        return "not run (did not finish a shorter horizon)"
    value = "-" if math.isinf(r.value) else f"{r.value:.4f}"
    if r.status == "did not finish":
        bound = f", optimum <= {r.upper:.4f}" if math.isfinite(r.upper) else ""
        return f"{value}, did not finish ({r.seconds:.0f} s{bound})"
    return f"**{value}** ({r.seconds:.1f} s)"


def format_markdown(rows: list[Row], config: StudyConfig, labels: dict[str, str]) -> str:
    lines = [
        f"# Model-based comparison: {SHAPE}, horizons {config.horizons[0]}-{config.horizons[-1]}",
        "",
        (f"Budget per planner run: {config.time_limit:g} s; seed {config.seed}. A value is the "
        "expected number of rewarded steps (steps ending in the shape) within the horizon, "
        "from a uniform random start. **Bold**: the planner finished (for brute force and "
        "GMAA*-ICE: the certified optimum); otherwise the best value found within the budget "
        "(GMAA*-ICE also gives its certified upper bound on the optimum). GMAA-AM is the "
        "paper's \"GMAA with Alternating Maximization\" (Q_MDP payoffs, AM with 10 restarts "
        "at each stage); GMAA*-ICE uses Q_BG payoffs and exact Bayesian games."),
        "",
    ]
    for world in WORLDS:
        label = labels.get(world, "policy")
        lines += [f"## {SHAPE} in {world}", "",
                  "| h | " + " | ".join(NAMES.get(s, s) for s in config.solvers)
                  + f" | {label} |",
                  "|---|" + "---|" * (len(config.solvers) + 1)]
        for h in config.horizons:
            cells = {r.method: r for r in rows if r.world == world and r.horizon == h}
            line = [str(h)] + [_cell(cells[s]) for s in config.solvers]
            line.append(f"{cells['policy'].value:.4f}")
            lines.append("| " + " | ".join(line) + " |")
        lines.append("")
        if label == "uniform random policy":
            lines += [("The last column is the uniform random policy's exact value: no learned "
                      f"policy was given for {world} (`--policy-{world} FILE`)."), ""]
    lines += [("The memoryless policy observes its start state at t = 0, as in the simulator; "
              "the Dec-POMDP policies act before any observation at t = 0."), ""]
    return "\n".join(lines)


