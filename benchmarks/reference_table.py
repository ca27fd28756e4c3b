"""The uniform random policy against SEMANTICS.md's reference table of steps to goal.

Each of the five named cases is evaluated with as many episodes as the reference used
(20,000 for line2, 2,000 for the 4-agent shapes, 400 for the others) and compared within
three combined standard errors. Exit status 1 if any case is outside.

    python -m benchmarks reference_table [--seed 2026] [--scale 1.0]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from benchmarks.machine import describe
from shapeform.evaluate import steps_to_goal
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

REFERENCE = [  # shape, world, episodes, mean, standard error, paper (SEMANTICS.md)
    ("line2", "5x5", 20_000, 27.4, 0.2, 27),
    ("square4", "7x7", 2_000, 7_654, 164, 9_290),
    ("line4", "7x7", 2_000, 9_272, 202, 9_361),
    ("plus5", "7x7", 400, 77_408, 3_672, 75_896),
    ("ring8", "5x5", 400, 133_081, 6_376, 129_504),
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--scale", type=float, default=1.0, help="multiply episode counts")
    args = parser.parse_args(argv)
    print(describe())
    print(f"{'shape':<9}{'world':<6}{'episodes':>9}{'ours':>20}{'reference':>20}"
          f"{'z':>7}{'paper':>9}{'seconds':>9}")
    failures = 0
    for shape, world, episodes, mean, sem, paper in REFERENCE:
        task = make_task(load_world(world), load_shape(shape))
        k = max(2, int(episodes * args.scale))
        start = time.perf_counter()
        stats = steps_to_goal(task, None, k, args.seed)
        z = (stats.mean - mean) / np.hypot(sem, stats.sem)
        failures += abs(z) > 3
        print(f"{shape:<9}{world:<6}{k:>9}{stats.mean:>12,.1f} +-{stats.sem:>6,.1f}"
              f"{mean:>12,} +-{sem:>6,}{z:>7.2f}{paper:>9,}"
              f"{time.perf_counter() - start:>9.1f}")
    print("all within 3 combined standard errors" if not failures
          else f"{failures} case(s) outside 3 combined standard errors")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
