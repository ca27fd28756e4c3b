"""Deep-RL peers at equal wall time: parameter-shared PPO against gradient ascent and HQL.

Run in the deep-RL venv (``make deeprl-venv``; torch, Stable-Baselines3, PufferLib):

    .venv/deeprl/bin/python -m benchmarks deeprl                       # every task, 3 seeds
    .venv/deeprl/bin/python -m benchmarks deeprl --tasks line2 --seeds 0 --seconds 60

Methods, each trained on one task and seed into ``--out/<task>-<method>-seed<seed>`` (a
finished run is reused):

- ``gpomdp``: shapeform's gradient ascent with the defaults (Table I's) and the task's
  ``OURS_SETTINGS``, ``--ours-seconds`` of training time; on ``square16`` (16 agents in
  6x6) the curriculum ``docs/deeprl/square16-6x6.toml`` (``docs/large-groups/square16.toml``'s
  6x6 stages, from the uniform table: no 5x5 stage, so every stage's evaluations are in
  6x6), the curriculum's time counted from its first stage;
- ``hql``: hysteretic Q-learning with the paper's settings and the task's ``HQL_SETTINGS``,
  ``--ours-seconds``;
- ``ppo-puffer``: PPO (``examples/pufferlib_ppo.py``: one MLP for every agent, on
  PufferLib's vectorisation of ``VectorEnv``), ``--seconds``;
- ``ppo-sb3``: Stable-Baselines3's PPO (``examples/sb3_supersuit.py``'s settings) on
  ``shapeform.vector.sb3_vec_env``, ``--seconds``.

Both PPO learn from the environment's own reward (the oracle's goal reward) on one-hot
observations. Every method's clock is training time (evaluations excluded): wall time, or
with ``--clock cpu`` the process's CPU time, so that a run on a shared machine gets its
whole budget of computing. The tables' learners count it with ``TrainConfig.time_clock``
(``history.csv``'s ``wall_seconds`` or ``cpu_seconds``; ``cpu`` needs the serial backend,
which they run on here: the CPU time of a worker process would not be counted); a PPO
run's ``history.csv`` holds its clock's time as ``wall_seconds``, its ``summary.json``
names the clock. At checkpoints (``CHECKPOINTS``, up to ``--seconds``)
the network is evaluated on ``--eval-episodes`` random starts of the run's per-iteration
evaluation seed (``learn.run.eval_seed``: the starts the tables' learners are evaluated
on), sampled actions, cap ``--eval-max-steps``. A network better there than any before
becomes the run's best, and its figure is a second evaluation on other starts (so that the
choice's luck is not in the figure; the tables' learners choose by their training
estimates, ``select_by=train``). The best network at the end is measured on
``--final-episodes`` starts of the final evaluation seed, as the tables' returned policies
are.

The best-so-far figure at time t is the figure of the run's best choice among the
iterations or checkpoints finished by then (``benchmarks.anytime.best_at``). The tables'
HQL chooses by the per-iteration evaluation itself (``select_by``), so its curve carries
that choice's luck (its returned group's final evaluation does not). A learner given
``--ours-seconds`` < ``--seconds`` is shown at later times with its value at the end of
its budget: what a user of it gets at that wall time by training with that budget.

``--no-train``: only the finished runs in ``--out`` are read (a committed set of run
folders, say): a task, method or seed without one is left out (a line says so; the table
shows a task and method with none as not measured), and nothing is trained. A finished
run of gradient ascent or HQL is read at its own budget (its ``config.json``), not checked
against ``--ours-seconds``; one on another clock than ``--clock`` is refused.

``--held``: every run also writes the policy it holds at each ``--at`` time
(``learn.snapshots``; a PPO run always does, our learners with ``eval.snapshot_at``), and a
second table measures those policies by one measure for every method: exactly where the
task's chain is small enough (line2), else on ``--held-episodes`` common starts
(``benchmarks.held``). Unlike the best-so-far curve it carries no evaluation's luck. A PPO
run's choice among its checkpoints is still made on ``--eval-episodes`` starts: on line2,
200 let a lucky early network be kept to the end (``docs/deeprl/held.txt``); use 2,000.

``--obstacles``: the square4 groups (the last training run of each method) are also
measured in the five Fig. 6 worlds (``world.OBSTACLE_WORLDS``), with the untrained group:
the paper argues that actor-critic methods assume the environment will not change.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from benchmarks import held
from benchmarks.anytime import METHODS as TABLE_METHODS
from benchmarks.anytime import mean_curve, plot_curves, wins
from benchmarks.machine import describe
from shapeform.atomic import write_atomic, write_json_atomic
from shapeform.cli.common import positive_float, positive_int
from shapeform.env.observation import ONEHOTS
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig, preset_changes
from shapeform.learn.curriculum import load_curriculum, run_curriculum
from shapeform.learn.run import ensure_trained, eval_seed
from shapeform.learn.snapshots import Marks, folder_writer, read_snapshots
from shapeform.output import check_output
from shapeform.policy import Policy, load_policy, save_policy, task_metadata
from shapeform.studies import deeprl_peers
from shapeform.task import make_task
from shapeform.world import OBSTACLE_WORLDS, load_shape, load_world

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
TASKS: dict[str, tuple[str, str]] = {
    "line2": ("line2", "5x5"),
    "square4": ("square4", "7x7"),
    "ring8": ("ring8", "5x5"),
    "square16": ("benchmarks/shapes/square16.txt", "6x6"),
}
"""Task name -> (shape, world): Table I's line2, square4, ring8, and 16 agents in the
curriculum's 6x6 world."""
SQUARE16_CURRICULUM = "docs/deeprl/square16-6x6.toml"
SQUARE16_LAST_STAGE = "6x6"
PPO_METHODS = ("ppo-puffer", "ppo-sb3")
METHODS = ("gpomdp", "hql", *PPO_METHODS)
CHECKPOINTS = (1, 2, 3, 5, 7, 10, 15, 20, 30, 45, 60, 90, 120, 180, 240, 300, 450, 600,
               750, 900)
