"""Cost of one all-agents GPOMDP estimate per agent-step: ring8 (8 agents, up to 6,561
observation rows each) against line2 (2 agents, 49 rows), and against the bare simulator.

    python -m benchmarks gpomdp [--steps 2000000] [--repeat 3]

The estimate's work per step is O(n) whatever the size of the table (one count per agent
and visit, ``shapeform.kernels.gpomdp``), so its cost per agent-step should be about the
simulator's; the issue asks for ring8 within a factor 2 of line2. Each figure is the best
of ``--repeat`` timings (the machine may be shared), at the untrained policy and at a random
non-uniform one (theta ~ N(0, 1)).

With ``--policy RUN/policy.npz`` it also measures what common random numbers do for the
line search: along the gradient direction ``d`` at that policy, ``p(s) = GRAD(theta + s d)
. d`` at two nearby steps, ``--pairs`` times, with one simulator seed for both points (CRN)
or two; it prints the standard deviation of ``p(s2) - p(s1)`` and how often the two signs
disagree, each way.
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial

import numpy as np

from benchmarks.machine import describe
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
    kernels.continuing_run(task.kernel(), cum, False, steps, kernels.Training(0, 0, 0),
                           stream_state(1, 2), np.zeros((0, n), dtype=np.int64),
                           np.zeros(0, dtype=np.int8))


def crn_effect(path: str, beta: float, steps: int, pairs: int) -> None:
    from shapeform.policy import load_policy
    from shapeform.world import SHAPES

    policy = load_policy(path)
    shape = policy.shape_name if policy.shape_name in SHAPES else policy.shape_ascii
    task = make_task(load_world(policy.world_name), load_shape(shape), policy.symmetric)
    est = GpomdpEstimator(task, beta, seed=7)
    theta = policy.theta
    d = est.estimate(theta, 20 * steps, (99,)).grad
    scale = float(np.abs(d).max())
    s1, s2 = 0.05 / scale, 0.10 / scale  # largest parameter change 0.05 and 0.1
    print(f"CRN: {task.shape.name} policy {path}, T = {steps:,}, {pairs} pairs, steps of "
          f"largest parameter change 0.05 and 0.10 along the gradient")
    for crn in (True, False):
        diffs, flips = [], 0
        for r in range(pairs):
            a = est.estimate(theta + s1 * d, steps, (r, 0), d).p
            b = est.estimate(theta + s2 * d, steps, (r, 0 if crn else 1), d).p
            diffs.append(b - a)
            flips += (a > 0) != (b > 0)
        print(f"  {'common seeds ' if crn else 'independent  '}: sd of p(s2) - p(s1) = "
              f"{np.std(diffs, ddof=1):.3g} (mean {np.mean(diffs):.3g}); signs disagree "
              f"in {flips}/{pairs}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--beta", type=float, default=0.9)
    parser.add_argument("--policy", help="a trained policy file for the CRN measurement")
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--crn-steps", type=int, default=100_000, help="T of each estimate")
    args = parser.parse_args(argv)
    print(describe())
    if args.policy:
        crn_effect(args.policy, args.beta, args.crn_steps, args.pairs)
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
