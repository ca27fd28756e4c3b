"""A training run: a learner driven iteration by iteration into its run folder.

``Run`` calls the learner's ``iterate``, evaluates its policy after every iteration (the
learning curve, the best policy kept, the policies held at ``eval.snapshot_at``'s times:
``learn.snapshots``), records the history, checkpoints, and at the end evaluates the best
policy and writes the summary (the files: ``shapeform.learn.rundir``'s). A run warms up
before its first iteration in a process (``learn.warmup``: its kernels compiled before
the training clock starts). A run killed at any point resumes from its last checkpoint.

Randomness: the learner's streams are keyed by the run's seed and the iteration; the
per-iteration evaluations share one seed derived from the run's (the same random starts
each time), the final evaluation another.

Library entry points: ``train`` (new or resumed), ``resume``, ``ensure_trained`` (reuse a
finished run, resume an unfinished one, or start it: what studies and sweeps need).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal, steps_to_hold
from shapeform.learn import rundir
from shapeform.learn.checks import check_clock
from shapeform.learn.config import BUDGET_FIELDS, EXECUTION_FIELDS, TrainConfig
from shapeform.learn.finals import HELD
from shapeform.learn.learner import make_learner
from shapeform.learn.mixture import evaluate_tasks
from shapeform.learn.snapshots import Marks, run_marks
from shapeform.learn.warmup import warm_up
from shapeform.parallel import Executor, make_executor
from shapeform.policy import Policy, load_policy, save_policy
from shapeform.seeding import EVAL, stream_state
from shapeform.task import Task, make_task, make_world_set_task
from shapeform.taskset import TaskSet, load_task_set, with_home
from shapeform.world import load_shape, load_world, parse_shape, parse_world
from shapeform.worldset import load_world_set

MIN_EVAL_EPISODES = 20
"""The fewest episodes of a per-iteration evaluation cut short by ``eval_budget``."""


def eval_seed(seed: int, final: bool = False) -> int:
    """The seed of a run's per-iteration (or final) evaluation."""
    return int(stream_state(seed, EVAL, 1_000_001 if final else 1_000_000)[0] >> np.uint64(1))


def task_of(config: TrainConfig, sources: dict[str, str] | None = None) -> Task:
    """The task a run evaluates in and saves its policy with: ``config.world``; with a
    run's ``sources`` (``config.json``), its shape and world from their recorded ASCII
    art, not from the files they were named by (which may be elsewhere, or gone)."""
    sources = sources or {}
    shape = (parse_shape(sources["shape_ascii"], source=config.shape)
             if "shape_ascii" in sources else load_shape(config.shape))
    world = (parse_world(sources["world_ascii"], source=config.world)
             if "world_ascii" in sources else load_world(config.world))
    return make_task(world, shape, config.symmetric).perturbed(config.perturbations.value())


