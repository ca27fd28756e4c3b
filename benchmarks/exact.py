"""Ground truth for small tasks: chain sizes, the uniform policy's exact steps to goal beside
a Monte-Carlo estimate, and the best memoryless policies (``shapeform exact``'s library).

    python -m benchmarks exact                 # the table of docs/exact.md
    python -m benchmarks exact --restarts 5    # quicker optimisation

Prints the machine, then per task: placements x joint actions, the exact uniform value
(and the time to build the chain and solve), a Monte-Carlo estimate (``--episodes``
starts), and the best memoryless policy found by ``--restarts`` L-BFGS-B restarts (seed 0)
with a shared table and with one table per agent: best, median and worst restart, wall
time, and the best policy's Monte-Carlo value. BLAS on one thread.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from benchmarks.machine import describe
from shapeform.evaluate import steps_to_goal
from shapeform.exact import MAX_SIZE, build_chain, chain_size, exact_steps, optimize
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

TASKS = [  # (shape, world, optimise per agent too)
    ("line2", "3x3", True),
    ("line2", "5x5", True),
    ("benchmarks/shapes/ltromino.txt", "4x4", False),
    ("square4", "3x3", False),
    ("square4", "7x7", False),
]


def row(shape: str, world: str, per_agent: bool, args: argparse.Namespace) -> None:
    task = make_task(load_world(world), load_shape(shape))
    size = chain_size(task)
    name = f"{task.shape.name} {world}"
    if size.size > MAX_SIZE:
        print(f"{name}: {size.states:,} x {size.joint_actions:,} = {size.size:,} "
              f"> {MAX_SIZE:,}: refused", flush=True)
        return
    began = time.perf_counter()
    chain = build_chain(task)
    built = time.perf_counter() - began
    value = exact_steps(task, chain=chain)
    solved = time.perf_counter() - began - built
    mc = steps_to_goal(task, None, args.episodes, seed=1)
    print(f"{name}: {size.states:,} x {size.joint_actions:,}; uniform exact {value:.4f} "
          f"(build {built:.2f} s, solve {solved:.2f} s); Monte Carlo {mc.mean:.4f} +- "
          f"{mc.sem:.4f} ({args.episodes:,} starts)", flush=True)
    for shared in (True, False) if per_agent else (True,):
        found = optimize(task, restarts=args.restarts, seed=0, shared=shared, chain=chain)
        v = np.sort(found.values)
        mc = steps_to_goal(task, found.policy, args.episodes, seed=2)
        print(f"  best memoryless, {'shared table' if shared else 'one table per agent'}: "
              f"{found.value:.4f} (restarts: median {np.median(v):.4f}, worst {v[-1]:.4f}; "
              f"{found.seconds:.1f} s for {args.restarts}); Monte Carlo {mc.mean:.4f} +- "
              f"{mc.sem:.4f}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--restarts", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=20_000)
    parser.add_argument("--tasks", type=int, default=len(TASKS),
                        help="the first this many tasks only")
    args = parser.parse_args(argv)
    print(describe(), flush=True)
    with threadpool_limits(limits=1):
        for shape, world, per_agent in TASKS[: args.tasks]:
            row(shape, world, per_agent, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
