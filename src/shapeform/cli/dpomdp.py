"""``shapeform dpomdp export|solve|value``: the Dec-POMDP toolkit. Thin: parse, call the
library, print."""

from __future__ import annotations

import argparse
import json
import math
import sys

from shapeform.cli.common import positive_float, positive_int
from shapeform.decpomdp.dpomdp_file import read_dpomdp, write_dpomdp
from shapeform.decpomdp.model import shape_formation_model
from shapeform.decpomdp.planners import (
    ALL_SOLVERS,
    BG_SOLVERS,
    GMAA_SOLVERS,
    HEURISTICS,
    evaluate_policy,
    memoryless_value,
    solve,
)
from shapeform.decpomdp.planners.policy_file import read_history_policy, write_history_policy
from shapeform.errors import ShapeformError
from shapeform.policy import load_policy
from shapeform.world import check_task, load_shape, load_world


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``dpomdp export|solve|value``."""
    parser = subparsers.add_parser("dpomdp", help="Dec-POMDP models, .dpomdp files, planners")
    sub = parser.add_subparsers(dest="dpomdp_command", required=True,
                                parser_class=type(parser))

    p = sub.add_parser("export", help="write the explicit model of a task as a .dpomdp file")
    p.add_argument("--shape", required=True, help="a built-in shape or an ASCII file")
    p.add_argument("--world", required=True, help="WxH, a built-in world or an ASCII file")
    p.add_argument("--symmetric", action="store_true",
                   help="also accept rotations and reflections of the shape as goals")
    p.add_argument("--out", required=True, help="the .dpomdp file to write")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("solve", help="plan for a finite horizon on a .dpomdp file")
    p.add_argument("file", help="a .dpomdp file")
    p.add_argument("--solver", required=True, choices=ALL_SOLVERS)
    p.add_argument("--horizon", required=True, type=positive_int)
    p.add_argument("--seed", type=int, default=0, help="random seed (JESP, DICEPS, AM)")
    p.add_argument("--heuristic", choices=HEURISTICS, default="qbg",
                   help="GMAA*: the Bayesian games' heuristic payoff (default qbg)")
    p.add_argument("--bg-solver", choices=BG_SOLVERS, default="exact",
                   help="GMAA*: exact (certified optimum) or am, alternating maximisation")
    p.add_argument("--restarts", type=positive_int, default=10,
                   help="GMAA*: random restarts of alternating maximisation (default 10)")
    p.add_argument("--policy-out", default=None,
                   help="write the joint policy found (JSON) for 'dpomdp value --policy'")
    p.add_argument("--incumbent", action="append", default=[], metavar="POLICY.json",
                   help="GMAA*, exact: a planner's policy (--policy-out, any horizon) whose "
                        "value seeds the lower bound (repeatable)")
    p.add_argument("--no-deepen", action="store_true",
                   help="GMAA*, exact: do not seed the lower bound with the horizon h-1 "
                        "result extended by one stage")
    p.add_argument("--decompose", action="store_true",
                   help="GMAA*, exact: solve each connected component of a node's type graph "
                        "by its own sub-search")
    p.add_argument("--quiet", action="store_true", help="GMAA*: no progress lines on stderr")
    p.add_argument("--time-limit", type=positive_float, default=None,
                   help="wall-time budget in seconds (default: none)")
    p.add_argument("--discount", type=float, default=None,
                   help="override the file's discount (e.g. 1 for the undiscounted sum)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("value", help="exact value of a policy: a learned memoryless policy "
                       "on an exported model, or a planner's policy (--policy-out) on its file")
    p.add_argument("file", help="a .dpomdp file ('dpomdp export' for a learned policy)")
    p.add_argument("--policy", required=True,
                   help="a learned policy file (.npz) or a planner's policy (.json)")
    p.add_argument("--horizon", required=True, type=positive_int)
    p.add_argument("--discount", type=float, default=None,
                   help="planner's policy: override the file's discount")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_value)


def cmd_export(args: argparse.Namespace) -> int:
    world, shape = load_world(args.world), load_shape(args.shape)
    check_task(world, shape, args.symmetric)
    if shape.n > 3:
        raise ShapeformError(f"{shape.name}: an explicit model of {shape.n} agents is too "
                             "large to write (at most 3 agents)")
    model = shape_formation_model(world, shape, symmetric=args.symmetric)
    comment = (f"shape formation: {shape.name} in {world.name}, generated by shapeform from "
               "its simulator\nobservation yN is the simulator's 8-neighbour code N")
    write_dpomdp(model, args.out, comment)
    s = model.summary()
    print(f"wrote {args.out}: {s['states']} states, {s['joint_actions']} joint actions, "
          f"{s['transitions']} transitions, observations {model.n_observations}")
    return 0


def cmd_solve(args: argparse.Namespace) -> int:
    model = read_dpomdp(args.file)
    if args.discount is not None and not 0 <= args.discount <= 1:
        raise ShapeformError(f"--discount {args.discount}: must be in [0, 1]")
    gmaa = args.solver in GMAA_SOLVERS
    progress = None if (args.quiet or not gmaa) else _print_progress
    if args.incumbent and not (gmaa and args.bg_solver == "exact"):
        raise ShapeformError("--incumbent seeds an exact GMAA* search (--solver gmaa|gmaa-ice "
                             "--bg-solver exact)")
    seeds = tuple(read_history_policy(path, model, 1) for path in args.incumbent)
    result = solve(model, args.solver, args.horizon, seed=args.seed,
                   time_limit=args.time_limit, discount=args.discount,
                   heuristic=args.heuristic, bg_solver=args.bg_solver, restarts=args.restarts,
                   progress=progress, deepen=not args.no_deepen, seeds=seeds,
                   decompose=args.decompose)
    if args.policy_out is not None and result.policy is not None:
        write_history_policy(args.policy_out, result.policy, args.horizon, model)
    if args.json:
        if gmaa:
            stats = result.stats
        else:
            stats = {k: v for k, v in result.stats.items() if k != "restarts"}
        print(json.dumps(_finite({
            "value": result.value if result.policy is not None else None,
            "seconds": result.seconds, "solver": result.solver, "horizon": result.horizon,
            "finished": result.finished, "seed": args.seed, "file": args.file,
            "stats": stats,
        }), default=float))
    else:
        status = "finished" if result.finished else "did not finish (best found so far)"
        line = (f"{result.solver} h={result.horizon}: value {result.value:.10g} "
                f"in {result.seconds:.2f} s, {status}")
        if gmaa:
            st = result.stats
            line += (f"; {'certified optimum' if st['certified'] else 'not certified'}, "
                     f"upper bound {st['upper_bound']:.10g} (gap {st['gap']:.3g}), "
                     f"{st['nodes_expanded']} nodes expanded")
        print(line)
    return 0


def _print_progress(counts: dict) -> None:
    print(f"  {counts['seconds']:.0f} s: {counts['nodes_expanded']} nodes expanded, "
          f"{counts['open']} open, bounds [{counts['lower_bound']:.10g}, "
          f"{counts['upper_bound']:.10g}]", file=sys.stderr, flush=True)


def _finite(obj):
    """``obj`` with infinite and NaN floats as None (JSON has no infinity)."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def cmd_value(args: argparse.Namespace) -> int:
    model = read_dpomdp(args.file)
    if args.policy.endswith(".json"):
        if args.discount is not None and not 0 <= args.discount <= 1:
            raise ShapeformError(f"--discount {args.discount}: must be in [0, 1]")
        joint = read_history_policy(args.policy, model, args.horizon)
        return _print_value(args, evaluate_policy(model, joint, args.horizon,
                                                  discount=args.discount))
    policy = load_policy(args.policy)
    if policy.n_agents != model.n_agents:
        raise ShapeformError(f"{args.policy}: policy has {policy.n_agents} agents, the model "
                             f"{args.file} has {model.n_agents}")
    if model.observation_codes is None:
        raise ShapeformError(f"{args.file}: observations are not simulator codes (yN); "
                             "export the model with 'shapeform dpomdp export'")
    return _print_value(args, memoryless_value(model, policy.probabilities(), args.horizon))


def _print_value(args: argparse.Namespace, value: float) -> int:
    """Print ``dpomdp value``'s result, as JSON with ``--json``; the command's exit status."""
    if args.json:
        print(json.dumps({"value": value, "horizon": args.horizon, "file": args.file,
                          "policy": args.policy}))
    else:
        print(f"exact value over h={args.horizon}: {value:.10g}")
    return 0
