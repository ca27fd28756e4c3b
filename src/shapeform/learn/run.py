"""Training runs and their folders: ``shapeform train`` and ``shapeform plot``.

A run folder holds:

- ``config.json``: the ``TrainConfig`` (everything needed to rerun it);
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

Every file is written atomically except ``history.csv``, which grows by one appended (and
synced) line per iteration, written before the checkpoint: a run killed at any point
resumes (``--resume``) from its last checkpointed iteration, drops any history line past it
(a half-written last line included) and its history continues.
Randomness: the learner's streams are keyed by the run's seed and the iteration; the
per-iteration evaluation uses one fixed seed derived from the run's seed (so successive
evaluations share their random starts), the final evaluation another one.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
import sys
import tempfile
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from shapeform.atomic import write_atomic, write_json_atomic, write_text_atomic
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.learn.config import (
    EXECUTION_FIELDS,
    HQL_TIES,
    METHODS,
    SCHEDULES,
    TrainConfig,
    field_types,
    help_strings,
    load_config,
)
from shapeform.learn.learner import learner_class
from shapeform.parallel import BACKENDS, Executor, make_executor
from shapeform.policy import Policy, load_policy, save_policy, uniform_policy
from shapeform.seeding import EVAL, stream_state
from shapeform.task import Task, make_task
from shapeform.world import PAPER_WORLDS, load_shape, load_world

CONFIG, HISTORY, POLICY, CHECKPOINT, SUMMARY, EVENTS = (
    "config.json", "history.csv", "policy.npz", "checkpoint.npz", "summary.json", "events.log")
RUN_FILES = (CONFIG, HISTORY, POLICY, CHECKPOINT, SUMMARY)
BUDGET_FIELDS = ("iterations", "time_limit", "target_steps")
"""Fields a resumed run may change (to extend its budget); the others are the run's."""
MIN_EVAL_EPISODES = 20


def eval_seed(seed: int, final: bool = False) -> int:
    return int(stream_state(seed, EVAL, 1_000_001 if final else 1_000_000)[0] >> np.uint64(1))


def task_of(config: TrainConfig) -> Task:
    return make_task(load_world(config.world), load_shape(config.shape), config.symmetric)


