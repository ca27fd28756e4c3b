"""What the learner's floor costs a policy: its steps to goal with every row lifted to within
R of the row's largest parameter (issue 25).

    python -m benchmarks floor POLICY.npz [POLICY.npz ...] [--ranges 4 5 6 8 10 12 0] \\
        [--episodes 10000] [--seed 2]

Our gradient ascent keeps every row of its tables within ``theta_range`` (5 by default,
``polish_range`` 8 once polished) of the row's largest entry (``learn.conjpomdp.point``):
a floor under every action's probability. A PPO network has no such floor. For each
policy and each range ``R`` (0: the policy as it is) this prints the mean steps to goal of
the policy with that floor laid under it, on ``--episodes`` uniformly random starts
(``shapeform.evaluate.steps_to_goal``, seed ``--seed``, its default cap): how good a table
of that shape can be at each range. The committed output is
``docs/deeprl/square4-floor-cost.txt`` (``docs/benchmarks.md``, "Deep-RL peers").
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from benchmarks.machine import describe
from shapeform.cli.common import positive_int
from shapeform.evaluate import steps_to_goal
from shapeform.learn.conjpomdp import point
from shapeform.policy import Policy, load_policy, policy_task

RANGES = (4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 0.0)


def floored(policy: Policy, limit: float) -> Policy:
    """``policy`` with every row lifted to within ``limit`` of its largest entry, as the
    learner's floor lifts it (0: unchanged)."""
    theta = point(policy.theta, 0.0, np.zeros_like(policy.theta), limit)
    return dataclasses.replace(policy, theta=theta)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks floor", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policies", nargs="+", metavar="POLICY.npz")
    parser.add_argument("--ranges", nargs="+", type=float, default=list(RANGES),
                        help="floor ranges R (0: the policy as it is)")
    parser.add_argument("--episodes", type=positive_int, default=10_000)
    parser.add_argument("--seed", type=int, default=2)
    args = parser.parse_args(argv)
    if not all(math.isfinite(r) and r >= 0 for r in args.ranges):
        parser.error("--ranges: every range must be a finite number, at least 0")
    print(describe())
    for path in args.policies:
        policy = load_policy(path)
        task = policy_task(policy, source=path)
        widest = float(np.max(policy.theta.max(axis=-1) - policy.theta.min(axis=-1)))
        print(f"{path} (widest row {widest:.2f}), {args.episodes} starts, seed {args.seed}:")
        for limit in args.ranges:
            result = steps_to_goal(task, floored(policy, limit), args.episodes, args.seed)
            label = f"range {limit:g}" if limit else "as it is"
            print(f"  {label:>10}: {result.mean:.3f} +- {result.sem:.3f} "
                  f"({result.censored} censored)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
