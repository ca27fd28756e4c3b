"""A sweep: a grid of training runs, one run folder each (``shapeform sweep FILE.toml --out DIR``).

The file names the grid and the settings every run shares; any ``TrainConfig`` field
(``shapeform train --help``) may appear in either table::

    # sweep.toml
    [grid]                       # every combination of these values is one run
    shape = ["line2", "square4"]
    seed = [0, 1, 2]
    method = ["gpomdp"]
    beta = [0.9, 0.95]
    shared_policy = [false, true]

    [config]                     # the same for every run
    iterations = 10              # without a world: each shape's world in the paper

Each run trains into ``DIR/<name>``, its name made of its grid values
(``line2_s0_b0.9_shared``), exactly as ``shapeform train`` would (``config.json``,
``history.csv``, ``policy.npz``, ...), and ``DIR/results.csv`` (written atomically after
every finished run) holds one row per finished run: its name, its grid values and its
summary. Runs go to the executor (``--backend``, ``--workers``) one run per worker; inside a
worker a run is serial. Run again, an interrupted sweep skips its finished runs (those
with a ``summary.json``), resumes the unfinished ones from their checkpoints and starts the
rest; a folder holding a run of another configuration is refused. With ``--backend ray`` on
several machines the finished run folders are sent back and written here, so ``DIR`` need
not be on a shared file system (unfinished ones are resumed only where they were left).
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shapeform.atomic import write_atomic
from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.learn.run import ensure_trained
from shapeform.learn.settings_file import check_fields, read_toml
from shapeform.parallel import Executor
from shapeform.world import PAPER_WORLDS

RESULTS = "results.csv"
MAX_RUNS = 100_000
"""The most runs a sweep may name (the product of its [grid]'s list lengths)."""
SUMMARY_COLUMNS = ("steps_to_goal_mean", "steps_to_goal_sem", "steps_to_goal_median",
                   "steps_to_goal_p90", "censored", "final_eval_episodes", "iterations",
                   "simulated_steps", "wall_seconds", "best_iteration", "converged")
SHORT = {"seed": "s", "beta": "b", "chains": "c", "iterations": "it"}
"""Name prefixes of common grid fields (others are written ``field=value``)."""


@dataclass(frozen=True)
class Sweep:
    """A grid (field -> values, in file order) and the fields every run shares."""

    grid: dict[str, list[Any]]
    fixed: dict[str, Any]
    source: str = "sweep"

    def runs(self) -> list[tuple[str, TrainConfig]]:
        """``(folder name, configuration)`` of every run, in grid order (the last field
        varies fastest)."""
        keys = list(self.grid)
        out, names = [], set()
        for values in itertools.product(*(self.grid[k] for k in keys)):
            data = {**self.fixed, **dict(zip(keys, values))}
            if "shape" not in data:
                raise ShapeformError(f"{self.source}: no shape (in [grid] or [config])")
            if "world" not in data:
                if not isinstance(data["shape"], str) or data["shape"] not in PAPER_WORLDS:
                    raise ShapeformError(f"{self.source}: shape {data['shape']!r} needs a world")
                data["world"] = PAPER_WORLDS[data["shape"]]
            data.update(backend="serial", workers=0)  # parallel across runs, not inside
            config = TrainConfig.from_flat(data, source=self.source)
            name = run_name(dict(zip(keys, values)))
            if name in names:
                raise ShapeformError(f"{self.source}: two runs would be named {name!r}")
            names.add(name)
            out.append((name, config))
        return out


def load_sweep(path: str | Path) -> Sweep:
    """The sweep described by a TOML file (one clear error if it is not one)."""
    path = Path(path)
    data = read_toml(path, "sweep", ("grid", "config"), "[grid], [config]")
    grid = {k: v if isinstance(v, list) else [v] for k, v in data.get("grid", {}).items()}
    fixed = dict(data.get("config", {}))
    for table, names in (("grid", grid), ("config", fixed)):
        check_fields(path, f"[{table}]", names)
    both = sorted(set(grid) & set(fixed))
    if both:
        raise ShapeformError(f"{path}: {both} in both [grid] and [config]")
    if any(not values for values in grid.values()):
        raise ShapeformError(f"{path}: a [grid] field has no values")
    count = math.prod(len(values) for values in grid.values())
    if count > MAX_RUNS:
        raise ShapeformError(f"{path}: the [grid] names {count:,} runs, more than the "
                             f"{MAX_RUNS:,} allowed")
    sweep = Sweep(grid, fixed, str(path))
    sweep.runs()  # every combination must be a valid configuration
    return sweep


def run_name(values: dict[str, Any]) -> str:
    """A folder name from a run's grid values: ``line2_5x5_s0_b0.9_shared``."""
    parts = []
    for key, value in values.items():
        if key == "shared_policy":
            part = "shared" if value else "own"
        elif isinstance(value, bool):
            part = f"{key}={'yes' if value else 'no'}"
        elif key in ("shape", "world", "method", "schedule"):
            part = Path(str(value)).stem if "/" in str(value) else str(value)
        else:
            part = f"{SHORT.get(key, key + '=')}{value}"
        parts.append(re.sub(r"[^A-Za-z0-9.=:+-]", "-", part))
    return "_".join(parts) or "run"


def train_one(item: tuple[dict[str, Any], str, bool]) -> dict[str, Any]:
    """Train (or resume) one run of a sweep in a worker: ``(config, folder, ship)``; returns
    its summary and, with ``ship``, the folder's files (for a driver on another machine)."""
    data, folder, ship = item
    out = Path(folder)
    summary = ensure_trained(TrainConfig.from_json(data), out)
    files = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} if ship else {}
    return {"summary": summary, "files": files}


