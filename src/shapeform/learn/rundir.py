"""The run folder: the files of one training run, and the only code that names them.

A run folder holds:

- ``config.json``: the ``TrainConfig`` (everything needed to rerun it; version 0.1's flat
  layout is read too) and its ``sources``: what the file names it holds held when the run
  began (the shape's and world's ASCII art, a world set's worlds, the initial policy's
  sha256 and its path from the run folder), so that the run resumes from any directory;
- ``history.csv``: one row per iteration: the learner's columns (simulated steps,
  estimates, line-search probes, step sizes, gradient norms, ...) plus ``iteration``,
  ``wall_seconds`` (training time so far, the warm-up not in it), ``cpu_seconds`` (the CPU
  time this process spent in those iterations, ``time.process_time``: all of it with the
  serial backend; the workers' CPU of ``--backend processes`` or ``ray`` is not in it; nan
  after resuming a checkpoint written before it was recorded), the per-iteration evaluation
  (``eval_steps_mean``, ``eval_episodes``, ``eval_censored``) and ``best_steps_mean``;
- ``policy.npz``: the best policy seen, by its per-iteration evaluation (not the last);
- ``checkpoint.npz``: the learner's state and the run's, after every iteration, and
  ``checkpoint.prev.npz``, the one before it (a damaged checkpoint falls back to it);
- ``.lock``: held (``fcntl.flock``) by the one process writing the folder, with its PID;
- ``events.log``: safeguards that fired (line-search caps, backtracks), and each process's
  warm-up (``learn.warmup``: its wall and CPU seconds, not on the training clock);
- ``summary.json``: written at the end, with the best policy's evaluation on
  ``final_eval_episodes`` random starts (``steps_to_goal_mean`` ...), ``wall_seconds``,
  ``cpu_seconds``, ``warmup_seconds`` and ``warmup_cpu_seconds`` (the warm-up of the
  process that finished the run; 0 if it trained no iteration), ``iterations`` and
  ``simulated_steps``.

Every file is written atomically (write, then rename) except ``history.csv``, which grows
by one appended and synced line per iteration, written before the checkpoint: a reader
drops a last line cut short by a kill. Nothing here executes code on load (no pickle), and
every file read is checked (``shapeform.schema``): a checkpoint's run fields by key, dtype
and range, the history's header and rows; a damaged file is refused in one line naming it.

A folder is in one of three states for a given configuration (``state``): ``"new"`` (no
run), ``"unfinished"`` (a run of that configuration without a summary) or ``"finished"``;
a run of another configuration there is refused.
"""

from __future__ import annotations

import csv
import dataclasses
import fcntl
import io
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from shapeform import schema
from shapeform.atomic import write_atomic, write_json_atomic, write_text_atomic
from shapeform.errors import ShapeformError, warn
from shapeform.learn.config import TrainConfig, load_config
from shapeform.limits import MAX_COUNT

CONFIG, HISTORY, POLICY, CHECKPOINT, SUMMARY, EVENTS = (
    "config.json", "history.csv", "policy.npz", "checkpoint.npz", "summary.json", "events.log")
if TYPE_CHECKING:
    from typing_extensions import Self

PREVIOUS_CHECKPOINT = "checkpoint.prev.npz"
MAX_HISTORY_BYTES = 256 * 2**20
"""The largest ``history.csv`` read (256 MiB: about half a million iterations)."""
RUN_FILES = (CONFIG, HISTORY, POLICY, CHECKPOINT, PREVIOUS_CHECKPOINT, SUMMARY)
LOCK = ".lock"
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
    if not same_run(read_config(folder), config, folder):
        raise ShapeformError(f"{folder}: holds a run with another configuration; remove it "
                             "or choose another --out")
    return "finished" if (folder / SUMMARY).is_file() else "unfinished"


def same_run(saved: TrainConfig, config: TrainConfig, folder: str | Path) -> bool:
    """Whether ``config`` is the run ``folder`` holds (``saved``): equal, or equal but for
    the spelling of the initial policy's path, when ``config``'s names the file the run
    recorded (its path from the run folder: a curriculum named from another directory)."""
    if saved == config:
        return True
    given = config.gpomdp.init_policy
    recorded = read_sources(folder).get("init_policy_from_run")
    if not given or recorded is None or os.path.relpath(
            Path(given).resolve(), Path(folder).resolve()) != recorded:
        return False
    gpomdp = dataclasses.replace(config.gpomdp, init_policy=saved.gpomdp.init_policy)
    return dataclasses.replace(config, gpomdp=gpomdp) == saved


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


# --- one writer per folder -------------------------------------------------------------