class Run:
    """A training run in folder ``out``: a learner, its evaluation and its files."""

    def __init__(self, config: TrainConfig, out: str | Path, progress: bool = True,
                 executor: Executor | None = None) -> None:
        self.config = config
        self.out = Path(out)
        self.progress = progress
        self.task = task_of(config)
        # estimates and evaluations run on the executor (``config.backend`` unless given);
        # it changes no number
        self._own_executor = executor is None
        self.executor = make_executor(config.backend, config.workers) if executor is None \
            else executor
        self.learner = learner_class(config.method)(self.task, config, executor=self.executor)
        self.history: list[dict[str, float]] = []
        self._history_columns: list[str] | None = None  # set while the file matches history
        self.iteration = 0
        self.elapsed = 0.0
        self.best_mean = math.inf
        self.best_iteration = 0
        self.best: Policy | None = None
        self.last_mean = math.inf

    # --- folder ---------------------------------------------------------------------

    @classmethod
    def create(cls, config: TrainConfig, out: str | Path, progress: bool = True,
               executor: Executor | None = None) -> Run:
        """A new run; refused if ``out`` already holds one (nothing is overwritten)."""
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise ShapeformError(f"{out}: exists and is not a folder")
        present = [name for name in RUN_FILES if (out / name).exists()]
        if present:
            raise ShapeformError(
                f"{out}: already holds a run ({', '.join(present)}); use --resume to continue "
                "it or choose another --out")
        run = cls(config, out, progress, executor)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / CONFIG, config.to_json())
        return run

    @classmethod
    def resume(cls, out: str | Path, changes: dict[str, Any] | None = None,
               progress: bool = True, executor: Executor | None = None) -> Run:
        """Continue the run in ``out`` from its last checkpoint (budget and execution
        fields may change)."""
        out = Path(out)
        if not (out / CONFIG).is_file():
            raise ShapeformError(f"{out}: no run to resume (no {CONFIG})")
        config = load_config(str(out / CONFIG))
        changes = dict(changes or {})
        for name, value in changes.items():
            if name not in BUDGET_FIELDS + EXECUTION_FIELDS and getattr(config, name) != value:
                raise ShapeformError(
                    f"{out}: --{name.replace('_', '-')} differs from the run's configuration "
                    f"({getattr(config, name)!r}); only {', '.join(BUDGET_FIELDS)} may change "
                    "on --resume")
        budget = {k: v for k, v in changes.items()
                  if k in BUDGET_FIELDS + EXECUTION_FIELDS and getattr(config, k) != v}
        if budget:
            config = config.replace(**budget)
            write_json_atomic(out / CONFIG, config.to_json())
        run = cls(config, out, progress, executor)
        if (out / CHECKPOINT).is_file():
            run._load_checkpoint()
        return run

    def _load_checkpoint(self) -> None:
        path = self.out / CHECKPOINT
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError, EOFError) as exc:
            raise ShapeformError(f"{path}: unreadable checkpoint ({exc})") from None
        self.iteration = int(arrays["run_iteration"])
        self.elapsed = float(arrays["run_elapsed"])
        self.best_mean = float(arrays["run_best_mean"])
        self.best_iteration = int(arrays["run_best_iteration"])
        self.last_mean = float(arrays["run_last_mean"])
        self.learner.load_state_arrays(
            {k[len("learner_"):]: v for k, v in arrays.items() if k.startswith("learner_")})
        if (self.out / POLICY).is_file():
            self.best = load_policy(self.out / POLICY)
        self.history = [row for row in read_history(self.out / HISTORY)
                        if row["iteration"] <= self.iteration]

    def _record(self, row: dict[str, float]) -> None:
        """Append ``row`` to history.csv (rewriting the file when its columns change or it
        may hold lines past the checkpoint): O(1) per iteration, not O(iterations)."""
        path = self.out / HISTORY
        if self._history_columns is not None and list(row) == self._history_columns:
            with open(path, "a", encoding="utf-8") as handle:
                handle.write(",".join(repr(float(row[k])) for k in self._history_columns) + "\n")
                handle.flush()
                os.fsync(handle.fileno())
            return
        write_history(path, self.history)
        self._history_columns = list(row) if all(list(r) == list(row) for r in self.history) else None

    def _checkpoint(self) -> None:
        arrays = {f"learner_{k}": v for k, v in self.learner.state_arrays().items()}
        arrays.update(run_iteration=np.array(self.iteration), run_elapsed=np.array(self.elapsed),
                      run_best_mean=np.array(self.best_mean),
                      run_best_iteration=np.array(self.best_iteration),
                      run_last_mean=np.array(self.last_mean))
        write_atomic(self.out / CHECKPOINT, lambda handle: np.savez(handle, **arrays))

    # --- training -------------------------------------------------------------------

    def budget_left(self) -> bool:
        c = self.config
        if c.iterations and self.iteration >= c.iterations:
            return False
        if c.time_limit and self.elapsed >= c.time_limit:
            return False
        if c.target_steps and self.last_mean <= c.target_steps:
            return False
        return not (self.iteration and self.learner.converged())

    def _evaluate(self, policy: Policy, row: dict[str, float]) -> tuple[float, int, int]:
        c = self.config
        episodes = c.eval_episodes
        spg = row.get("train_steps_per_goal", math.nan)
        if c.eval_budget and math.isfinite(spg) and spg > 0:
            episodes = min(episodes, max(MIN_EVAL_EPISODES, int(c.eval_budget / spg)))
        if episodes <= 0:
            return math.nan, 0, 0
        result = steps_to_goal(self.task, policy, episodes, eval_seed(c.seed), c.eval_max_steps,
                               executor=self.executor)
        return result.mean, episodes, result.censored

    def step(self) -> dict[str, float]:
        """One iteration: learn, evaluate, record, checkpoint."""
        start = time.perf_counter()
        row = dict(self.learner.iterate())
        policy = self.learner.policy()
        self.elapsed += time.perf_counter() - start
        mean, episodes, censored = self._evaluate(policy, row)
        self.iteration += 1
        self.last_mean = mean
        if math.isfinite(mean) and mean < self.best_mean:
            self.best_mean, self.best_iteration, self.best = mean, self.iteration, policy
            save_policy(self.out / POLICY, policy)
        elif self.best is None:
            self.best = policy
            save_policy(self.out / POLICY, policy)
        row = {"iteration": float(self.iteration), "wall_seconds": self.elapsed, **row,
               "eval_steps_mean": mean, "eval_episodes": float(episodes),
               "eval_censored": float(censored), "best_steps_mean": self.best_mean}
        self.history.append(row)
        events = getattr(self.learner, "events", None)
        if events:
            with open(self.out / EVENTS, "a", encoding="utf-8") as handle:
                handle.writelines(line + "\n" for line in events)
            events.clear()
        self._record(row)
        self._checkpoint()
        return row

    def train(self) -> dict[str, Any]:
        """Iterate until the budget is spent, then evaluate the best policy and write
        ``summary.json``. Ctrl-C stops after the last finished iteration (resumable)."""
        bar = _progress(self.config, self.iteration, self.progress)
        try:
            while self.budget_left():
                row = self.step()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(steps=f"{row['eval_steps_mean']:.4g}",
                                    best=f"{self.best_mean:.4g}",
                                    sim=f"{row.get('simulated_steps', 0):.3g}",
                                    elapsed=f"{self.elapsed:.0f}s", refresh=False)
            return self.finish()
        finally:
            if bar is not None:
                bar.close()
            self.close()

    def close(self) -> None:
        """Stop the executor's workers if this run started them."""
        if self._own_executor:
            self.executor.close()

    def finish(self) -> dict[str, Any]:
        c = self.config
        policy = self.best if self.best is not None else self.learner.policy()
        if self.best is None:
            save_policy(self.out / POLICY, policy)
        final = steps_to_goal(self.task, policy, c.final_eval_episodes, eval_seed(c.seed, True),
                              c.eval_max_steps, executor=self.executor)
        last = self.history[-1] if self.history else {}
        summary = {
            "steps_to_goal_mean": final.mean, "steps_to_goal_sem": final.sem,
            "steps_to_goal_median": final.median, "steps_to_goal_p90": final.p90,
            "steps_to_goal_max": final.max, "censored": final.censored,
            "final_eval_episodes": final.episodes, "final_eval_seconds": final.seconds,
            "eval_max_steps": final.max_steps,
            "wall_seconds": self.elapsed, "iterations": self.iteration,
            "simulated_steps": int(last.get("simulated_steps", 0)),
            "best_iteration": self.best_iteration, "best_eval_steps_mean": self.best_mean,
            "converged": bool(self.iteration and self.learner.converged()),
            "shape": c.shape, "world": c.world, "method": c.method, "seed": c.seed,
        }
        write_json_atomic(self.out / SUMMARY, summary)
        return summary