"""Training seconds after which a PPO network is evaluated (and at the end of its budget)."""
NETWORK = "best-network.npz"
OURS_SETTINGS: dict[str, dict[str, object]] = {
    "line2": {"preset": "projected-finals", "finalists": 2, "polish_after": 3,
              "tie_iterations": 40, "final_trial": 5, "final_steps": 1_000_000},
    "square4": {"preset": "wide-polish", "chains": 32, "chain_min": 50_000,
                "tie_iterations": 40},
}
"""Task name -> settings of our gradient ascent (``gpomdp``) on that task, by flat name
(``shapeform train --help``), laid over ``benchmarks.anytime.METHODS["gpomdp"]`` (on
``square16``: over the curriculum's ``[config]``, every stage). A ``"preset"`` entry lays
that preset's changes from the defaults first (``learn.config.preset_changes``), the
other entries over them. A task not here runs the defaults. line2: ``--preset
projected-finals`` (issue 25: ``--preset projected``'s restarts, 20 of 20 seeds within 1 %
of the optimum at 130 M steps, ``docs/optimum/README.md`` section 6, then the finals of
``learn.finals`` at range 16, so that the returned table is not one ascent's point at range
8, chosen by luck: ``docs/benchmarks.md``, "Deep-RL peers"), with 2 finalists after 3
stalled ascents instead of the preset's 4 after 12, 5-iteration trials of 1 M-step
estimates instead of 15 of 2 M, and every exploring ascent's first 40 iterations tied
(``learn.tied``), so that the finals begin within the first 30 s: SB3's PPO holds 3.1687
and 3.1816 there, where 8 finalists after 16 stalls (the setting before) held range-8
tables of 3.18-3.19 until their finals began at 65-77 CPU s (``docs/deeprl/held.txt``,
``docs/deeprl/line2-30s-tried.txt``). square4: ``--preset
wide-polish`` (the polished ascent's floor at range 12, later ascents polished too) with
the defaults' 32 chains an estimate instead of ``anytime``'s one (issue 25,
``docs/deeprl/square4-ours-tried.txt``: 8.04, 8.07, 8.10 on Table I's 10,000 starts after
600 CPU s, seeds 0-2, against 8.52, 8.26, 8.10 with the defaults after 300; PPO's:
7.98-8.10, so not a win on the mean), and every unpolished ascent's first 40 iterations
tied (``learn.tied``: the table moved as an additive model of the view would move; 7.94,
7.98 and 7.99 after 600 CPU s, seeds 0-2, ``docs/deeprl/square4-ours-tried.txt`` (9) and
(10)). The settings are part of each run's ``config.json``, and of ``--json``'s
``settings``; a run folder made with other settings is refused (another ``--out``)."""