def finished_summary(config: TrainConfig, folder: Path) -> dict[str, Any] | None:
    """The summary of the finished run of ``config`` in ``folder`` (None: not finished);
    a run of another configuration there is refused."""
    if rundir.state(config, folder) != "finished":
        return None
    return rundir.read_summary(folder)


def write_results(path: Path, sweep: Sweep, runs: list[tuple[str, TrainConfig]],
                  summaries: dict[str, dict[str, Any]]) -> None:
    """``results.csv``: one row per finished run, in grid order."""
    grid = list(sweep.grid)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["run", *grid, *SUMMARY_COLUMNS])
    for name, config in runs:
        if name in summaries:
            s = summaries[name]
            values = config.flat()
            writer.writerow([name, *(values[k] for k in grid),
                             *(s.get(k, "") for k in SUMMARY_COLUMNS)])
    write_atomic(path, lambda h: h.write(buffer.getvalue().encode("utf-8")))


def run_sweep(sweep: Sweep, out: str | Path, executor: Executor,
              log=print) -> dict[str, dict[str, Any]]:
    """Run every unfinished run of ``sweep`` into ``out`` on ``executor``; returns each
    run's summary by name (``results.csv`` is rewritten as each run finishes)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ShapeformError(f"{out}: exists and is not a folder")
    with rundir.FolderLock(out, "sweep"):
        return _run_sweep(sweep, out, executor, log)


def _run_sweep(sweep: Sweep, out: Path, executor: Executor,
               log=print) -> dict[str, dict[str, Any]]:
    runs = sweep.runs()
    summaries: dict[str, dict[str, Any]] = {}
    todo = []
    for name, config in runs:
        found = finished_summary(config, out / name)
        if found is not None:
            summaries[name] = found
        else:
            todo.append((name, config))
    log(f"sweep {sweep.source}: {len(runs)} runs, {len(summaries)} finished before, "
        f"{len(todo)} to run on {executor.backend} ({executor.workers} workers)")
    write_results(out / RESULTS, sweep, runs, summaries)
    ship = executor.backend == "ray"
    began = time.perf_counter()

    def finished(i: int, result: dict[str, Any]) -> None:
        name = todo[i][0]
        for file, content in result["files"].items():
            target = out / name / file
            if not target.is_file() or target.read_bytes() != content:
                write_atomic(target, lambda h, c=content: h.write(c))
        summaries[name] = s = result["summary"]
        write_results(out / RESULTS, sweep, runs, summaries)
        log(f"[{len(summaries)}/{len(runs)}] {name}: {s['steps_to_goal_mean']:.4g} steps to "
            f"goal after {s['iterations']} iterations ({s['wall_seconds']:.1f} s; sweep "
            f"{time.perf_counter() - began:.0f} s)")

    executor.map(train_one, [(c.to_json(), str(out / n), ship) for n, c in todo],
                 on_result=finished)
    return summaries
