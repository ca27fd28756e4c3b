"""The command line: parse, call the library, print. Thin on purpose.

Every command that can fail on the user's input raises ``ShapeformError``; ``main`` prints
its one line on stderr and returns 2. Commands of other parts of the package (training,
studies, Dec-POMDP tools) register themselves through ``register(subparsers)`` functions.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import sys
from collections.abc import Sequence

import numpy as np

from shapeform import __version__
from shapeform.arguments import positive_int
from shapeform.errors import ShapeformError
from shapeform.evaluate import DEFAULT_MAX_STEPS, StepsToGoal, steps_to_goal
from shapeform.policy import Policy, check_policy_fits, load_policy, policy_task
from shapeform.task import Task, make_task
from shapeform.world import OBSTACLE_WORLDS, PAPER_WORLDS, SHAPES, load_shape, load_world

# (module, function) pairs that add commands; a module not present is skipped.
PLUGINS = (
    ("shapeform.learn.run", "register_train"),
    ("shapeform.learn.run", "register_plot"),
    ("shapeform.corner", "register"),
    ("shapeform.decpomdp.cli", "register"),
    ("shapeform.parallel.sweep", "register"),
)
STUDY_PLUGINS = (
    ("shapeform.studies", "register_study"),
    ("shapeform.decpomdp.cli", "register_study"),
)


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def load_task(shape: str, world: str, symmetric: bool = False) -> Task:
    """The task named on the command line (validated)."""
    return make_task(load_world(world), load_shape(shape), symmetric)


def task_and_policy(args: argparse.Namespace) -> tuple[Task, Policy | None]:
    """The task and policy named on the command line. ``--policy random`` is the uniform
    policy (None) and needs ``--shape`` and ``--world``; a policy file supplies its own
    shape, and its own world unless ``--world`` names another."""
    if args.policy == "random":
        if args.shape is None or args.world is None:
            raise ShapeformError("--policy random needs --shape and --world")
        return load_task(args.shape, args.world, args.symmetric), None
    policy = load_policy(args.policy)
    if args.shape is None:
        task = policy_task(policy, args.world, source=args.policy)
    else:
        world = (load_world(args.world) if args.world is not None
                 else policy_task(policy, None, source=args.policy).world)
        task = make_task(world, load_shape(args.shape), args.symmetric)
        check_policy_fits(policy, task, args.policy)
    args.shape, args.world = task.shape.name, task.world.name
    return task, policy


def progress_bar(total: int, desc: str):
    """A progress bar on stderr that appears only once a run has taken over a second."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="ep", delay=1.0, file=sys.stderr, leave=False)


def format_stats(stats: StepsToGoal) -> str:
    lines = [
        f"steps to goal over {stats.episodes} episodes (cap {stats.max_steps:,}):",
        (f"  mean {stats.mean:,.2f} +- {stats.sem:,.2f} (sem)   median {stats.median:,.1f}   "
         f"std {stats.std:,.2f}"),
        (f"  p90 {stats.p90:,.1f}   max {stats.max:,}   censored {stats.censored}   "
         f"({stats.seconds:.2f} s)"),
    ]
    return "\n".join(lines)


def cmd_demo(args: argparse.Namespace) -> int:
    from shapeform.learn.run import demo

    return demo(args.seconds)


def cmd_shapes(args: argparse.Namespace) -> int:
    for name in SHAPES:
        shape = load_shape(name)
        print(f"{name}  ({shape.n} agents; paper's world {PAPER_WORLDS[name]})")
        print("\n".join("  " + row for row in shape.to_ascii().splitlines()))
        print()
    return 0


