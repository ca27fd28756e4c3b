"""Rollout throughput under perturbations: on at P = 0.1 against off, in one run.

The continuing training run (``kernels.continuing_run``, a random softmax table, no
recording) on square4 in 7x7 and ring8 in 5x5, in agent-steps per second: all off, then
each kind of perturbation at 0.1 (slips; sensor misses and ghosts; activation 0.9; stalls
0.1 for 3 steps) and all of them at once (walls misread at 0.1 too). The cases are timed
in turn, ``--repeat`` rounds, each case's best round counted (on a shared machine the
least disturbed; the ratio of the medians is printed too), so every ratio compares runs
made at the same time; each run is timed
in this process's CPU time (``time.process_time``), which the machine's other work does
not inflate. The target (issue
23): on within 1.3x of off, i.e. ``off / on <= 1.3``.

``--baseline-src DIR`` also times the unperturbed run of another checkout's kernels (its
``src`` folder, e.g. the main branch before perturbations existed) against this one's,
each in fresh processes, in turn, and prints the ratio of every pair (the target: off
within 3 % of the kernels before).

    python -m benchmarks perturbations [--steps 1000000] [--repeat 5]
        [--baseline-src ../main/src --processes 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.machine import describe
from benchmarks.rollout import kernel_rate
from shapeform.perturbations import Perturbations
from shapeform.policy import cumulative, softmax
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

P = 0.1
CASES = {
    "off": Perturbations(),
    "slip": Perturbations(slip=P),
    "sensor": Perturbations(sensor_miss=P, sensor_ghost=P),
    "activation": Perturbations(activation=1 - P),
    "stall": Perturbations(stall=P, stall_steps=3),
    "all": Perturbations(slip=P, sensor_miss=P, sensor_ghost=P, wall_miss=P,
                         activation=1 - P, stall=P, stall_steps=3),
}
TASKS = (("square4", "7x7"), ("ring8", "5x5"))
OFF_RATE = """
import sys, time
import numpy as np
from shapeform import kernels
from shapeform.policy import cumulative, softmax
from shapeform.task import make_task
from shapeform.world import load_shape, load_world
steps = int(sys.argv[1])
task = make_task(load_world("7x7"), load_shape("square4"))
cum = cumulative(softmax(np.random.default_rng(0).normal(0, 1, size=(4, 3**8, 5))))
none = (np.zeros((0, 4), dtype=np.int64), np.zeros(0, dtype=np.int8))
best = 0.0
for n in [1000] + [steps] * 3:
    state = np.array([1], dtype=np.uint64)
    start = time.process_time()
    kernels.continuing_run(task.kernel(), cum, False, n, kernels.Training(0, 0, 0), state, *none)
    best = max(best, n * 4 / (time.process_time() - start)) if n == steps else best
print(best)
"""
"""The unperturbed rollout of square4 in 7x7 (best of 3, CPU time), written against the
kernels' API that both checkouts share, run with each one's ``src`` first on the path."""


def compare_cases(steps: int, repeat: int) -> None:
    rng = np.random.default_rng(0)
    print(f"{'case':<16}" + "".join(f"{name:>12}" for name in CASES)
          + "   (M agent-steps/s, best round; off/on of the best and of the medians)")
    for shape, world in TASKS:
        base = make_task(load_world(world), load_shape(shape))
        cum = cumulative(softmax(rng.normal(0, 1, size=(base.n_agents, 3**8, 5))))
        tasks = {name: base.perturbed(p) for name, p in CASES.items()}
        rates: dict[str, list[float]] = {name: [] for name in CASES}
        for _ in range(repeat):
            for name, task in tasks.items():
                rates[name].append(kernel_rate(task, cum, False, steps, repeats=1,
                                               clock=time.process_time))
        best = {name: max(r) for name, r in rates.items()}
        middle = {name: statistics.median(r) for name, r in rates.items()}
        label = f"{shape} {world}"
        print(f"{label:<16}" + "".join(f"{best[n] / 1e6:>10.1f} M" for n in CASES))
        print(f"{'  off / on best':<16}"
              + "".join(f"{best['off'] / best[n]:>12.2f}" for n in CASES))
        print(f"{'  off / on med.':<16}"
              + "".join(f"{middle['off'] / middle[n]:>12.2f}" for n in CASES)
              + f"   (load average {os.getloadavg()[0]:.2f})")


def baseline_rate(src: Path, steps: int) -> float:
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, "-c", OFF_RATE, str(steps)], env=env, check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def compare_baseline(baseline: Path, steps: int, processes: int) -> None:
    here = Path(__file__).resolve().parents[1] / "src"
    print(f"off: square4 7x7, this checkout ({here}) against {baseline}, "
          f"{processes} process pairs in turn (M agent-steps/s, best of 3 each)")
    ratios = []
    for k in range(processes):
        theirs = baseline_rate(baseline, steps)
        ours = baseline_rate(here, steps)
        ratios.append(ours / theirs)
        print(f"  pair {k + 1}: before {theirs / 1e6:.2f} M, now {ours / 1e6:.2f} M, "
              f"now / before {ours / theirs:.3f}")
    print(f"  median now / before: {statistics.median(ratios):.3f} "
          f"(min {min(ratios):.3f}, max {max(ratios):.3f})")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000, help="group steps per run")
    parser.add_argument("--repeat", type=int, default=5,
                        help="rounds of all the cases (0: none, only --baseline-src)")
    parser.add_argument("--baseline-src", type=Path, default=None,
                        help="another checkout's src folder to time the unperturbed run of")
    parser.add_argument("--processes", type=int, default=5,
                        help="process pairs for --baseline-src")
    args = parser.parse_args(argv)
    print(describe())
    if args.repeat > 0:
        compare_cases(args.steps, args.repeat)
    if args.baseline_src is not None:
        compare_baseline(args.baseline_src.resolve(), args.steps, args.processes)


if __name__ == "__main__":
    main()
