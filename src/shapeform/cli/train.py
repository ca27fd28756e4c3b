"""``shapeform demo|train|plot|sweep``: training runs, their curves, and grids of them.

The flags of ``train`` are generated from ``TrainConfig``'s declarations
(``shapeform.learn.config.leaf_fields``: each leaf's flat name, help and choices).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

from shapeform.cli.common import add_executor_arguments, executor_from_args
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.figures.curves import X_AXES, plot_training_curves
from shapeform.learn import rundir
from shapeform.learn.config import (
    EXECUTION_FIELDS,
    TrainConfig,
    coerce,
    field_types,
    flat_name,
    leaf_fields,
    preset,
)
from shapeform.learn.curriculum import load_curriculum, run_curriculum
from shapeform.learn.run import Run, eval_seed, task_of, train
from shapeform.learn.sweep import RESULTS, finished_summary, load_sweep, run_sweep
from shapeform.parallel import make_executor
from shapeform.policy import uniform_policy
from shapeform.taskset import parse_task_spec
from shapeform.world import PAPER_WORLDS


def cmd_demo(args: argparse.Namespace) -> int:
    """``make demo``: train line2 in 5x5 for a few seconds; print steps before and after."""
    config = TrainConfig(shape="line2", world="5x5", seed=1, time_limit=args.seconds)
    task = task_of(config)
    before = steps_to_goal(task, uniform_policy(task), 1000, eval_seed(1, True))
    print(f"line2 in 5x5, random policy: {before.mean:.2f} steps to goal (1,000 starts)")
    with tempfile.TemporaryDirectory() as out:
        summary = train(config, Path(out) / "run", progress=sys.stderr.isatty())
    print(f"after {summary['iterations']} iterations ({summary['wall_seconds']:.1f} s, "
          f"{summary['simulated_steps']:,} simulated steps): "
          f"{summary['steps_to_goal_mean']:.2f} steps to goal (1,000 starts)")
    return 0


# --- train ------------------------------------------------------------------------------

def _flag_type(name: str):
    """The flag ``--name``'s reading of its text: ``learn.config.coerce``, as every
    setting (an error is argparse's usage error, exit status 2)."""
    def read(text: str) -> Any:
        try:
            return coerce(name, text, text=True)
        except ShapeformError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    read.__name__ = name  # argparse names the type in some messages
    return read


def add_config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per ``TrainConfig`` leaf, with its help; unset flags are absent from the
    parsed namespace (so a resumed run can tell what was given). Values are read by
    ``learn.config.coerce``, the one path every setting takes."""
    defaults = TrainConfig().flat()
    types = field_types()
    for _, f in leaf_fields():
        name = flat_name(f)
        flags = [f"--{name.replace('_', '-')}"] + [f"--{a}" for a in f.metadata["aliases"]]
        text = f"{f.metadata['help']} (default: {defaults[name]})"
        if types[name] is bool:
            parser.add_argument(*flags, dest=name, action=argparse.BooleanOptionalAction,
                                default=argparse.SUPPRESS, help=text)
        else:
            parser.add_argument(*flags, dest=name, type=_flag_type(name),
                                default=argparse.SUPPRESS, choices=f.metadata["choices"],
                                help=text)


def config_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The configuration leaves given on the command line, by flat name."""
    return {flat_name(f): getattr(args, flat_name(f)) for _, f in leaf_fields()
            if hasattr(args, flat_name(f))}


def cmd_curriculum(args: argparse.Namespace, given: dict[str, Any]) -> int:
    """``train --curriculum FILE.toml``: every stage in turn (see ``learn.curriculum``)."""
    flags = [f"--{s.replace('_', '-')}" for s in sorted(set(given) - set(EXECUTION_FIELDS))]
    if flags or args.resume:
        raise ShapeformError(f"--curriculum takes its settings from the file, not from "
                             f"{', '.join(flags) or '--resume'} (run the same command again "
                             "to resume)")
    curriculum = load_curriculum(args.curriculum)
    defaults = TrainConfig().flat()
    execution = {k: given.get(k, defaults[k]) for k in EXECUTION_FIELDS}
    with make_executor(execution["backend"], execution["workers"]) as executor:
        try:  # a line per stage, even with --quiet (which hides the progress bars)
            summaries = run_curriculum(curriculum, args.out, executor,
                                       progress=not args.quiet,
                                       log=lambda text: print(text, flush=True),
                                       execution=execution)
        except KeyboardInterrupt:
            print("interrupted; run the same command again to continue", file=sys.stderr)
            return 130
    last, total = summaries[-1], sum(s["wall_seconds"] for s in summaries)
    print(f"curriculum {args.curriculum}: {len(summaries)} stages, {total:.1f} s of training; "
          f"last stage ({last['world']}): {last['steps_to_goal_mean']:.2f} steps to goal "
          f"(+- {last['steps_to_goal_sem']:.2f}, {last['final_eval_episodes']} starts, "
          f"{last['censored']} censored); policy in {Path(args.out) / rundir.POLICY}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    given = config_from_args(args)
    if args.curriculum:
        return cmd_curriculum(args, given)
    if args.resume:
        run = Run.resume(args.out, given, progress=not args.quiet)
    else:
        if given.get("tasks") and "shape" not in given and "world" not in given:
            given["shape"], given["world"] = parse_task_spec(given["tasks"])[0]
        if "shape" not in given:
            raise ShapeformError("--shape is required for a new run")
        if "world" not in given:
            if given["shape"] not in PAPER_WORLDS:
                raise ShapeformError("--world is required for a shape that is not built in")
            given["world"] = PAPER_WORLDS[given["shape"]]
        config = (preset(given["preset"], **given) if given.get("preset")
                  else TrainConfig.from_flat(given, "command line"))
        run = Run.create(config, args.out, progress=not args.quiet)
    try:
        summary = run.train()
    except KeyboardInterrupt:
        print(f"interrupted after iteration {run.iteration}; continue with "
              f"'shapeform train --out {args.out} --resume'", file=sys.stderr)
        return 130
    print(f"{run.config.shape} in {run.config.world}: {summary['steps_to_goal_mean']:.2f} "
          f"steps to goal (+- {summary['steps_to_goal_sem']:.2f}, "
          f"{summary['final_eval_episodes']} starts, {summary['censored']} censored) after "
          f"{summary['iterations']} iterations, {summary['wall_seconds']:.1f} s, "
          f"{summary['simulated_steps']:,} simulated steps; best policy in "
          f"{Path(args.out) / rundir.POLICY}")
    return 0


# --- plot and sweep ---------------------------------------------------------------------

def cmd_plot(args: argparse.Namespace) -> int:
    plot_training_curves(args.runs, args.out, x=args.x, log_x=args.log_x)
    print(f"wrote {args.out}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    sweep = load_sweep(args.file)
    if args.dry_run:
        for name, config in sweep.runs():
            done = finished_summary(config, Path(args.out) / name) is not None
            print(f"{'done ' if done else 'to do'}  {name}")
        return 0
    log = (lambda *a, **k: None) if args.quiet else (lambda text: print(text, flush=True))
    try:
        with executor_from_args(args) as executor:
            run_sweep(sweep, args.out, executor, log)
    except KeyboardInterrupt:
        print(f"interrupted; run the same command again to continue ({Path(args.out) / RESULTS} "
              "lists the finished runs)", file=sys.stderr)
        return 130
    print(f"wrote {Path(args.out) / RESULTS}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``demo``, ``train``, ``plot`` and ``sweep``."""
    p = sub.add_parser("demo", help="train line2 in 5x5 briefly; print steps before and after")
    p.add_argument("--seconds", type=float, default=10.0, help="training time budget")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "train", help="train a group (GPOMDP/CONJPOMDP or HQL) into a run folder",
        description="Train a group and write a run folder (config.json, history.csv, "
                    "policy.npz, checkpoint.npz, summary.json). With --resume, continue the "
                    "run in --out from its last finished iteration.")
    p.add_argument("--out", required=True, help="run folder (refused if it holds a run, "
                                                "unless --resume)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--curriculum", metavar="FILE.toml", default="",
                   help="train a curriculum's stages in turn, one run folder each under "
                        "--out (settings from the file; --backend and --workers only); run "
                        "the same command again to resume")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    add_config_flags(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("plot", help="plot steps to goal per iteration of run folders "
                                    "(paper Fig. 2)")
    p.add_argument("runs", nargs="+", metavar="DIR", help="run folders")
    p.add_argument("--out", required=True, help="image file to write (.png)")
    p.add_argument("--x", default="iteration", choices=list(X_AXES),
                   help="x axis: the iteration (the paper's) or the training time")
    p.add_argument("--log-x", action="store_true", help="log scale on the x axis too")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser(
        "sweep", help="train a grid of runs (shapes, worlds, seeds, methods, beta, ...)",
        description="Train every combination of a TOML file's [grid] (with its [config] "
                    "for all) into one run folder each under --out, and write "
                    "--out/results.csv. Run again, it skips the finished runs and resumes "
                    "the others.")
    p.add_argument("file", metavar="FILE.toml", help="the sweep: [grid] and [config]")
    p.add_argument("--out", required=True, help="folder for the run folders and results")
    p.add_argument("--dry-run", action="store_true",
                   help="list the runs and whether each is finished; train nothing")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_executor_arguments(p)
    p.set_defaults(func=cmd_sweep)