HQL_SETTINGS: dict[str, dict[str, object]] = {"square16": {"eval_max_steps": 10_000}}
"""Task name -> settings of HQL on that task, laid over ``benchmarks.anytime.METHODS["hql"]``.
square16: its evaluations (per iteration and final) censored at 10,000 steps, the cap of
the PPO runs' (``--eval-max-steps``), instead of the default 1e6: HQL's 16 agents do not
form the square, and 200 of 200 per-iteration episodes at the 1e6 cap made one 300-s run
take hours of evaluation."""


LIBRARIES = {"ppo-puffer": ("torch", "pufferlib"), "ppo-sb3": ("torch", "stable_baselines3")}


def missing(method: str) -> list[str]:
    """The libraries ``method`` needs that are not installed here."""
    return [m for m in LIBRARIES.get(method, ()) if importlib.util.find_spec(m) is None]


CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}
"""PPO's training clock: wall time, or the process's CPU time (every thread's: torch runs
one), which other work on a shared machine does not eat into."""


class Clock:
    """Training time since the start (``CLOCKS[kind]``), evaluations excluded."""

    def __init__(self, kind: str = "wall") -> None:
        self.now = CLOCKS[kind]
        self.start = self.now()
        self.excluded = 0.0

    def elapsed(self) -> float:
        return self.now() - self.start - self.excluded

    def exclude(self, call: Callable[[], object]) -> object:
        t = self.now()
        try:
            return call()
        finally:
            self.excluded += self.now() - t


def network_table(logits: Callable[[np.ndarray], np.ndarray], task, method: str) -> Policy:
    """A memoryless network as the softmax table it is: ``logits`` (a batch of one-hot
    observations -> action logits) on each of the 6,561 views. Sampling the network and
    sampling this table are the same random choice (``softmax(logits)``), so the table is
    evaluated as the tables are (``steps_to_goal``), at the tables' speed."""
    theta = np.asarray(logits(ONEHOTS), dtype=np.float64)
    theta = theta - theta.max(axis=1, keepdims=True)
    return Policy(theta=theta[None], method=method, agents=task.n_agents,
                  **task_metadata(task))


