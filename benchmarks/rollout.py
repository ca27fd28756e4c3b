"""Simulator throughput: agent-steps per second on one core.

The continuing training run (``kernels.continuing_run``, no recording) for the uniform
policy and for a random softmax table, on ring8 in 5x5 and square4 in 7x7, and the same
loop in plain Python (``reference.continuing_run``) in the same run, so the ratio is
measured on the same machine at the same time.

    python -m benchmarks rollout [--steps 1500000] [--python-steps 20000]

The kernel figure is the best of 7 runs: on a shared machine the least disturbed one.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.machine import describe
from shapeform import kernels, reference
from shapeform.policy import UNIFORM_CUM, cumulative, softmax
from shapeform.task import make_task
from shapeform.world import load_shape, load_world


def kernel_rate(task, cum, uniform, steps, repeats=7, clock=time.perf_counter):
    """Best of ``repeats`` timed runs (after a warm-up that compiles) under the task's
    perturbations (``Task.perturbations``; off for a plain task): agent-steps/s, timed
    by ``clock`` (wall time; ``time.process_time``: this process's CPU time, which a busy
    machine's other work does not count into)."""
    empty_cells = np.zeros((0, task.n_agents), dtype=np.int64)
    empty_rewards = np.zeros(0, dtype=np.int8)

    def once(n):
        state = np.array([1], dtype=np.uint64)
        start = clock()
        kernels.continuing_run(task.kernel(), cum, uniform, n,
                               kernels.Training(0, 0, 0, 0, task.perturbations.kernel()), state,
                               empty_cells, empty_rewards)
        return clock() - start

    once(1000)
    best = min(once(steps) for _ in range(repeats))
    return steps * task.n_agents / best


def python_rate(task, cum, uniform, steps):
    start = time.perf_counter()
    reference.continuing_run(task, cum, uniform, steps, 1)
    return steps * task.n_agents / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_500_000, help="group steps per run")
    parser.add_argument("--python-steps", type=int, default=20_000,
                        help="group steps for the plain-Python loop")
    args = parser.parse_args(argv)
    print(describe())
    print(f"{'case':<16}{'policy':<10}{'kernel agent-steps/s':>22}"
          f"{'python agent-steps/s':>22}{'ratio':>8}")
    rng = np.random.default_rng(0)
    for shape, world in (("ring8", "5x5"), ("square4", "7x7")):
        task = make_task(load_world(world), load_shape(shape))
        table = cumulative(softmax(rng.normal(0, 1, size=(task.n_agents, 3**8, 5))))
        for label, cum, uniform in (("uniform", UNIFORM_CUM, True), ("softmax", table, False)):
            fast = kernel_rate(task, cum, uniform, args.steps)
            slow = python_rate(task, cum, uniform, args.python_steps)
            print(f"{shape + ' ' + world:<16}{label:<10}{fast / 1e6:>20.1f} M"
                  f"{slow / 1e6:>20.3f} M{fast / slow:>8.0f}")


if __name__ == "__main__":
    main()
