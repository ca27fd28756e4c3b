"""The default chains: what cutting an estimate into chains costs on one core, and what
it gains on two workers.

    python -m benchmarks chains [--repeat 5]

For line2 in 5x5, square4 in 7x7 and the 16-agent square in 6x6, at a softmax policy
theta ~ N(0, 1) (one shared table) and with a direction (as in a line search), one GPOMDP
estimate of T = 100,000 and T = 2,000,000 steps three ways:

- one chain (``ONE_CHAIN``, the estimate before the default changed), here;
- the default plan (up to 32 chains of at least 50,000 steps), here;
- the default plan on two worker processes (pool started and warmed up first).

It prints the best of ``--repeat`` timings of each, the default plan's chain count, and the
ratios default/one chain (the cost of the cut on one core) and two workers/default (the
gain), and checks that serial and processes gave the same gradient bit for bit.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.machine import describe
from benchmarks.parallel import warm
from shapeform.learn.config import TrainConfig
from shapeform.learn.gpomdp import GpomdpEstimator, chain_plan
from shapeform.parallel import ProcessExecutor
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world

TASKS = (("line2", "5x5"), ("square4", "7x7"), ("benchmarks/shapes/square16.txt", "6x6"))


def best_time(estimator: GpomdpEstimator, theta: np.ndarray, steps: int,
              repeat: int) -> tuple[float, np.ndarray]:
    times, grad = [], None
    for r in range(repeat):
        start = time.perf_counter()
        grad = estimator.estimate(theta, steps, (r,), direction=theta).grad
        times.append(time.perf_counter() - start)
    return min(times), grad


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--steps", type=int, nargs="+", default=[100_000, 2_000_000],
                        help="estimate lengths T to time")
    args = parser.parse_args(argv)
    print(describe(), flush=True)
    g = TrainConfig().gpomdp
    print(f"default: chains {g.chains}, chain_min {g.chain_min}")
    rng = np.random.default_rng(0)
    with ProcessExecutor(2) as pool:
        for shape, world in TASKS:
            task = make_task(load_world(world), load_shape(shape))
            theta = rng.normal(size=(1, N_OBS, N_ACTIONS))
            one = GpomdpEstimator(task, 0.9, 0, shared=True, chains=1)
            cut = GpomdpEstimator(task, 0.9, 0, shared=True, chains=g.chains,
                                  chain_min=g.chain_min)
            two = GpomdpEstimator(task, 0.9, 0, shared=True, chains=g.chains,
                                  chain_min=g.chain_min, executor=pool, parallel_min=0)
            warm(pool, two, theta)
            for warmed in (one, cut):
                warmed.estimate(theta, min(200_000, max(args.steps)), (99,))
            for steps in args.steps:
                t_one, _ = best_time(one, theta, steps, args.repeat)
                t_cut, g_cut = best_time(cut, theta, steps, args.repeat)
                t_two, g_two = best_time(two, theta, steps, args.repeat)
                n = len(chain_plan((0,), steps, g.chains, g.chain_min))
                same = np.array_equal(g_cut, g_two)
                print(f"{shape.split('/')[-1]:<14} {world}  T {steps:>9,}  {n:>2} chains  "
                      f"one chain {1000 * t_one:7.1f} ms  default {1000 * t_cut:7.1f} ms  "
                      f"2 workers {1000 * t_two:7.1f} ms  default/one {t_cut / t_one:.2f}  "
                      f"2 workers/default {t_two / t_cut:.2f}  same gradient: {same}",
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