class Checkpoints:
    """A PPO run's evaluations, best choice and ``history.csv`` rows (see the module
    docstring). ``table()`` gives the network's table now (``network_table``);
    ``snapshot()`` its parameters as numpy arrays."""

    def __init__(self, task, seed: int, seconds: float, args: argparse.Namespace) -> None:
        self.task, self.args = task, args
        self.select_seed = eval_seed(seed)
        self.report_seed = eval_seed(seed) + 1
        self.times = [t for t in CHECKPOINTS if t < seconds] + [seconds]
        self.clock = Clock(args.clock)
        self.rows: list[dict[str, float]] = []
        self.best_select = math.inf
        self.best_report = math.nan
        self.best_params: dict[str, np.ndarray] | None = None
        self.best_policy: Policy | None = None
        self.held: dict[float, Policy] = {}  # --at time -> the best network's table then
        self.marks = Marks(tuple(args.at), self.held.__setitem__, budget=seconds)

    def due(self) -> bool:
        return bool(self.times) and self.clock.elapsed() >= self.times[0]

    def over(self) -> bool:
        return not self.times

    def _mean(self, policy: Policy, seed: int) -> float:
        return steps_to_goal(self.task, policy, self.args.eval_episodes, seed,
                             self.args.eval_max_steps).mean

    def record(self, table: Callable[[], Policy], snapshot: Callable[[], dict],
               agent_steps: int) -> None:
        """Evaluate now (the clock stopped) and drop the checkpoints passed."""
        elapsed = self.clock.elapsed()
        self.marks.passed(elapsed, lambda: self.best_policy)

        def evaluate() -> float:
            policy = table()
            mean = self._mean(policy, self.select_seed)
            if mean < self.best_select:
                self.best_select = mean
                self.best_report = self._mean(policy, self.report_seed)
                self.best_params, self.best_policy = snapshot(), policy
            return mean

        mean = float(self.clock.exclude(evaluate))
        self.rows.append({"iteration": float(len(self.rows) + 1), "wall_seconds": elapsed,
                          "agent_steps": float(agent_steps), "eval_steps_mean": mean,
                          "best_steps_mean": self.best_report})
        while self.times and elapsed >= self.times[0]:
            self.times.pop(0)


def examples_module(name: str):
    """One of ``examples/``' scripts as a module (they share ``deeprl_common``)."""
    if str(EXAMPLES) not in sys.path:
        sys.path.insert(0, str(EXAMPLES))
    return __import__(name)


def parameters(module) -> dict[str, np.ndarray]:
    return {k: v.detach().numpy().copy() for k, v in module.state_dict().items()}


def train_ppo_puffer(name: str, seed: int, seconds: float, args: argparse.Namespace) -> tuple:
    """``examples/pufferlib_ppo.py``'s PPO, its batches until the budget."""
    ppo = examples_module("pufferlib_ppo")
    envs = ppo.make_envs(*TASKS[name], args.instances, args.max_cycles, seed)
    agent, optimiser, obs = ppo.start(envs, seed)
    points = Checkpoints(envs.driver_env.vector.task, seed, seconds, args)
    steps = 0
    while not points.over():
        obs = ppo.learn_batch(envs, agent, optimiser, obs, args.horizon)
        steps += args.horizon * envs.num_agents
        if points.due():
            points.record(lambda: puffer_table(agent, envs.driver_env.vector.task),
                          lambda: parameters(agent), steps)
    envs.close()
    return points, steps


def train_ppo_sb3(name: str, seed: int, seconds: float, args: argparse.Namespace) -> tuple:
    """``examples/sb3_supersuit.py``'s PPO on ``sb3_vec_env``, until the budget."""
    from stable_baselines3.common.callbacks import BaseCallback

    from shapeform.vector.sb3 import sb3_vec_env

    shape, world = TASKS[name]
    venv = sb3_vec_env(shape, world, args.copies, seed=seed, max_cycles=args.max_cycles)
    model = examples_module("sb3_supersuit").ppo(venv, seed)
    points = Checkpoints(model.get_env().envs.vector.task, seed, seconds, args)

    def record() -> None:
        points.record(lambda: sb3_table(model, points.task), lambda: parameters(model.policy),
                      model.num_timesteps)

    class Budget(BaseCallback):
        """Evaluates at the checkpoints (between a rollout and its update) and stops at
        the budget."""

        def _on_step(self) -> bool:
            return points.clock.elapsed() < seconds

        def _on_rollout_end(self) -> None:
            if points.due():
                record()

    model.learn(total_timesteps=10**12, callback=Budget())
    while not points.over():
        record()
    return points, model.num_timesteps


def puffer_table(agent, task) -> Policy:
    import torch

    with torch.no_grad():
        return network_table(lambda x: agent(torch.as_tensor(x))[0].logits.numpy(),
                             task, "ppo-puffer")


