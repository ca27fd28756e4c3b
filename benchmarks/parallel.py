"""Parallel that pays: one GPOMDP estimate, and whole training runs, on 1 and 2 workers.

    python -m benchmarks parallel [--steps 1000000 4000000 16000000] [--repeat 3]
                                  [--runs defaults fixed4m] [--skip-runs]

1. Estimates: ring8 in 5x5 at a random softmax policy theta ~ N(0, 1) (one shared table),
   with a direction (as in a line search), in the default chains (up to 32 of at least
   50,000 steps). For each ``--steps`` T: the estimate here ("1 worker") and on a pool of
   two worker processes ("2 workers", started and warmed up before timing), in turn A B A
   B ... ``--repeat`` times; the median and best of each, the speed-up (1 worker / 2
   workers, of the medians) and a check that both gave the same gradient bit for bit.
   Then the ceiling: the same estimate run whole on each of the two workers at once
   against one worker alone (what two independent processes get on this machine).
2. Runs (``--runs``; ``--skip-runs``: none): whole ``shapeform train`` runs of ring8 in 5x5,
   ``--backend serial`` against ``--backend processes --workers 2`` (start-up included),
   wall seconds and the ratio: ``defaults`` (250 iterations, adaptive T: the estimates are
   mostly too short for the workers, which must then cost nothing) and ``fixed4m``
   (``--estimate-steps 4000000``, 6 iterations). Both give the same policy (checked).

The load average is printed before and after: other work on the machine takes cores from
the two workers first.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.machine import describe
from shapeform.learn.config import TrainConfig
from shapeform.learn.gpomdp import GpomdpEstimator, chain_plan, run_chains
from shapeform.learn.run import train
from shapeform.parallel import ProcessExecutor
from shapeform.policy import cumulative, softmax
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world

RUNS = {
    "defaults": {"iterations": 250},
    "fixed4m": {"iterations": 6, "estimate_steps": 4_000_000},
}
"""The training runs timed (ring8 in 5x5, seed 0; these settings over the defaults)."""


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def warm(pool: ProcessExecutor, estimator: GpomdpEstimator, theta: np.ndarray) -> None:
    """Start the pool's workers and load their kernels (``ready`` in the background)."""
    while not pool.ready():
        time.sleep(0.02)
    estimator.estimate(theta, 200_000, (99,), direction=theta)


def estimates(steps_list: list[int], repeat: int) -> None:
    task = make_task(load_world("5x5"), load_shape("ring8"))
    theta = np.random.default_rng(0).normal(size=(1, N_OBS, N_ACTIONS))
    g = TrainConfig().gpomdp
    kw = {"shared": True, "chains": g.chains, "chain_min": g.chain_min}
    one = GpomdpEstimator(task, 0.9, 0, **kw)
    one.estimate(theta, 200_000, (99,), direction=theta)  # load the kernels here
    with ProcessExecutor(2) as pool:
        two = GpomdpEstimator(task, 0.9, 0, executor=pool, parallel_min=0, **kw)
        warm(pool, two, theta)
        print(f"ring8 5x5, one estimate with a direction, default chains ({g.chains} of at "
              f"least {g.chain_min:,} steps); {repeat} runs each, in turn:")
        for steps in steps_list:
            t1, t2, same = [], [], True
            for r in range(repeat):
                a = one.estimate(theta, steps, (r,), direction=theta)
                b = two.estimate(theta, steps, (r,), direction=theta)
                t1.append(a.seconds)
                t2.append(b.seconds)
                same = same and np.array_equal(a.grad, b.grad) and a.p == b.p
            m1, m2 = statistics.median(t1), statistics.median(t2)
            n = len(chain_plan((0,), steps, g.chains, g.chain_min))
            print(f"  T {steps:>10,} ({n} chains)  1 worker {m1:7.3f} s (best {min(t1):.3f})"
                  f"  2 workers {m2:7.3f} s (best {min(t2):.3f})  speed-up {m1 / m2:.2f}x"
                  f"  same gradient: {same}", flush=True)
        ceiling(pool, two, theta, max(steps_list), repeat)


def ceiling(pool: ProcessExecutor, estimator: GpomdpEstimator, theta: np.ndarray,
            steps: int, repeat: int) -> None:
    """Two independent processes against one: the whole estimate's chains on each worker
    at once, against on one worker alone (wall seconds of the map)."""
    cum = cumulative(softmax(theta))
    plan = chain_plan((5,), steps, estimator.chains, estimator.chain_min)
    empty = (np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS)))
    piece = estimator.pieces(cum, *empty, plan, 1)[0]
    alone, both = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        pool.map(run_chains, [piece])
        alone.append(time.perf_counter() - start)
        start = time.perf_counter()
        pool.map(run_chains, [piece, piece])
        both.append(time.perf_counter() - start)
    ratio = 2 * statistics.median(alone) / statistics.median(both)
    print(f"  ceiling: two independent {steps:,}-step estimates at once on the two workers "
          f"{statistics.median(both):.3f} s against one alone {statistics.median(alone):.3f}"
          f" s: {ratio:.2f}x the throughput of one process", flush=True)


def runs(names: list[str]) -> None:
    print("ring8 5x5, whole training runs (shapeform train; start-up included):")
    with tempfile.TemporaryDirectory(prefix="bench-parallel-") as tmp:
        for name in names:
            times, thetas = {}, {}
            for backend, workers in (("serial", 0), ("processes", 2)):
                config = TrainConfig.from_flat({"shape": "ring8", "world": "5x5", "seed": 0,
                                                **RUNS[name], "backend": backend,
                                                "workers": workers})
                out = Path(tmp) / f"{name}-{backend}"
                start = time.perf_counter()
                train(config, out)
                times[backend] = time.perf_counter() - start
                thetas[backend] = np.load(out / "policy.npz")["theta"]
            same = np.array_equal(thetas["serial"], thetas["processes"])
            settings = " ".join(f"--{k.replace('_', '-')} {v}" for k, v in RUNS[name].items())
            print(f"  {name:<9} ({settings}): 1 worker {times['serial']:6.1f} s  2 workers "
                  f"{times['processes']:6.1f} s  speed-up "
                  f"{times['serial'] / times['processes']:.2f}x  same policy: {same}",
                  flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, nargs="+",
                        default=[1_000_000, 4_000_000, 16_000_000])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--runs", nargs="+", choices=sorted(RUNS), default=list(RUNS))
    parser.add_argument("--skip-runs", action="store_true")
    args = parser.parse_args(argv)
    print(describe(), flush=True)
    print(f"start: {load()}", flush=True)
    estimates(args.steps, args.repeat)
    if not args.skip_runs:
        runs(args.runs)
    print(f"end: {load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
