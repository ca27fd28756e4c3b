"""``shapeform exact``: ground truth for small tasks (``shapeform.exact``).

Without ``--optimize``: the exact expected steps to goal of a policy (``random`` or a
policy file) from a uniformly random start, solved on the task's absorbing chain. With
``--optimize``: the best memoryless policy by exact gradient (L-BFGS-B from ``--restarts``
starting tables, the first the uniform policy, each descended in a widening box:
``shapeform.exact.optimize``), written as a normal policy file (``eval`` and ``show`` take
it).

BLAS runs on one thread here: the solves are small and sparse, and on a shared 2-core
machine BLAS threads only fight each other (about 3x slower measured).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from shapeform.cli.common import (
    add_task_arguments,
    bounded_int,
    positive_float,
    positive_int,
    task_and_policy,
)
from shapeform.errors import ShapeformError
from shapeform.exact import MAX_SIZE, build_chain, exact_steps, optimize
from shapeform.exact.optimize import DEFAULT_BOUND
from shapeform.limits import MAX_RESTARTS
from shapeform.policy import save_policy


def cmd_exact(args: argparse.Namespace) -> int:
    task, policy = task_and_policy(args)
    if args.optimize and (args.out is None or args.policy != "random"):
        raise ShapeformError("--optimize needs --out FILE (the best policy) and no --policy")
    began = time.perf_counter()
    with threadpool_limits(limits=1):
        chain = build_chain(task, args.max_size)  # refuses a chain over --max-size
        if args.optimize:
            return _optimize(args, task, chain, began)
        value = exact_steps(task, policy, chain=chain, greedy=args.greedy)
    result = {"shape": args.shape, "world": args.world, "policy": args.policy,
              "exact_steps": value, "states": chain.n_states,
              "joint_actions": chain.n_joint_actions,
              "seconds": time.perf_counter() - began}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{args.shape} in {args.world}, policy {args.policy}: exact steps to goal "
              f"{value:.6f} ({chain.n_states:,} placements x {chain.n_joint_actions:,} joint "
              f"actions; {result['seconds']:.2f} s)")
    return 0


def _optimize(args: argparse.Namespace, task, chain, began: float) -> int:
    found = optimize(task, restarts=args.restarts, seed=args.seed, shared=args.shared_policy,
                     bound=args.bound, chain=chain, continuation=args.continuation)
    save_policy(Path(args.out), found.policy)
    values = np.sort(found.values)
    result = {"shape": args.shape, "world": args.world,
              "tables": "shared" if found.shared else "per agent", "best": found.value,
              "restarts": len(values), "median": float(np.median(values)),
              "worst": float(values[-1]), "values": [float(v) for v in found.values],
              "bound": found.bound, "continuation": args.continuation,
              "parameters": found.parameters, "seed": args.seed,
              "policy": str(args.out), "states": chain.n_states,
              "seconds": time.perf_counter() - began}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{args.shape} in {args.world}, best memoryless policy ({result['tables']} "
              f"tables, {found.parameters:,} parameters, |theta| <= {found.bound:g}):")
        print(f"  best {found.value:.6f} steps to goal; over {len(values)} restarts: "
              f"median {result['median']:.6f}, worst {result['worst']:.6f}")
        print(f"  wrote {args.out} ({result['seconds']:.1f} s)")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``exact``."""
    p = sub.add_parser(
        "exact", help="exact steps to goal of a policy, or the best memoryless policy, "
                      "on a small task's absorbing chain",
        description="Solve a small task's absorbing Markov chain exactly: the expected "
                    "steps to goal of a policy from a uniformly random start, or (with "
                    "--optimize) the best memoryless policy by exact gradient.")
    add_task_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--max-size", type=positive_int, default=MAX_SIZE,
                   help=f"refuse chains over this many placements x joint actions "
                        f"(default {MAX_SIZE:,})")
    p.add_argument("--optimize", action="store_true",
                   help="find the best memoryless policy (needs --out)")
    p.add_argument("--out", default=None, help="with --optimize: the policy file to write")
    p.add_argument("--restarts", type=bounded_int(1, MAX_RESTARTS), default=20,
                   help="with --optimize: starting tables (default 20; with --continuation "
                        "the first is the uniform policy, the others random; --seed seeds "
                        "them)")
    p.add_argument("--shared-policy", action=argparse.BooleanOptionalAction, default=True,
                   help="with --optimize: one table for all agents (default) or one per "
                        "agent")
    p.add_argument("--bound", type=positive_float, default=DEFAULT_BOUND,
                   help="with --optimize: every parameter in [-bound, bound], a floor under "
                        "every action's probability so the chain stays absorbing (default "
                        f"{DEFAULT_BOUND:g})")
    p.add_argument("--continuation", action=argparse.BooleanOptionalAction, default=True,
                   help="with --optimize: each restart descends in boxes 1, 2, 4, ... up to "
                        "--bound, the first restart from the uniform policy (default); "
                        "--no-continuation: once in the full box from random tables (the "
                        "optimiser before 2026-12-17)")
    p.set_defaults(func=cmd_exact)
