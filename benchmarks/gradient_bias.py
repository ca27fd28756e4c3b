"""Whether GPOMDP's direction raises the goal rate: the training steps per goal along the
estimated gradient, for each discount beta.

    python -m benchmarks gradient_bias POLICY --world 28x28 [--shape S] [--steps 2000000]
        [--betas 0.9 0.99 0.999] [--along 0.05 0.1 0.2 0.4] [--seed 0]

``grad_beta eta`` is a biased estimate of the goal rate's gradient: with beta 0.9 an action
gets the credit of rewards about 1 / (1 - beta) = 10 steps ahead, so when a group needs
thousands of steps per goal the estimate sees only the last moves before each goal. This
measures the bias where it matters to the ascent. At the policy's shared table ``theta``
(its first table with ``--shape``: a shared table runs any group) it makes one estimate of
``--steps`` steps per beta (one chain set, the same for every beta), and then, for each
step ``s`` of ``--along``, the training steps per goal at ``theta + s d``, ``d`` that
estimate scaled to a largest entry of 1 (``s`` is the largest change of any parameter, as
the line search's ``step_unit`` ``largest``), within the learner's default theta_range.
Every point's run uses the same random streams as the start's (common random numbers), so
differences are the policy's. A direction that raises the goal rate lowers the steps per
goal along it.
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks.machine import describe
from benchmarks.training_goals import add_policy_arguments, policy_and_task
from shapeform.learn.config import GpomdpConfig
from shapeform.learn.conjpomdp import point
from shapeform.learn.gpomdp import GpomdpEstimator

RATE_KEY = (0, 0, 1)
"""The random streams of every goal-rate run (the start's and each point's)."""
GRAD_KEY = (0, 0, 0)
"""The random streams of each beta's gradient estimate."""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_policy_arguments(p, "a policy file with a shared softmax table")
    p.add_argument("--steps", type=int, default=2_000_000, help="steps of every run")
    p.add_argument("--betas", nargs="+", type=float, default=[0.9, 0.99, 0.999])
    p.add_argument("--along", nargs="+", type=float, default=[0.05, 0.1, 0.2, 0.4])
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    print(describe(), flush=True)
    policy, task = policy_and_task(args)
    theta = policy.theta[:1].copy()
    defaults = GpomdpConfig()
    limit = defaults.theta_range

    def estimator(beta: float) -> GpomdpEstimator:
        return GpomdpEstimator(task, beta, args.seed, shared=True, chains=defaults.chains,
                               chain_min=defaults.chain_min)

    rate = estimator(defaults.beta)
    start = rate.estimate(theta, args.steps, RATE_KEY)
    print(f"{args.policy}, {task.n_agents} agents, in {args.world}: {args.steps:,} steps per "
          f"run; at the table: {start.goals:,} goals, steps per goal "
          f"{start.steps_per_goal:,.1f}", flush=True)
    print("training steps per goal at theta + s d, d the estimate of beta (largest entry 1):")
    print(f"{'beta':>7} {'horizon':>8} " + " ".join(f"{f's = {s:g}':>10}" for s in args.along))
    for beta in args.betas:
        grad = estimator(beta).estimate(theta, args.steps, GRAD_KEY).grad
        scale = float(np.abs(grad).max())
        if scale == 0.0:
            print(f"{beta:>7g} {1 / (1 - beta):>8,.0f}  (no goal: the estimate is zero)")
            continue
        d = grad / scale
        cells = []
        for s in args.along:
            est = rate.estimate(point(theta, s, d, limit), args.steps, RATE_KEY)
            cells.append(f"{est.steps_per_goal:>10,.1f}")
        print(f"{beta:>7g} {1 / (1 - beta):>8,.0f} " + " ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