def _progress(config: TrainConfig, done: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=config.iterations or None, initial=done, desc=f"train {config.shape}",
                unit="it", file=sys.stderr, dynamic_ncols=True)


# --- history.csv ------------------------------------------------------------------------

def write_history(path: Path, rows: list[dict[str, float]]) -> None:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, restval="", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: repr(float(v)) for k, v in row.items()})
    write_text_atomic(path, buffer.getvalue())


def read_history(path: str | Path) -> list[dict[str, float]]:
    """The rows of a run's ``history.csv`` (empty if there is none)."""
    path = Path(path)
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
            if n == len(raw) - 1:  # a last line cut short by a kill: dropped
                break
            raise ShapeformError(f"{path}: unreadable history (line {n + 2})") from None
    return rows


# --- the library entry points -----------------------------------------------------------

def train(config: TrainConfig, out: str | Path, resume: bool = False,
          progress: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Train (or, with ``resume``, continue) a run in ``out``; returns its summary.
    ``executor`` (default: the one ``config.backend`` names) runs its estimates and
    evaluations."""
    run = (Run.resume(out, config.to_json(), progress, executor) if resume
           else Run.create(config, out, progress, executor))
    return run.train()


def demo(seconds: float = 10.0) -> int:
    """``make demo``: train line2 in 5x5 for a few seconds; print steps before and after."""
    config = TrainConfig(shape="line2", world="5x5", seed=1, time_limit=seconds)
    task = task_of(config)
    before = steps_to_goal(task, uniform_policy(task), 1000, eval_seed(1, True))
    print(f"line2 in 5x5, random policy: {before.mean:.2f} steps to goal (1,000 starts)")
    with tempfile.TemporaryDirectory() as out:
        summary = train(config, Path(out) / "run", progress=sys.stderr.isatty())
    print(f"after {summary['iterations']} iterations ({summary['wall_seconds']:.1f} s, "
          f"{summary['simulated_steps']:,} simulated steps): "
          f"{summary['steps_to_goal_mean']:.2f} steps to goal (1,000 starts)")
    return 0


# --- command line -----------------------------------------------------------------------

FLAG_ALIASES = {"hql_steps": ["--steps"]}
CHOICES = {"method": METHODS, "schedule": SCHEDULES, "backend": BACKENDS,
           "hql_ties": HQL_TIES}


def add_config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per ``TrainConfig`` field, with its help string; unset flags are absent
    from the parsed namespace (so a resumed run can tell what was given)."""
    helps = help_strings()
    types = field_types()
    defaults = TrainConfig()
    for f in fields(TrainConfig):
        flags = [f"--{f.name.replace('_', '-')}"] + FLAG_ALIASES.get(f.name, [])
        kind = types[f.name]
        text = f"{helps.get(f.name, '')} (default: {getattr(defaults, f.name)})"
        if kind is bool:
            parser.add_argument(*flags, dest=f.name, action=argparse.BooleanOptionalAction,
                                default=argparse.SUPPRESS, help=text)
        else:
            parser.add_argument(*flags, dest=f.name, type=kind, default=argparse.SUPPRESS,
                                choices=CHOICES.get(f.name), help=text)


def config_from_args(args: argparse.Namespace) -> dict[str, Any]:
    return {f.name: getattr(args, f.name) for f in fields(TrainConfig) if hasattr(args, f.name)}


def _train_command(args: argparse.Namespace) -> int:
    given = config_from_args(args)
    if args.resume:
        run = Run.resume(args.out, given, progress=not args.quiet)
    else:
        if "shape" not in given:
            raise ShapeformError("--shape is required for a new run")
        if "world" not in given:
            if given["shape"] not in PAPER_WORLDS:
                raise ShapeformError("--world is required for a shape that is not built in")
            given["world"] = PAPER_WORLDS[given["shape"]]
        run = Run.create(TrainConfig(**given), args.out, progress=not args.quiet)
    try:
        summary = run.train()
    except KeyboardInterrupt:
        print(f"interrupted after iteration {run.iteration}; continue with "
              f"'shapeform train --out {args.out} --resume'", file=sys.stderr)
        return 130
    print(f"{run.config.shape} in {run.config.world}: {summary['steps_to_goal_mean']:.2f} "
          f"steps to goal (+- {summary['steps_to_goal_sem']:.2f}, "
          f"{summary['final_eval_episodes']} starts, {summary['censored']} censored) after "
          f"{summary['iterations']} iterations, {summary['wall_seconds']:.1f} s, "
          f"{summary['simulated_steps']:,} simulated steps; best policy in "
          f"{Path(args.out) / POLICY}")
    return 0


def register_train(subparsers: Any) -> None:
    """Add ``shapeform train``."""
    parser = subparsers.add_parser(
        "train", help="train a group (GPOMDP/CONJPOMDP or HQL) into a run folder",
        description="Train a group and write a run folder (config.json, history.csv, "
                    "policy.npz, checkpoint.npz, summary.json). With --resume, continue the "
                    "run in --out from its last finished iteration.")
    parser.add_argument("--out", required=True, help="run folder (refused if it holds a run, "
                                                     "unless --resume)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    add_config_flags(parser)
    parser.set_defaults(func=_train_command)


def _plot_command(args: argparse.Namespace) -> int:
    from shapeform.plots import plot_training_curves

    plot_training_curves(args.runs, args.out, x=args.x, log_x=args.log_x)
    print(f"wrote {args.out}")
    return 0


def register_plot(subparsers: Any) -> None:
    """Add ``shapeform plot`` (the paper's Fig. 2 from run folders)."""
    parser = subparsers.add_parser(
        "plot", help="plot steps to goal per iteration of run folders (paper Fig. 2)")
    parser.add_argument("runs", nargs="+", metavar="DIR", help="run folders")
    parser.add_argument("--out", required=True, help="image file to write (.png)")
    parser.add_argument("--x", default="iteration", choices=["iteration", "seconds"],
                        help="x axis: the iteration (the paper's) or the training time")
    parser.add_argument("--log-x", action="store_true", help="log scale on the x axis too")
    parser.set_defaults(func=_plot_command)
