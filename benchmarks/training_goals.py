"""How often a policy's training run is rewarded, under each training option: the
frequency of goals that decides whether a GPOMDP estimate sees any reward at all.

    python -m benchmarks training_goals POLICY --world 6x6 [--shape S] [--steps 2000000]
        [--near 0 1 2 4] [--slack 0 1 2 3 4] [--uniform]

The continuing training run (``kernels.continuing_run``, the run an estimate simulates)
of ``--steps`` group steps with the policy's table (or, with ``--uniform``, the uniform
random policy) in ``--world``, for every combination of ``--near`` (near-goal starts:
that many agents displaced from a goal placement; 0: uniformly random starts, the paper's)
and ``--slack`` (intermediate goals: all but that many agents on a placement; 0: the exact
shape). It prints the goals seen and the steps per goal (at ``--near 0 --slack 0`` this
is the mean steps to the goal from random starts, as an evaluation measures it; with no
goal, ">= steps").
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.machine import describe
from shapeform import kernels
from shapeform.policy import UNIFORM_CUM, Policy, cumulative, load_policy, softmax
from shapeform.seeding import stream_state
from shapeform.task import Task, make_task
from shapeform.world import load_shape, load_world, parse_shape


def add_policy_arguments(p: argparse.ArgumentParser, policy_help: str) -> None:
    """The policy file, ``--world`` and ``--shape`` (another shape for its shared table)."""
    p.add_argument("policy", help=policy_help)
    p.add_argument("--world", required=True)
    p.add_argument("--shape", default="", help="another shape (default: the policy's own; a "
                   "shared table runs any group)")


def policy_and_task(args: argparse.Namespace) -> tuple[Policy, Task]:
    """The policy of ``args.policy`` and its task in ``args.world``, with ``args.shape``
    (the policy's own shape if empty)."""
    policy = load_policy(args.policy)
    shape = load_shape(args.shape) if args.shape else parse_shape(policy.shape_ascii,
                                                                    args.policy)
    return policy, make_task(load_world(args.world), shape)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_policy_arguments(p, "a policy file: its shape, and its table unless --uniform")
    p.add_argument("--steps", type=int, default=2_000_000)
    p.add_argument("--near", nargs="+", type=int, default=[0])
    p.add_argument("--slack", nargs="+", type=int, default=[0])
    p.add_argument("--uniform", action="store_true", help="the uniform random policy")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    print(describe(), flush=True)
    policy, task = policy_and_task(args)
    n = task.n_agents
    cum = UNIFORM_CUM if args.uniform else cumulative(softmax(policy.theta[:1] if args.shape
                                                              else policy.theta))
    who = "the uniform policy" if args.uniform else args.policy
    print(f"{who}, {n} agents, in {args.world}: {args.steps:,} steps of the training run "
          f"per line")
    none_cells, none_rewards = np.zeros((0, n), dtype=np.int64), np.zeros(0, dtype=np.int8)
    for near in args.near:
        for slack in args.slack:
            start = time.perf_counter()
            goals = kernels.continuing_run(
                task.kernel(), cum, args.uniform, args.steps, kernels.Training(0, near, slack),
                stream_state(args.seed, 7, near, slack), none_cells, none_rewards)
            rate = f"{args.steps / goals:,.1f}" if goals else f">= {args.steps:,}"
            print(f"near_goal {near:>2}  goal_slack {slack:>2}:  {goals:>9,} goals,  "
                  f"steps per goal {rate:>12}  ({time.perf_counter() - start:.1f} s)",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