def cmd_worlds(args: argparse.Namespace) -> int:
    print("WxH  an empty grid of W columns by H rows, e.g. 5x5, 7x7")
    print()
    for name in OBSTACLE_WORLDS:
        corners = "  (also :tl :tr :bl :br; default tl)" if "corner" in name else ""
        print(f"{name}{corners}")
        print("\n".join("  " + row for row in load_world(name).to_ascii().splitlines()))
        print()
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    task, policy = task_and_policy(args)
    from shapeform.parallel import executor_from_args

    with executor_from_args(args) as executor, progress_bar(args.episodes, "eval") as bar:
        stats = steps_to_goal(task, policy, args.episodes, args.seed, args.max_steps,
                              greedy=args.greedy, on_block=bar.update, executor=executor)
    if args.json:
        result = stats.as_dict()
        result.update(shape=args.shape, world=args.world, policy=args.policy, seed=args.seed)
        print(json.dumps(result))
    else:
        print(f"{args.shape} in {args.world}, policy {args.policy}, seed {args.seed}")
        print(format_stats(stats))
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from shapeform import kernels
    from shapeform.env import draw_frame
    from shapeform.evaluate import policy_arrays
    from shapeform.seeding import SHOW, stream_state

    task, policy = task_and_policy(args)
    cum, uniform = policy_arrays(policy, args.greedy)
    frames = np.zeros((args.max_steps + 1, task.n_agents), dtype=np.int64)
    steps = kernels.record_episode(
        task.grid0, task.free_idx.copy(), task.nbr, task.moves, task.goal_offsets,
        task.goal_info, task.padded_width, task.world.width, task.world.height, cum, uniform,
        task.n_agents, args.max_steps, stream_state(args.seed, SHOW), frames)
    for t in range(steps + 1):
        print(f"t = {t}")
        print(draw_frame(task.world, [task.to_cell(p) for p in frames[t]]))
        print()
    reached = kernels.is_goal(
        _grid_with(task, frames[steps]), frames[steps], task.goal_offsets, task.goal_info,
        task.padded_width, task.world.width, task.world.height)
    print(f"shape formed after {steps} steps" if reached
          else f"shape not formed within {args.max_steps} steps")
    return 0


def _grid_with(task: Task, positions: np.ndarray) -> np.ndarray:
    grid = task.grid0.copy()
    grid[positions] = 1
    return grid


def add_task_arguments(parser: argparse.ArgumentParser, policy: bool = True) -> None:
    parser.add_argument("--shape",
                        help="a built-in shape (see 'shapeform shapes') or an ASCII file "
                        "(default with a policy file: the policy's own)")
    parser.add_argument("--world",
                        help="WxH, a built-in world (see 'shapeform worlds') or an ASCII file "
                        "(default with a policy file: the policy's own)")
    parser.add_argument("--symmetric", action="store_true",
                        help="also accept rotations and reflections of the shape as goals")
    if policy:
        parser.add_argument("--policy", default="random",
                            help="'random' (uniform) or a policy file (.npz)")
        parser.add_argument("--greedy", action="store_true",
                            help="act greedily (for HQL policies; default epsilon-greedy)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")


def build_parser() -> Parser:
    parser = Parser(prog="shapeform", description="Multi-agent shape formation: simulate, "
                    "train, evaluate and study groups of anonymous agents on a grid.")
    parser.add_argument("--version", action="version", version=f"shapeform {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    p = sub.add_parser("demo", help="train line2 in 5x5 briefly; print steps before and after")
    p.add_argument("--seconds", type=float, default=10.0, help="training time budget")
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("shapes", help="list the built-in shapes")
    p.set_defaults(func=cmd_shapes)
    p = sub.add_parser("worlds", help="list the built-in worlds")
    p.set_defaults(func=cmd_worlds)

    p = sub.add_parser("eval", help="steps to goal of a policy over random starts")
    add_task_arguments(p)
    p.add_argument("--episodes", type=positive_int, default=1000, help="number of random starts")
    p.add_argument("--max-steps", type=positive_int, default=DEFAULT_MAX_STEPS,
                   help="step cap per episode (episodes reaching it are censored)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    from shapeform.parallel import add_executor_arguments

    add_executor_arguments(p)
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("show", help="print one episode as ASCII frames")
    add_task_arguments(p)
    p.add_argument("--max-steps", type=positive_int, default=200, help="step cap")
    p.set_defaults(func=cmd_show)

    study = sub.add_parser("study", help="the paper's studies")
    study_sub = study.add_subparsers(dest="study", required=True, parser_class=Parser)
    for module, function in PLUGINS:
        _plug(module, function, sub)
    for module, function in STUDY_PLUGINS:
        _plug(module, function, study_sub)
    return parser


def _plug(module: str, function: str, sub: argparse._SubParsersAction) -> None:
    try:
        found = importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        found = False
    if found:
        register = getattr(importlib.import_module(module), function, None)
        if register is not None:
            register(sub)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ShapeformError as exc:
        print(f"shapeform: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shapeform: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
