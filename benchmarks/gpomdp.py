"""Cost of one all-agents GPOMDP estimate per agent-step: ring8 (8 agents, up to 6,561
observation rows each) against line2 (2 agents, 49 rows), and against the bare simulator.

    python benchmarks/gpomdp.py [--steps 2000000] [--repeat 3]

The estimate's work per step is O(n) whatever the size of the table (one count per agent
and visit, ``shapeform.kernels.gpomdp``), so its cost per agent-step should be about the
simulator's; the issue asks for ring8 within a factor 2 of line2. Each figure is the best
of ``--repeat`` timings (the machine may be shared), at the untrained policy and at a random
non-uniform one (theta ~ N(0, 1)).
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe

from shapeform import kernels
from shapeform.learn.gpomdp import GpomdpEstimator
from shapeform.policy import cumulative, softmax
from shapeform.seeding import stream_state
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def _estimate(est: GpomdpEstimator, theta: np.ndarray, steps: int, out: list) -> None:
    out.append(est.estimate(theta, steps, (1,)))


def _simulate(task, cum: np.ndarray, steps: int) -> None:
    """The bare continuing run, no recording: the simulator's own cost."""
    n = task.n_agents
    kernels.continuing_run(
        task.grid0, task.free_idx.copy(), task.nbr, task.moves, task.goal_offsets,
        task.goal_info, task.padded_width, task.world.width, task.world.height, cum, False, n,
        steps, stream_state(1, 2), False, np.zeros((1, n), dtype=np.int32),
        np.zeros(1, dtype=np.int8))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--beta", type=float, default=0.9)
    args = parser.parse_args(argv)
    print(describe())
    print(f"T = {args.steps:,} steps per estimate, beta = {args.beta}, best of {args.repeat}")
    per_step = {}
    for shape, world in (("line2", "5x5"), ("ring8", "5x5")):
        task = make_task(load_world(world), load_shape(shape))
        n = task.n_agents
        for name, theta in (("untrained", np.ones((n, N_OBS, N_ACTIONS))),
                            ("random theta", np.random.default_rng(0).normal(
                                size=(n, N_OBS, N_ACTIONS)))):
            est = GpomdpEstimator(task, args.beta, seed=1)
            est.estimate(theta, 1000, (0,))  # compile / load the cache
            result = []
            seconds = best_of(args.repeat, partial(_estimate, est, theta, args.steps, result))
            simulate = partial(_simulate, task, cumulative(softmax(theta)), args.steps)
            simulate()
            sim = best_of(args.repeat, simulate)
            ns = seconds / (args.steps * n) * 1e9
            per_step[(shape, name)] = ns
            print(f"{shape:6s} {name:13s}: estimate {ns:6.1f} ns per agent-step "
                  f"({seconds:.2f} s, {result[-1].goals:,} goals); bare simulator "
                  f"{sim / (args.steps * n) * 1e9:6.1f} ns per agent-step")
    for name in ("untrained", "random theta"):
        ratio = per_step[("ring8", name)] / per_step[("line2", name)]
        print(f"ring8 / line2 cost per agent-step, {name}: {ratio:.2f} (must be within 2)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