def file_digest(path: str | Path) -> str:
    """The sha256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def sources_of(config: TrainConfig, task: Task, folder: str | Path,
               training: Task | TaskSet | None = None) -> dict[str, str]:
    """What a new run's file names hold (``config.json``'s ``sources``): the shape's and
    the world's ASCII art, a world set's worlds (``training``: its task; JSON, a list of
    [name, art]) or a task set's tasks (``TaskSet.record``), and the initial policy's sha256
    and path from the run folder."""
    sources = {"shape_ascii": task.shape.to_ascii(), "world_ascii": task.world.to_ascii()}
    if isinstance(training, TaskSet):
        sources["tasks"] = training.record()
    elif config.worlds and training is not None:
        worlds = training.worlds or (training.world,)
        sources["worlds"] = json.dumps([[w.name, w.to_ascii()] for w in worlds])
    init = config.gpomdp.init_policy
    if init and Path(init).is_file():
        sources["init_policy_sha256"] = file_digest(init)
        sources["init_policy_from_run"] = os.path.relpath(Path(init).resolve(),
                                                          Path(folder).resolve())
    return sources


def init_policy_of(config: TrainConfig, folder: str | Path, sources: dict[str, str]) -> str:
    """The file a run's initial policy is read from: ``init_policy`` as given, if it holds
    the recorded bytes (sha256), else the recorded path from the run folder (a curriculum
    or run resumed from another working directory); refused if neither does."""
    given = config.gpomdp.init_policy
    digest = sources.get("init_policy_sha256")
    if not given or not digest:
        return given
    candidates = [Path(given)]
    if "init_policy_from_run" in sources:
        candidates.append(Path(folder) / sources["init_policy_from_run"])
    for path in candidates:
        if path.is_file() and file_digest(path) == digest:
            return str(path)
    raise ShapeformError(f"{folder}: the run's initial policy {given} (sha256 {digest[:16]}...) "
                         f"is neither there nor at {candidates[-1]}")


def training_task_of(config: TrainConfig, task: Task,
                     sources: dict[str, str] | None = None) -> Task | TaskSet:
    """The task a run trains on: ``config.worlds``'s world set, or ``config.tasks``'s task
    set with ``task`` as its home (with a run's ``sources``, its recorded worlds or tasks:
    no file is read), else ``task`` itself (the run's ``task_of``)."""
    if config.tasks:
        task_set, home = load_task_set(config.tasks, (config.shape, config.world),
                                       config.symmetric, config.task_shares,
                                       config.task_weighting, (sources or {}).get("tasks", ""))
        return with_home(task_set, home, task)
    if not config.worlds:
        return task
    if sources and "worlds" in sources:
        worlds = [parse_world(art, source=name) for name, art in json.loads(sources["worlds"])]
    else:
        worlds = load_world_set(config.worlds, task.shape, config.held_out)
    return make_world_set_task(worlds, task.shape, config.symmetric,
                               name=config.worlds).perturbed(task.perturbations)


class Run:
    """A training run in folder ``out``: a learner, its evaluation and its files."""

    def __init__(self, config: TrainConfig, out: str | Path, progress: bool = True,
                 executor: Executor | None = None,
                 sources: dict[str, str] | None = None) -> None:
        """``sources``: the record of the run's files (``config.json``'s, or a curriculum's
        for its stages), else none: the files are read from here."""
        self.config = config
        self.out = Path(out)
        self.progress = progress
        self.task = task_of(config, sources)
        self.training_task = training_task_of(config, self.task, sources)
        self.sources = {**sources_of(config, self.task, self.out, self.training_task),
                        **(sources or {})}
        init = init_policy_of(config, self.out, self.sources)
        if init != config.gpomdp.init_policy:  # the learner reads it from where it is now
            config = dataclasses.replace(
                config, gpomdp=dataclasses.replace(config.gpomdp, init_policy=init))
        # estimates and evaluations run on the executor (``config.backend`` unless given);
        # it changes no number
        self._own_executor = executor is None
        self.executor = make_executor(config.backend, config.workers) if executor is None \
            else executor
        check_clock(config.time_clock, self.executor.backend, f"{self.out}: ")
        self.learner = make_learner(self.training_task, config, executor=self.executor)
        self.history: list[dict[str, float]] = []
        self._history_columns: list[str] | None = None  # set while the file matches history
        self.iteration = 0
        self.elapsed = 0.0
        self.cpu = 0.0  # this process's CPU seconds in the iterations (nan: not recorded)
        self.best_mean = math.inf
        self.best_score = math.inf  # what eval.select_by compares: best_mean, or training's
        self.best_iteration = 0
        self.best: Policy | None = None
        self.last_mean = math.inf
        self.warmup_seconds: float | None = None  # this process's warm-up (None: not yet)
        self.warmup_cpu = 0.0
        self.lock: rundir.FolderLock | None = None
        self._marks: Marks | None = None  # eval.snapshot_at's marks to pass (first step)

    # --- folder ---------------------------------------------------------------------

    @classmethod
    def create(cls, config: TrainConfig, out: str | Path, progress: bool = True,
               executor: Executor | None = None,
               sources: dict[str, str] | None = None) -> Run:
        """A new run; refused if ``out`` already holds one (nothing is overwritten) or
        another process writes it. The folder's lock is held until ``close``."""
        rundir.check_new(out)
        run = cls(config, out, progress, executor, sources)
        try:
            run.lock = rundir.FolderLock(run.out).acquire()
            rundir.check_new(out)  # again, now that no other writer can start one
            rundir.write_config(run.out, config, run.sources)
        except BaseException:
            run.close()
            raise
        return run

    @classmethod
    def resume(cls, out: str | Path, changes: dict[str, Any] | None = None,
               progress: bool = True, executor: Executor | None = None) -> Run:
        """Continue the run in ``out`` from its last checkpoint. ``changes`` (flat names)
        may change the budget and execution fields; any other given value must be the
        run's own. The folder's lock is held until ``close``; a damaged checkpoint falls
        back to the previous one (``resume_point``), and a history that does not reach the
        checkpoint is refused."""
        out = Path(out)
        if not rundir.is_run(out):
            raise ShapeformError(f"{out}: no run to resume (no {rundir.CONFIG})")
        lock = rundir.FolderLock(out).acquire()
        try:
            return cls._resume(out, changes, progress, executor, lock)
        except BaseException:
            lock.release()
            raise

    @classmethod
    def _resume(cls, out: Path, changes: dict[str, Any] | None, progress: bool,
                executor: Executor | None, lock: rundir.FolderLock) -> Run:
        config = rundir.read_config(out)
        saved = config.flat()
        mutable = BUDGET_FIELDS + EXECUTION_FIELDS
        for name, value in (changes or {}).items():
            if name not in mutable and saved[name] != value:
                raise ShapeformError(
                    f"{out}: --{name.replace('_', '-')} differs from the run's configuration "
                    f"({saved[name]!r}); only {', '.join(BUDGET_FIELDS)} may change "
                    "on --resume")
        budget = {k: v for k, v in (changes or {}).items() if k in mutable and saved[k] != v}
        sources = rundir.read_sources(out)
        if budget:
            config = config.replace(**budget)
            rundir.write_config(out, config, sources)
        arrays = rundir.resume_point(out)
        run = cls(config, out, progress, executor, sources or None)
        run.lock = lock
        try:
            if arrays is not None:
                run._load_checkpoint(arrays)
            else:
                rundir.check_history(out, rundir.read_history(out), 0)
        except BaseException:
            run.lock = None  # released by resume
            run.close()
            raise
        return run

    def _load_checkpoint(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore the run and the learner from checked ``arrays``; a learner state that
        does not load is a damaged checkpoint."""
        path = self.out / rundir.CHECKPOINT
        try:
            self.learner.load_state_arrays(
                {k[len("learner_"):]: v for k, v in arrays.items() if k.startswith("learner_")})
        except ShapeformError as exc:
            raise rundir.DamagedCheckpoint(f"{path}: {exc}") from None
        except (KeyError, ValueError, TypeError, IndexError, OverflowError) as exc:
            raise rundir.DamagedCheckpoint(
                f"{path}: the learner's state does not load ({type(exc).__name__}: "
                f"{str(exc)[:80]})") from None
        self.iteration = int(arrays["run_iteration"])
        self.elapsed = float(arrays["run_elapsed"])
        self.cpu = float(arrays["run_cpu"]) if "run_cpu" in arrays else math.nan
        self.best_mean = float(arrays["run_best_mean"])
        self.best_score = float(arrays.get("run_best_score", self.best_mean))
        self.best_iteration = int(arrays["run_best_iteration"])
        self.last_mean = float(arrays["run_last_mean"])
        if (self.out / rundir.POLICY).is_file():
            self.best = load_policy(self.out / rundir.POLICY)
        rows = rundir.read_history(self.out)
        rundir.check_history(self.out, rows, self.iteration)
        self.history = [row for row in rows if row["iteration"] <= self.iteration]

    def _record(self, row: dict[str, float]) -> None:
        """Append ``row`` to history.csv (rewriting the file when its columns change or it
        may hold lines past the checkpoint): O(1) per iteration, not O(iterations)."""
        if self._history_columns is not None and list(row) == self._history_columns:
            rundir.append_history(self.out, self._history_columns, row)
            return
        rundir.write_history(self.out, self.history)
        same = all(list(r) == list(row) for r in self.history)
        self._history_columns = list(row) if same else None

    def _checkpoint(self) -> None:
        arrays = {f"learner_{k}": v for k, v in self.learner.state_arrays().items()}
        arrays.update(run_iteration=np.array(self.iteration), run_elapsed=np.array(self.elapsed),
                      run_cpu=np.array(self.cpu),
                      run_best_mean=np.array(self.best_mean),
                      run_best_score=np.array(self.best_score),
                      run_best_iteration=np.array(self.best_iteration),
                      run_last_mean=np.array(self.last_mean))
        rundir.write_checkpoint(self.out, arrays)

    # --- training -------------------------------------------------------------------

    def spent(self) -> float:
        """The training time ``time_limit`` counts (``time_clock``): wall seconds, or this
        process's CPU seconds, evaluations excluded from both."""
        if self.config.time_clock == "wall":
            return self.elapsed
        if not math.isfinite(self.cpu):
            raise ShapeformError(f"{self.out}: time_clock cpu, but the checkpoint holds no "
                                 "CPU seconds (a run from before they were recorded)")
        return self.cpu

    def snapshots(self) -> Marks:
        """``learn.snapshots.run_marks``, set at this process's first step (or finish)."""
        if self._marks is None:
            self._marks = run_marks(self.config, self.out, self.spent())
        return self._marks

    def budget_left(self) -> bool:
        c = self.config
        if c.iterations and self.iteration >= c.iterations:
            return False
        if c.time_limit and self.spent() >= c.time_limit:
            return False
        if c.target_steps and self.last_mean <= c.target_steps:
            return False
        return not (self.iteration and self.learner.converged())

    def _evaluate(self, policy: Policy, row: dict[str, float]) -> tuple[float, int, int]:
        c = self.config.eval
        episodes = c.episodes
        spg = row.get("train_steps_per_goal", math.nan)
        if c.budget and math.isfinite(spg) and spg > 0:
            episodes = min(episodes, max(MIN_EVAL_EPISODES, int(c.budget / spg)))
        if episodes <= 0:
            return math.nan, 0, 0
        result = steps_to_hold(self.task, policy, episodes, eval_seed(self.config.seed),
                               c.hold, c.max_steps, executor=self.executor).steps
        return result.mean, episodes, result.censored

    def _at_home(self, policy: Policy) -> Policy:
        """``policy`` labelled with the run's world (a world set's is its canvas)."""
        if self.training_task is self.task:
            return policy
        return dataclasses.replace(policy, world_name=self.task.world.name,
                                   world_ascii=self.task.world.to_ascii())

    def _score(self, mean: float, row: dict[str, float]) -> float:
        """What chooses the best policy (``eval.select_by``): the per-iteration evaluation,
        or for gradient ascent the training steps per goal at the new point (also final's)."""
        if self.config.eval.select_by in ("train", "final") and self.config.method == "gpomdp":
            return row.get("train_steps_per_goal", math.nan)
        return mean

    def warm_up(self) -> float:
        """``learn.warmup.warm_up`` for this run (its kernels compiled before the clock
        starts; no number of the run changes); its seconds are added to ``summary.json``'s
        ``warmup_seconds`` and ``warmup_cpu_seconds`` and logged. Returns its wall seconds."""
        wall, cpu = warm_up(self.learner, self._at_home(self.learner.policy()), self.task,
                            self.training_task, self.config.seed, self.config.eval.hold)
        self.warmup_seconds = (self.warmup_seconds or 0.0) + wall
        self.warmup_cpu += cpu
        line = (f"iteration {self.iteration}: warm-up: kernels compiled or loaded in "
                f"{wall:.3f} s wall, {cpu:.3f} s CPU, off the training clock")
        rundir.append_events(self.out, [line])
        return wall

    def step(self) -> dict[str, float]:
        """One iteration: learn, evaluate, record, checkpoint; the first in this process
        warms up first (``warm_up``), off the clock."""
        if self.warmup_seconds is None:
            self.warm_up()
        start, cpu = time.perf_counter(), time.process_time()
        row = dict(self.learner.iterate())
        policy = self._at_home(self.learner.policy())
        self.elapsed += time.perf_counter() - start
        self.cpu += time.process_time() - cpu
        mean, episodes, censored = self._evaluate(policy, row)
        self.snapshots().passed(self.spent(), lambda: self.best)
        self.iteration += 1
        self.last_mean = mean
        score = self._score(mean, row)
        held = self.config.eval.select_by == "final" and row.get("finals") == HELD  # any score
        better = math.isfinite(score) and math.isfinite(mean) and (score < self.best_score or held)
        if better or self.best is None:
            if better:
                self.best_mean, self.best_score = mean, score
                self.best_iteration = self.iteration
            self.best = policy
            save_policy(self.out / rundir.POLICY, policy)
        row = {"iteration": float(self.iteration), "wall_seconds": self.elapsed,
               "cpu_seconds": self.cpu, **row,
               "eval_steps_mean": mean, "eval_episodes": float(episodes),
               "eval_censored": float(censored), "best_steps_mean": self.best_mean}
        self.history.append(row)
        events = getattr(self.learner, "events", None)
        if events:
            rundir.append_events(self.out, events)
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
        """Stop the executor's workers if this run started them; release the folder."""
        try:
            if self._own_executor:
                self.executor.close()
        finally:
            if self.lock is not None:
                self.lock.release()
                self.lock = None

    def finish(self) -> dict[str, Any]:
        """Evaluate the best policy on the final starts; write and return the summary."""
        c = self.config
        policy = self.best if self.best is not None else self._at_home(self.learner.policy())
        if self.best is None:
            save_policy(self.out / rundir.POLICY, policy)
        self.snapshots().finish(lambda: policy)
        final = steps_to_goal(self.task, policy, c.eval.final_episodes,
                              eval_seed(c.seed, True), c.eval.max_steps, executor=self.executor)
        last = self.history[-1] if self.history else {}
        summary = {
            "steps_to_goal_mean": final.mean, "steps_to_goal_sem": final.sem,
            "steps_to_goal_median": final.median, "steps_to_goal_p90": final.p90,
            "steps_to_goal_max": final.max, "censored": final.censored,
            "final_eval_episodes": final.episodes, "final_eval_seconds": final.seconds,
            "eval_max_steps": final.max_steps,
            "wall_seconds": self.elapsed, "cpu_seconds": self.cpu,
            "warmup_seconds": self.warmup_seconds or 0.0,
            "warmup_cpu_seconds": self.warmup_cpu,
            "iterations": self.iteration,
            "simulated_steps": int(last.get("simulated_steps", 0)),
            "best_iteration": self.best_iteration, "best_eval_steps_mean": self.best_mean,
            "converged": bool(self.iteration and self.learner.converged()),
            "shape": c.shape, "world": c.world, "method": c.method, "seed": c.seed,
        }
        if c.worlds:
            summary.update(worlds=c.worlds, training_worlds=self.training_task.n_worlds)
        if isinstance(self.training_task, TaskSet):
            summary["tasks"] = evaluate_tasks(self.training_task, policy, c.eval.final_episodes,
                                              eval_seed(c.seed, True), c.eval.max_steps,
                                              self.executor)
        rundir.write_summary(self.out, summary)
        return summary


def _progress(config: TrainConfig, done: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=config.iterations or None, initial=done, desc=f"train {config.shape}",
                unit="it", file=sys.stderr, dynamic_ncols=True)


# --- the library entry points -----------------------------------------------------------

def train(config: TrainConfig, out: str | Path, resume: bool = False,
          progress: bool = False, executor: Executor | None = None) -> dict[str, Any]:
    """Train (or, with ``resume``, continue) a run in ``out``; returns its summary.
    ``executor`` (default: the one ``config.backend`` names) runs its estimates and
    evaluations."""
    run = (Run.resume(out, config.flat(), progress, executor) if resume
           else Run.create(config, out, progress, executor))
    return run.train()


def ensure_trained(config: TrainConfig, out: str | Path, progress: bool = False,
                   executor: Executor | None = None,
                   sources: dict[str, str] | None = None) -> dict[str, Any]:
    """The summary of the run of ``config`` in ``out``: a finished run is reused, an
    unfinished one resumed (with ``config``'s execution settings, recorded as on
    ``--resume``), a missing one started (``sources``: the record of its files, see
    ``Run``); another run there is refused."""
    found = rundir.state(config, out)
    if found == "finished":
        return rundir.read_summary(out)
    if found == "unfinished":
        execution = {k: v for k, v in config.flat().items() if k in EXECUTION_FIELDS}
        return Run.resume(out, execution, progress=progress, executor=executor).train()
    return Run.create(config, out, progress, executor, sources).train()


def train_job(job: tuple[TrainConfig, str | Path],
              executor: Executor | None = None) -> tuple[dict[str, Any], float]:
    """``ensure_trained`` for one ``(config, folder)``: the run's summary and the seconds it
    took here, evaluations included (module-level: a process pool maps it, serial inside)."""
    config, folder = job
    start = time.perf_counter()
    summary = ensure_trained(config, folder, executor=executor)
    return summary, time.perf_counter() - start
