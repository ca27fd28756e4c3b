"""Kernel speed on a world set against one fixed world, in the same run.

square4, the continuing training run (``kernels.continuing_run``, no recording) and the
GPOMDP estimate (``kernels.gpomdp.gpomdp_counts``), with the uniform policy and with a
trained one (``docs/square4-policy.npz``: a goal every few steps, so a random start, the
only thing a set changes, every few steps), in the empty 7x7 world and on the robust
study's training set (500 random worlds of 5x5 to 9x9), and on a set of 500 copies of the
empty 7x7 world: the same dynamics as the one world, so that column isolates what a set
costs (the world draw, the larger canvas) even when every few steps are a new start.
Repeats alternate between the tasks; each figure is the best of ``--repeats``.

    python -m benchmarks worldsets [--steps 2000000] [--repeats 7]

The target (issue 14): the rate on a set within 1.5x of one fixed world's.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.machine import describe
from shapeform import kernels
from shapeform.kernels.gpomdp import gpomdp_counts
from shapeform.learn.gpomdp import chain_buffers
from shapeform.policy import UNIFORM_CUM, load_policy
from shapeform.studies.robust import TRAINING
from shapeform.task import N_ACTIONS, N_OBS, make_task, make_world_set_task
from shapeform.world import load_shape, load_world
from shapeform.worldset import load_world_set


def rollout(task, cum, uniform, steps):
    n = task.n_agents
    start = time.perf_counter()
    goals = kernels.continuing_run(task.kernel(), cum, uniform, steps, kernels.Training(0, 0, 0),
                                   np.array([1], dtype=np.uint64),
                                   np.zeros((0, n), dtype=np.int64), np.zeros(0, np.int8))
    return time.perf_counter() - start, goals


def estimate(task, cum, uniform, steps):
    n = task.n_agents
    counts = np.zeros((n, N_OBS * N_ACTIONS))
    start = time.perf_counter()
    goals = gpomdp_counts(task.kernel(), cum, steps, kernels.Training(0, 0, 0), 0.9, 400,
                          np.array([1], dtype=np.uint64), counts,
                          (np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS)), np.zeros(1)),
                          chain_buffers(task, 0.9, steps))
    return time.perf_counter() - start, goals


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=2_000_000)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--policy", default="docs/square4-policy.npz")
    args = p.parse_args(argv)
    print(describe())
    shape = load_shape("square4")
    fixed = make_task(load_world("7x7"), shape)
    worlds = load_world_set(TRAINING, shape)
    varied = make_world_set_task(worlds, shape, name=TRAINING)
    copies = make_world_set_task([load_world("7x7")] * 500, shape, name="500 x 7x7")
    trained = load_policy(args.policy).cumulative()
    print(f"set: {TRAINING} ({len(worlds)} worlds, canvas {varied.world.height} x "
          f"{varied.world.width}); {args.steps:,} group steps per run, best of "
          f"{args.repeats}")
    print(f"{'kernel':<15} {'policy':<8} {'7x7 steps/s':>12} {'copies':>12} {'ratio':>6} "
          f"{'set steps/s':>12} {'ratio':>6} {'goals 7x7':>9} {'copies':>9} {'set':>7}")
    worst = 0.0
    for name, kernel in (("continuing_run", rollout), ("gpomdp_counts", estimate)):
        for label, cum, uniform in (("uniform", UNIFORM_CUM, True),
                                    ("trained", trained, False)):
            tasks = {"fixed": fixed, "copies": copies, "set": varied}
            best = {}
            for key, task in tasks.items():
                kernel(task, cum, uniform, 1000)
                best[key] = (np.inf, 0)
            for _ in range(args.repeats):
                for key, task in tasks.items():
                    seconds, goals = kernel(task, cum, uniform, args.steps)
                    best[key] = min(best[key], (seconds, goals))
            rate = {k: args.steps / v[0] for k, v in best.items()}
            r_copies, r_set = rate["fixed"] / rate["copies"], rate["fixed"] / rate["set"]
            worst = max(worst, r_copies, r_set)
            print(f"{name:<15} {label:<8} {rate['fixed']:>12,.0f} {rate['copies']:>12,.0f} "
                  f"{r_copies:>6.3f} {rate['set']:>12,.0f} {r_set:>6.3f} "
                  f"{best['fixed'][1]:>9,} {best['copies'][1]:>9,} {best['set'][1]:>7,}")
    print(f"slowest set / fixed time ratio (ratio columns: time on the set over time on "
          f"7x7): {worst:.3f} (target <= 1.5): "
          f"{'met' if worst <= 1.5 else 'missed'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