def sb3_table(model, task) -> Policy:
    import torch

    def logits(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            dist = model.policy.get_distribution(torch.as_tensor(x))
            return dist.distribution.logits.numpy()

    return network_table(logits, task, "ppo-sb3")


def ensure_ppo(name: str, method: str, seed: int, args: argparse.Namespace,
               folder: Path) -> dict:
    """The summary of a PPO run in ``folder`` (a finished one reused)."""
    if (folder / rundir.SUMMARY).exists():
        summary = rundir.read_summary(folder)
        made = (summary.get("seconds"), summary.get("clock", "wall"))
        if made != (args.seconds, args.clock):
            raise ShapeformError(f"{folder}: a run of {made[0]} s on the {made[1]} clock, "
                                 f"not {args.seconds} s on the {args.clock} clock (another "
                                 "--out, or the same flags)")
        return summary
    import torch

    torch.set_num_threads(1)  # two threads on a loaded 2-core machine: 10x slower calls
    train = train_ppo_puffer if method == "ppo-puffer" else train_ppo_sb3
    points, steps = train(name, seed, args.seconds, args)
    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(folder / NETWORK, lambda h: np.savez(h, **points.best_params))
    policy = points.best_policy
    save_policy(folder / rundir.POLICY, policy)
    points.marks.finish(lambda: policy)
    write = folder_writer(folder)
    for mark, table in points.held.items():
        write(mark, table)
    final = steps_to_goal(points.task, policy, args.final_episodes, eval_seed(seed, True),
                          args.eval_max_steps)
    rundir.write_history(folder, points.rows)
    summary = {"method": method, "task": name, "seed": seed, "seconds": args.seconds,
               "clock": args.clock,
               "wall_seconds": points.rows[-1]["wall_seconds"], "agent_steps": steps,
               "iterations": len(points.rows), "best_eval_steps_mean": points.best_report,
               "steps_to_goal_mean": final.mean, "steps_to_goal_sem": final.sem,
               "censored": final.censored, "final_eval_episodes": final.episodes,
               "eval_max_steps": args.eval_max_steps}
    write_json_atomic(folder / rundir.SUMMARY, summary)
    return summary


def ours_settings(name: str) -> dict[str, object]:
    """``OURS_SETTINGS[name]`` as flat settings, its preset's changes expanded."""
    own = dict(OURS_SETTINGS.get(name, {}))
    preset = own.pop("preset", None)
    return {**(preset_changes(str(preset)) if preset else {}), **own}


def table_settings(name: str, method: str) -> dict[str, object]:
    """The task's own settings of a table learner: ``ours_settings`` for gradient ascent,
    ``HQL_SETTINGS`` for HQL (a copy: the caller may add to it)."""
    return ours_settings(name) if method == "gpomdp" else dict(HQL_SETTINGS.get(name, {}))


SECONDS_COLUMN = {"wall": "wall_seconds", "cpu": "cpu_seconds"}
"""The column of a table learner's ``history.csv`` and ``summary.json`` that holds its
training time on each ``--clock``."""


def on_clock(rows: list[dict[str, float]], clock: str) -> list[dict[str, float]]:
    """A table learner's history with ``wall_seconds`` holding its training time on
    ``clock`` (what ``benchmarks.anytime.best_at`` reads, as a PPO run's history does)."""
    column = SECONDS_COLUMN[clock]
    return [{**row, "wall_seconds": row[column]} for row in rows]


def ensure_table_learner(name: str, method: str, seed: int, args: argparse.Namespace,
                         folder: Path) -> tuple[dict, list[dict[str, float]]]:
    """A gradient-ascent or HQL run (``benchmarks.anytime``'s settings, then the task's
    ``table_settings``) on ``--clock``: its summary and its history, ``wall_seconds`` the
    training time on that clock from the start of training (the summary's too)."""
    if name == "square16" and method == "gpomdp":
        return square16_curriculum(seed, folder, args.clock)
    if args.no_train:
        return finished_table_learner(folder, args.clock)
    shape, world = TASKS[name]
    own = table_settings(name, method)
    if args.held:
        own["snapshot_at"] = ",".join(f"{t:g}" for t in args.at)
    config = TrainConfig.from_flat({"shape": shape, "world": world, "method": method,
                                    "seed": seed, "time_limit": args.ours_seconds,
                                    "time_clock": args.clock, **TABLE_METHODS[method], **own})
    summary = dict(ensure_trained(config, folder))
    summary["wall_seconds"] = summary[SECONDS_COLUMN[args.clock]]
    return summary, on_clock(rundir.read_history(folder), args.clock)


def finished_table_learner(folder: Path, clock: str) -> tuple[dict, list[dict[str, float]]]:
    """A finished gradient-ascent or HQL run read as it is (``--no-train``): its summary
    and history as ``ensure_table_learner`` gives them, on ``clock``, whatever budget and
    settings its ``config.json`` records (runs of one task may have had different
    budgets: the committed square4 runs of gradient ascent 600 CPU s, HQL's 300)."""
    summary = dict(rundir.read_summary(folder))
    config = rundir.read_config(folder)
    if config.time_clock != clock:
        raise ShapeformError(f"{folder}: a run on the {config.time_clock} clock, not --clock "
                             f"{clock}")
    summary["wall_seconds"] = summary[SECONDS_COLUMN[clock]]
    return summary, on_clock(rundir.read_history(folder), clock)


def square16_curriculum(seed: int, folder: Path,
                        clock: str = "wall") -> tuple[dict, list[dict[str, float]]]:
    """``SQUARE16_CURRICULUM``'s stages up to its 6x6 one, seed ``seed``, each stage's
    ``time_limit`` on ``clock``; the history of its 6x6 stages with each stage's times (on
    ``clock``) offset by the stages before."""
    curriculum = load_curriculum(SQUARE16_CURRICULUM)
    names = [n for n, _ in curriculum.stages]
    stages = curriculum.stages[:names.index(SQUARE16_LAST_STAGE) + 1]
    fixed = {**curriculum.fixed, **ours_settings("square16"), "seed": seed,
             "time_clock": clock}
    curriculum = dataclasses.replace(curriculum, fixed=fixed, stages=stages)
    summaries = run_curriculum(curriculum, folder)
    history: list[dict[str, float]] = []
    offset, best = 0.0, math.inf
    column = SECONDS_COLUMN[clock]
    for stage, (_, own), summary in zip(curriculum.folders(), stages, summaries):
        world = {**curriculum.fixed, **own}.get("world")
        for row in rundir.read_history(folder / stage):
            if world == TASKS["square16"][1] and math.isfinite(row["best_steps_mean"]):
                best = min(best, row["best_steps_mean"])
                history.append({"wall_seconds": offset + row[column],
                                "best_steps_mean": best})
        offset += float(summary[column])
    last = dict(summaries[-1])
    last["wall_seconds"] = offset
    return last, history


def obstacles(groups: dict[str, list[tuple[str, Path]]], args: argparse.Namespace) -> dict:
    """Steps to goal of each method's square4 groups (one a seed) in the Fig. 6 worlds;
    returns world -> method -> {"means": per seed, "censored": all seeds'}."""
    shape = load_shape(TASKS["square4"][0])
    print(f"\nsquare4 groups in the Fig. 6 worlds ({args.final_episodes} random starts, "
          f"seed 1, cap {args.eval_max_steps:,}; mean over seeds of mean steps to goal, "
          "censored episodes of all seeds in brackets)")
    print("| world | " + " | ".join(groups) + " | untrained |")
    print("|---|" + "---|" * (len(groups) + 1))
    tables = {(m, f): load_policy(f / rundir.POLICY) for runs in groups.values()
              for m, f in runs}
    found: dict[str, dict] = {}
    for world_name in OBSTACLE_WORLDS:
        task = make_task(load_world(world_name), shape)
        cells = []
        for method, runs in [*groups.items(), ("untrained", [("untrained", None)])]:
            means, censored = [], 0
            for run in runs:
                s = steps_to_goal(task, tables.get(run), args.final_episodes, 1,
                                  args.eval_max_steps)
                means.append(s.mean)
                censored += s.censored
            cells.append(f"{sum(means) / len(means):,.1f} ({censored})")
            found.setdefault(world_name, {})[method] = {"means": means, "censored": censored}
        print(f"| {world_name} | " + " | ".join(cells) + " |", flush=True)
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--seconds", type=positive_float, default=900.0,
                        help="PPO's training time")
    parser.add_argument("--ours-seconds", type=positive_float, default=300.0,
                        help="gradient ascent's and HQL's training time")
    parser.add_argument("--at", nargs="+", type=positive_float, default=[10, 30, 60, 300, 900])
    parser.add_argument("--instances", type=positive_int, default=256,
                        help="ppo-puffer: instances per environment (2 environments)")
    parser.add_argument("--copies", type=positive_int, default=8, help="ppo-sb3: instances")
    parser.add_argument("--horizon", type=positive_int, default=32,
                        help="ppo-puffer: steps per batch")
    parser.add_argument("--clock", choices=list(CLOCKS), default="wall",
                        help="every method's training time: wall time, or the process's "
                             "CPU time (fair on a shared machine)")
    parser.add_argument("--max-cycles", type=positive_int, default=200,
                        help="PPO's episode cap")
    parser.add_argument("--eval-episodes", type=positive_int, default=200)
    parser.add_argument("--eval-max-steps", type=positive_int, default=10_000)
    parser.add_argument("--final-episodes", type=positive_int, default=1000)
    parser.add_argument("--obstacles", action="store_true")
    parser.add_argument("--out", default="runs/deeprl")
    parser.add_argument("--plot", default=None, help="write the curves here (.png)")
    parser.add_argument("--no-train", action="store_true",
                        help="use the finished runs in --out only (a task, method or seed "
                             "without one is left out, and said); train nothing")
    parser.add_argument("--json", default=None, help="write the tables' figures here")
    parser.add_argument("--held", action="store_true",
                        help="gradient ascent and HQL also write the policy held at each "
                             "--at time (PPO always does), and the held-policy table measures "
                             "every run's (benchmarks.held)")
    parser.add_argument("--held-episodes", type=positive_int, default=10_000,
                        help="--held: random starts of a task without an exact value")
    args = parser.parse_args(argv)
    check_output(args.out, "folder")
    if args.json:
        check_output(args.json, "file", "--json", (".json",))
    if args.plot:
        check_output(args.plot, "figure", "--plot")
    print(describe(), flush=True)
    for method in [m for m in args.methods if missing(m) and not args.no_train]:
        print(f"{method}: skipped (not installed here: {', '.join(missing(method))}; make "
              "deeprl-venv, then run this with .venv/deeprl/bin/python)")
        args.methods.remove(method)
    histories: dict[tuple[str, str], list] = {}
    finals: dict[tuple[str, str], list[float]] = {}
    groups: dict[str, list[tuple[str, Path]]] = {}
    folders: dict[tuple[str, str], list[Path]] = {}
    for name in args.tasks:
        for method in args.methods:
            for seed in args.seeds:
                folder = Path(args.out) / f"{name}-{method}-seed{seed}"
                if args.no_train and not deeprl_peers.is_finished(folder):
                    print(f"{name} {method} seed {seed}: no finished run in {folder} "
                          "(--no-train: left out)", flush=True)
                    continue
                if method in PPO_METHODS:
                    summary = ensure_ppo(name, method, seed, args, folder)
                    history = rundir.read_history(folder)
                else:
                    summary, history = ensure_table_learner(name, method, seed, args, folder)
                if name == "square4":
                    groups.setdefault(method, []).append((method, folder))
                histories.setdefault((name, method), []).append(history)
                folders.setdefault((name, method), []).append(folder)
                finals.setdefault((name, method), []).append(summary["steps_to_goal_mean"])
                print(f"{name} {method} seed {seed}: {summary['wall_seconds']:.0f} s, "
                      f"best-so-far {history[-1]['best_steps_mean'] if history else math.nan:.4g}"
                      f", returned group {summary['steps_to_goal_mean']:.4g} steps",
                      flush=True)
    curves = report(histories, finals, args)
    held = held_table(folders, args) if args.held else {}
    worlds = obstacles(groups, args) if args.obstacles and "square4" in args.tasks else {}
    if args.json:
        found = {"machine": describe(), "settings": {k: v for k, v in vars(args).items()
                                                     if k not in ("json", "plot", "out")},
                 "ours_settings": {name: ours_settings(name) for name in args.tasks
                                   if "gpomdp" in args.methods},
                 "hql_settings": {name: table_settings(name, "hql") for name in args.tasks
                                  if "hql" in args.methods},
                 "curves": curves, "finals": {f"{t} {m}": v for (t, m), v in finals.items()},
                 "obstacles": worlds, "held": held}
        write_json_atomic(args.json, found)
        print(f"wrote {args.json}")
    if args.plot:
        plot_curves(histories, args.tasks, args.methods, max(args.seconds, args.ours_seconds),
                    {name: TASKS[name][1] for name in args.tasks}, args.plot,
                    f"training time ({'CPU ' if args.clock == 'cpu' else ''}s)")
        print(f"wrote {args.plot}")
    return 0


