"""The run folder: the files of one training run, and the only code that names them.

A run folder holds:

- ``config.json``: the ``TrainConfig`` (everything needed to rerun it; version 0.1's flat
  layout is read too);
- ``history.csv``: one row per iteration: the learner's columns (simulated steps,
  estimates, line-search probes, step sizes, gradient norms, ...) plus ``iteration``,
  ``wall_seconds`` (training time so far), the per-iteration evaluation
  (``eval_steps_mean``, ``eval_episodes``, ``eval_censored``) and ``best_steps_mean``;
- ``policy.npz``: the best policy seen, by its per-iteration evaluation (not the last);
- ``checkpoint.npz``: the learner's state and the run's, after every iteration;
- ``events.log``: safeguards that fired (line-search caps, backtracks);
- ``summary.json``: written at the end, with the best policy's evaluation on
  ``final_eval_episodes`` random starts (``steps_to_goal_mean`` ...), ``wall_seconds``,
  ``iterations`` and ``simulated_steps``.

Every file is written atomically (write, then rename) except ``history.csv``, which grows
by one appended and synced line per iteration, written before the checkpoint: a reader
drops a last line cut short by a kill. Nothing here executes code on load (no pickle).

A folder is in one of three states for a given configuration (``state``): ``"new"`` (no
run), ``"unfinished"`` (a run of that configuration without a summary) or ``"finished"``;
a run of another configuration there is refused.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any, Literal

import numpy as np

from shapeform.atomic import write_atomic, write_json_atomic, write_text_atomic
from shapeform.errors import ShapeformError
from shapeform.learn.config import TrainConfig, load_config

CONFIG, HISTORY, POLICY, CHECKPOINT, SUMMARY, EVENTS = (
    "config.json", "history.csv", "policy.npz", "checkpoint.npz", "summary.json", "events.log")
RUN_FILES = (CONFIG, HISTORY, POLICY, CHECKPOINT, SUMMARY)
State = Literal["new", "unfinished", "finished"]


# --- what a folder holds ----------------------------------------------------------------

def is_run(folder: str | Path) -> bool:
    """Whether ``folder`` holds a run (its ``config.json``)."""
    return (Path(folder) / CONFIG).is_file()


def is_finished(folder: str | Path) -> bool:
    """Whether the run in ``folder`` has finished (a summary and a policy)."""
    folder = Path(folder)
    return (folder / SUMMARY).is_file() and (folder / POLICY).is_file()


def state(config: TrainConfig, folder: str | Path) -> State:
    """Where the run of ``config`` stands in ``folder``; a run of another configuration
    there is refused."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ShapeformError(f"{folder}: exists and is not a folder")
    if not is_run(folder):
        return "new"
    if read_config(folder) != config:
        raise ShapeformError(f"{folder}: holds a run with another configuration; remove it "
                             "or choose another --out")
    return "finished" if (folder / SUMMARY).is_file() else "unfinished"


def check_new(folder: str | Path) -> None:
    """Refuse to start a run in ``folder`` if it holds one (nothing is overwritten)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ShapeformError(f"{folder}: exists and is not a folder")
    present = [name for name in RUN_FILES if (folder / name).exists()]
    if present:
        raise ShapeformError(
            f"{folder}: already holds a run ({', '.join(present)}); use --resume to continue "
            "it or choose another --out")


def find_finished(paths: list[str | Path] | tuple[str | Path, ...]) -> list[Path]:
    """Every finished run folder at or directly under ``paths``, sorted."""
    folders: list[Path] = []
    for path in map(Path, paths):
        if not path.is_dir():
            raise ShapeformError(f"{path}: no such run folder")
        if is_run(path):
            folders.append(path)
        else:
            folders += [p for p in path.iterdir() if is_run(p)]
    return sorted(f for f in folders if is_finished(f))


# --- config and summary -----------------------------------------------------------------

def read_config(folder: str | Path) -> TrainConfig:
    return load_config(str(Path(folder) / CONFIG))


def write_config(folder: str | Path, config: TrainConfig) -> None:
    write_json_atomic(Path(folder) / CONFIG, config.to_json())


def read_summary(folder: str | Path) -> dict[str, Any]:
    path = Path(folder) / SUMMARY
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ShapeformError(f"{path}: unreadable summary ({exc})") from None


def write_summary(folder: str | Path, summary: dict[str, Any]) -> None:
    write_json_atomic(Path(folder) / SUMMARY, summary)


def append_events(folder: str | Path, lines: list[str]) -> None:
    with open(Path(folder) / EVENTS, "a", encoding="utf-8") as handle:
        handle.writelines(line + "\n" for line in lines)


# --- checkpoint -------------------------------------------------------------------------

def read_checkpoint(folder: str | Path) -> dict[str, np.ndarray] | None:
    """The checkpoint's arrays (None if there is none)."""
    path = Path(folder) / CHECKPOINT
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ShapeformError(f"{path}: unreadable checkpoint ({exc})") from None


def write_checkpoint(folder: str | Path, arrays: dict[str, np.ndarray]) -> None:
    write_atomic(Path(folder) / CHECKPOINT, lambda handle: np.savez(handle, **arrays))


# --- history.csv ------------------------------------------------------------------------

def write_history(folder: str | Path, rows: list[dict[str, float]]) -> None:
    """Rewrite ``history.csv`` with ``rows`` (their columns in order of appearance)."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, restval="", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: repr(float(v)) for k, v in row.items()})
    write_text_atomic(Path(folder) / HISTORY, buffer.getvalue())


def append_history(folder: str | Path, columns: list[str], row: dict[str, float]) -> None:
    """Append ``row`` (whose keys are the file's ``columns``) and sync it to disk."""
    with open(Path(folder) / HISTORY, "a", encoding="utf-8") as handle:
        handle.write(",".join(repr(float(row[k])) for k in columns) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def read_history(folder: str | Path) -> list[dict[str, float]]:
    """The rows of a run's ``history.csv`` (empty if there is none); a last line cut
    short by a kill is dropped."""
    path = Path(folder) / HISTORY
    if not path.is_file():
        return []
    try:
        with open(path, encoding="utf-8", newline="") as handle:
            raw = list(csv.DictReader(handle))
    except OSError as exc:
        raise ShapeformError(f"{path}: unreadable history ({exc})") from None
    rows = []
    for n, row in enumerate(raw):
        try:
            rows.append({k: float(v) if v != "" else math.nan for k, v in row.items()})
        except (TypeError, ValueError):
            if n == len(raw) - 1:
                break
            raise ShapeformError(f"{path}: unreadable history (line {n + 2})") from None
    return rows