class FolderLock:
    """The one writer of a folder (a run's, a sweep's, a curriculum's): an exclusive
    ``fcntl.flock`` on ``folder/.lock``, which holds the writer's PID.

    The operating system releases the lock when its holder exits however it exits, so a
    lock left by a dead process is simply taken over; a live holder is named in the
    refusal. Released by ``release`` (or when the object is collected)."""

    def __init__(self, folder: str | Path, what: str = "run") -> None:
        self.folder = Path(folder)
        self.what = what
        self._handle: Any = None

    def acquire(self) -> FolderLock:
        if self._handle is not None:
            return self
        self.folder.mkdir(parents=True, exist_ok=True)
        handle = open(self.folder / LOCK, "a+", encoding="utf-8")  # noqa: SIM115 -- held
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read(32).strip() or "unknown"
            handle.close()
            raise ShapeformError(
                f"{self.folder}: in use by process {holder} (another shapeform writing this "
                f"{self.what}); wait for it to finish or stop it") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        self._handle = handle
        return self

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()  # closing the file releases the flock
            self._handle = None

    def __enter__(self) -> Self:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


# --- config and summary -----------------------------------------------------------------

def read_config(folder: str | Path) -> TrainConfig:
    return load_config(str(Path(folder) / CONFIG))


def write_config(folder: str | Path, config: TrainConfig,
                 sources: dict[str, str] | None = None) -> None:
    """``config.json``: the configuration and, under ``sources``, what its file names
    held when the run began (``run.sources_of``), so that the run resumes from any
    working directory."""
    data = config.to_json()
    if sources:
        data[SOURCES] = dict(sources)
    write_json_atomic(Path(folder) / CONFIG, data)


SOURCES = "sources"
SOURCE_KEYS = ("shape_ascii", "world_ascii", "worlds", "tasks", "init_policy_sha256",
               "init_policy_from_run")
"""What ``config.json``'s ``sources`` may hold (all text): the shape's and the world's ASCII
art, a world set's worlds (JSON: [name, art] each), a task set's tasks (JSON: [shape
name, shape art, world name, world art] each), and the initial policy file's sha256
and its path from the run folder."""


def read_sources(folder: str | Path) -> dict[str, str]:
    """``config.json``'s ``sources`` (empty for a run from before they were recorded)."""
    path = Path(folder) / CONFIG
    data = schema.read_json(path, "run configuration")
    found = data.get(SOURCES, {}) if isinstance(data, dict) else {}
    if not isinstance(found, dict) or set(found) - set(SOURCE_KEYS):
        raise ShapeformError(f"{path}: {SOURCES}: expected a table of {', '.join(SOURCE_KEYS)}")
    return {k: schema.text(v, str(path), f"{SOURCES}.{k}", max_len=schema.MAX_TEXT_FILE)
            for k, v in found.items()}


def read_summary(folder: str | Path) -> dict[str, Any]:
    path = Path(folder) / SUMMARY
    summary = schema.read_json(path, "summary", constants=True)
    if not isinstance(summary, dict):
        raise ShapeformError(f"{path}: the summary is not a JSON object")
    return summary


def write_summary(folder: str | Path, summary: dict[str, Any]) -> None:
    write_json_atomic(Path(folder) / SUMMARY, summary)


def append_events(folder: str | Path, lines: list[str]) -> None:
    with open(Path(folder) / EVENTS, "a", encoding="utf-8") as handle:
        handle.writelines(line + "\n" for line in lines)


# --- checkpoint -------------------------------------------------------------------------

class DamagedCheckpoint(ShapeformError):
    """A checkpoint that cannot be read or fails its schema."""


RUN_SCALARS = {"run_iteration": "iu", "run_elapsed": "f", "run_best_mean": "f",
               "run_best_iteration": "iu", "run_last_mean": "f"}
"""The run's fields of a checkpoint and their dtype kinds (``run_best_score`` and
``run_cpu`` are optional: older checkpoints lack them)."""
OPTIONAL_RUN_SCALARS = {"run_best_score": "f", "run_cpu": "f"}


