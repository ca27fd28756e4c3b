"""What every command family shares: the parser whose errors are one line and exit status
2, argument types, the task/policy and executor flags, progress bars and stats output."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shapeform import schema
from shapeform.errors import ShapeformError
from shapeform.evaluate import StepsToGoal
from shapeform.limits import MAX_COUNT
from shapeform.parallel import BACKENDS, Executor, make_executor
from shapeform.perturbations import FLAGS as PERTURBATION_FLAGS
from shapeform.perturbations import HELP as PERTURBATION_HELP
from shapeform.perturbations import Perturbations, from_options
from shapeform.policy import Policy, for_group, load_policy, policy_task, policy_world
from shapeform.task import Task, make_task
from shapeform.world import load_shape, load_world


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2, and whose
    ``type=int`` and ``type=float`` are the schema's checks (ASCII digits, at most int64;
    finite numbers), so that no flag of any command takes ``1e999``, ``nan`` or ``²``."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.register("type", int, whole_number)
        self.register("type", float, finite_number)
        self.register("type", Path, path_argument)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _argument(check, text: str, **limits):
    try:
        return check(text, "argument", "", **limits)
    except ShapeformError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("argument: ")) from None


def whole_number(text: str) -> int:
    """A whole number in ``0..2**63-1`` (a seed, a count)."""
    return _argument(schema.whole, text)


def finite_number(text: str) -> float:
    """A finite number."""
    return _argument(schema.real, text)


def path_argument(text: str) -> Path:
    """A path, not empty (``Path('')`` would be the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty; give a path")
    return Path(text)


def positive_int(text: str) -> int:
    """A whole number in ``1..MAX_COUNT`` (10**12)."""
    return _argument(schema.whole, text, lo=1, hi=MAX_COUNT)


def positive_float(text: str) -> float:
    """A finite number greater than 0."""
    value = _argument(schema.real, text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be greater than 0")
    return value


def bounded_int(lo: int, hi: int):
    """The argument type of a whole number in ``lo..hi``."""
    def parse(text: str) -> int:
        return _argument(schema.whole, text, lo=lo, hi=hi)
    parse.__name__ = f"whole number in {lo}..{hi}"
    return parse


# --- the task and the policy ------------------------------------------------------------

def add_task_arguments(parser: argparse.ArgumentParser, policy: bool = True) -> None:
    """``--shape --world --symmetric [--policy --greedy] --seed``."""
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


def load_task(shape: str, world: str, symmetric: bool = False) -> Task:
    """The task named on the command line (validated)."""
    return make_task(load_world(world), load_shape(shape), symmetric)


def task_and_policy(args: argparse.Namespace) -> tuple[Task, Policy | None]:
    """The task and policy named on the command line. ``--policy random`` is the uniform
    policy (None) and needs ``--shape`` and ``--world``; a policy file supplies its own
    shape, and its own world unless ``--world`` names another. With ``--shape``, a single
    shared table plays the shape's group whatever its size (``policy.for_group``). Sets
    ``args.shape`` and ``args.world`` to the task's names."""
    if args.policy == "random":
        if args.shape is None or args.world is None:
            raise ShapeformError("--policy random needs --shape and --world")
        return load_task(args.shape, args.world, args.symmetric), None
    policy = load_policy(args.policy)
    if args.shape is None:
        task = policy_task(policy, args.world, source=args.policy)
    else:
        world = (load_world(args.world) if args.world is not None
                 else policy_world(policy, args.policy))  # compiled once, below
        task = make_task(world, load_shape(args.shape), args.symmetric)
        policy = for_group(policy, task, args.policy)
    args.shape, args.world = task.shape.name, task.world.name
    return task, policy


# --- perturbations ----------------------------------------------------------------------

def add_perturbation_arguments(parser: argparse.ArgumentParser, what: str = "run") -> None:
    """``--slip --sensor-miss --sensor-ghost --wall-miss --activation --stall`` (the
    perturbations the ``what`` runs under; read, and refused in one line, by
    ``perturbations_from_args``)."""
    defaults = Perturbations()
    for name, flag in PERTURBATION_FLAGS.items():
        default = getattr(defaults, name) if name != "stall" else ""
        parser.add_argument(flag, dest=name, default=str(default),
                            metavar="P,D" if name == "stall" else "P",
                            help=f"{what}: {PERTURBATION_HELP[name]} (default: "
                                 f"{default if name != 'stall' else 'off'})")


def perturbations_from_args(args: argparse.Namespace) -> Perturbations:
    """The perturbations of ``add_perturbation_arguments``' flags (``ShapeformError``, one
    line naming the flag, for a bad value)."""
    return from_options(*(getattr(args, name) for name in PERTURBATION_FLAGS))


# --- execution --------------------------------------------------------------------------

def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--backend`` and ``--workers`` (execution settings: they change no number)."""
    parser.add_argument("--backend", choices=BACKENDS, default="serial",
                        help="where the work runs: serial (here), processes (local worker "
                             "processes) or ray (RAY_ADDRESS's cluster, or a local one); "
                             "results are the same with each (default: serial)")
    parser.add_argument("--workers", type=int, default=0, metavar="N",
                        help="worker processes or Ray CPUs (0: one per core / all)")


def executor_from_args(args: argparse.Namespace) -> Executor:
    return make_executor(getattr(args, "backend", "serial"), getattr(args, "workers", 0))


# --- output -----------------------------------------------------------------------------

def progress_bar(total: int, desc: str, unit: str = "ep"):
    """A progress bar on stderr that appears only once a run has taken over a second, and
    only on a terminal (a log or a pipe gets no redraws)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, delay=1.0, file=sys.stderr, leave=False,
                disable=not sys.stderr.isatty())


def format_stats(stats: StepsToGoal) -> str:
    lines = [
        f"steps to goal over {stats.episodes} episodes (cap {stats.max_steps:,}):",
        (f"  mean {stats.mean:,.2f} +- {stats.sem:,.2f} (sem)   median {stats.median:,.1f}   "
         f"std {stats.std:,.2f}"),
        (f"  p90 {stats.p90:,.1f}   max {stats.max:,}   censored {stats.censored}   "
         f"({stats.seconds:.2f} s)"),
    ]
    return "\n".join(lines)