def held_table(folders: dict[tuple[str, str], list[Path]],
               args: argparse.Namespace) -> dict[str, dict]:
    """``--held``: every run's held policies measured (``benchmarks.held``); a run
    without them (a curriculum's, or one made without ``--held``) is left out, and said."""
    curves: dict[tuple[str, str], list[list[float]]] = {}
    labels: dict[str, str] = {}
    for name in args.tasks:
        shape, world = TASKS[name]
        measure = held.Measure(make_task(load_world(world), load_shape(shape)),
                               args.held_episodes, held.MAX_STEPS)
        labels[name] = measure.label
        for method in args.methods:
            for folder in folders.get((name, method), []):
                files = read_snapshots(folder)
                if not files:
                    print(f"{folder}: no held policies (--held: left out)")
                    continue
                curves.setdefault((name, method), []).append(
                    held.held_curve(files, list(args.at), measure))
    return held.report(curves, labels, args.tasks, args.methods, list(args.at), PPO_METHODS)


def report(histories: dict, finals: dict, args: argparse.Namespace) -> dict:
    """Print the best-so-far table (a task and method without runs: not measured);
    returns "task method" -> the mean curve at ``--at`` over its runs (None where no run
    had an evaluation yet)."""
    found: dict[str, list[float | None]] = {}
    times = list(args.at)
    budgets = ("each run its own budget, its seconds above" if args.no_train else
               f"gpomdp and hql trained {args.ours_seconds:g} s, PPO {args.seconds:g} s")
    print(f"\nbest-so-far steps to goal, mean over the seeds run, at training time on the "
          f"{args.clock} clock ({budgets}; later columns hold a run's last value)")
    print("| task | method | seeds | " + " | ".join(f"{t:g} s" for t in times)
          + " | returned group (final evaluation) |")
    print("|---|---|---|" + "---|" * (len(times) + 1))
    for name in args.tasks:
        curves = {}
        for method in args.methods:
            if not histories.get((name, method)):
                print(f"| {name} | {method} | none | " + " | ".join("-" for _ in times)
                      + " | not measured |")
                continue
            curve = curves[method] = mean_curve(histories[name, method], times)
            found[f"{name} {method}"] = [None if math.isnan(v) else v for v in curve]
            final = finals[name, method]
            print(f"| {name} | {method} | {len(final)} | " + " | ".join(
                "-" if math.isnan(v) else f"{v:,.2f}" for v in curve)
                + f" | {sum(final) / len(final):,.2f} |")
        for peer in (m for m in curves if m in PPO_METHODS):
            if "gpomdp" in curves:
                print(f"| {name} | gpomdp <= {peer} | | "
                      + " | ".join(wins(curves["gpomdp"], curves[peer])) + " | |")
    return found


if __name__ == "__main__":
    raise SystemExit(main())