def check_checkpoint(path: Path, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``arrays`` if the run's fields are there with their dtypes, 0-d, in range (counts
    ``0..MAX_COUNT``, elapsed seconds finite and >= 0; means may be inf or nan, the value
    before any evaluation); the learner checks its own."""
    source = str(path)
    for key, kinds in {**RUN_SCALARS, **{k: v for k, v in OPTIONAL_RUN_SCALARS.items()
                                          if k in arrays}}.items():
        value = schema.array(arrays, key, source, kinds, ndim=0)
        if kinds == "iu":
            schema.whole(value, source, key, lo=0, hi=MAX_COUNT)
    schema.real(arrays["run_elapsed"], source, "run_elapsed", lo=0.0)
    if "run_cpu" in arrays and not math.isnan(float(arrays["run_cpu"])):  # nan: unknown
        schema.real(arrays["run_cpu"], source, "run_cpu", lo=0.0)
    if int(arrays["run_best_iteration"]) > int(arrays["run_iteration"]):
        raise schema.fail(source, "run_best_iteration", "is past run_iteration")
    for key, value in arrays.items():
        if value.dtype.kind not in "fiub":
            raise schema.fail(source, key, f"has dtype {value.dtype}, expected numbers")
    return arrays


def read_checkpoint_file(path: Path) -> dict[str, np.ndarray]:
    """The checked arrays of the checkpoint file ``path``; ``DamagedCheckpoint`` if it
    cannot be read or fails ``check_checkpoint``."""
    try:
        return check_checkpoint(path, schema.read_npz(path, "checkpoint"))
    except ShapeformError as exc:
        raise DamagedCheckpoint(str(exc)) from None


def read_checkpoint(folder: str | Path) -> dict[str, np.ndarray] | None:
    """The checkpoint's arrays (None if there is none); ``DamagedCheckpoint`` if it is
    damaged (``checkpoint_iteration`` tells how far a previous one goes)."""
    path = Path(folder) / CHECKPOINT
    if not path.exists():
        return None
    return read_checkpoint_file(path)


def checkpoint_iteration(path: Path) -> int | None:
    """The iteration of the checkpoint file ``path`` if it is good, else None."""
    if not path.is_file():
        return None
    try:
        return int(read_checkpoint_file(path)["run_iteration"])
    except DamagedCheckpoint:
        return None


def write_checkpoint(folder: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """Write the checkpoint atomically, the one before it kept as ``checkpoint.prev.npz``
    (renamed; between the two renames only the previous one exists, and ``--resume``
    takes it)."""
    folder = Path(folder)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    data = buffer.getvalue()
    target = folder / CHECKPOINT
    staged = folder / ".checkpoint.next.npz"
    write_atomic(staged, lambda handle: handle.write(data))
    if target.is_file():
        os.replace(target, folder / PREVIOUS_CHECKPOINT)
    os.replace(staged, target)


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
    short by a kill is dropped. Refused in one line: a file over ``MAX_HISTORY_BYTES``, not
    UTF-8, without an ``iteration`` column, or a row (but the last) that is not complete."""
    path = Path(folder) / HISTORY
    if not path.exists():
        return []
    lines = schema.read_text(path, "history", MAX_HISTORY_BYTES).splitlines()
    if not lines:
        return []
    try:
        raw = list(csv.reader(lines))
    except csv.Error as exc:
        raise ShapeformError(f"{path}: unreadable history ({exc})") from None
    header = raw[0]
    if "iteration" not in header or len(set(header)) != len(header):
        raise ShapeformError(f"{path}: the history has no 'iteration' column (or repeats a "
                             "column): the header line is damaged")
    rows = []
    for n, values in enumerate(raw[1:]):
        try:
            if len(values) != len(header):
                raise ValueError
            rows.append({k: _cell(v) for k, v in zip(header, values)})
        except ValueError:
            if n == len(raw) - 2:
                break
            raise ShapeformError(f"{path}: line {n + 2}: damaged (it should hold "
                                 f"{len(header)} numbers)") from None
    return rows


def _cell(text: str) -> float:
    if text == "":
        return math.nan
    if not text.isascii() or len(text) > 64:
        raise ValueError(text)
    return float(text)


def check_history(folder: str | Path, rows: list[dict[str, float]], iteration: int) -> None:
    """Refuse a history that does not hold iterations 1..``iteration`` in order (one cut
    short or edited): a resumed run would carry on from a record it does not have."""
    have = [row["iteration"] for row in rows if row["iteration"] <= iteration]
    if have != [float(k) for k in range(1, iteration + 1)]:
        last = int(have[-1]) if have and math.isfinite(have[-1]) else 0
        raise ShapeformError(
            f"{Path(folder) / HISTORY}: holds {len(have)} rows up to iteration {last}, but "
            f"the checkpoint is at iteration {iteration}: the history is truncated or "
            "damaged; restore it or start again in a new --out")


def resume_point(out: Path) -> dict[str, np.ndarray] | None:
    """The checkpoint a resumed run starts from: ``checkpoint.npz``, or if it is damaged
    (or missing while the previous one is there: a kill between the two renames)
    ``checkpoint.prev.npz``, with a warning; refused in one line if neither is good."""
    path, previous = out / CHECKPOINT, out / PREVIOUS_CHECKPOINT
    try:
        arrays = read_checkpoint(out)
        if arrays is not None or not previous.is_file():
            return arrays
        problem = f"{path} is missing"
    except DamagedCheckpoint as exc:
        problem = f"{path.name} is damaged ({str(exc).removeprefix(str(path) + ': ')})"
    good = checkpoint_iteration(previous)
    if good is None:
        rows = [r for r in _history_or_empty(out) if math.isfinite(r["iteration"])]
        last = int(rows[-1]["iteration"]) if rows else 0
        raise ShapeformError(f"{out}: {problem}; the last good iteration is {last} (in "
                             f"{HISTORY}), but no good checkpoint holds it: start "
                             "again in a new --out")
    warn(f"{out}: {problem}; the last good iteration is {good} "
         f"({PREVIOUS_CHECKPOINT}): resuming from it")
    return read_checkpoint_file(previous)


def _history_or_empty(out: Path) -> list[dict[str, float]]:
    try:
        return read_history(out)
    except ShapeformError:
        return []
