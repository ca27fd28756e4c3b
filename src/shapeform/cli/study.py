"""``shapeform study table1|consistency|obstacles|robust|modelbased|requirements``: the paper's experiments
(``shapeform.studies``). Thin: parse, call the study, print."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from shapeform.cli.common import (
    Parser,
    add_executor_arguments,
    executor_from_args,
    positive_float,
    positive_int,
)
from shapeform.errors import ShapeformError
from shapeform.evaluate import DEFAULT_MAX_STEPS
from shapeform.learn.config import SCHEDULES, coerce, field_types, preset_changes
from shapeform.studies import consistency, modelbased, obstacles, requirements, robust, table1


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``study`` and its experiments."""
    study = sub.add_parser("study", help="the paper's studies")
    study_sub = study.add_subparsers(dest="study", required=True, parser_class=Parser)
    add_table1(study_sub)
    add_consistency(study_sub)
    add_obstacles(study_sub)
    add_robust(study_sub)
    add_modelbased(study_sub)
    add_requirements(study_sub)


# --- table1 -----------------------------------------------------------------------------

def add_table1(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "table1", help="Tables I-II: train each shape within its time; report the run folders",
        description="Train every row of the paper's Table I (line2 5x5, square4 7x7, line4 "
                    "7x7, plus5 7x7, ring8 5x5) for each seed into run folders under --out "
                    "(OUT/<setting>/<shape>-seed<seed>; finished runs are reused, unfinished "
                    "ones resumed), evaluate the untrained group, print one line per run "
                    "and the report, and write OUT/table1.md and OUT/table1.json. With "
                    "--report, only report existing folders.")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="folder for the run folders and the report")
    p.add_argument("--report", type=Path, nargs="+", default=None, metavar="ROOT",
                   help="train nothing: print the report of the finished runs under these "
                        "folders (earlier --out folders, a setting folder, or run folders)")
    p.add_argument("--rows", nargs="+", default=list(table1.ROWS), choices=list(table1.ROWS),
                   help="rows to train (default: all)")
    p.add_argument("--seeds", nargs="+", type=int, default=[0], help="run seeds (0)")
    p.add_argument("--schedule", default=None, choices=SCHEDULES,
                   help="the learner's schedule (default: TrainConfig's)")
    p.add_argument("--tables", default=None, choices=["shared", "independent"],
                   help="one table for all agents or one per agent (default: TrainConfig's)")
    p.add_argument("--beta", type=float, default=None,
                   help="GPOMDP discount (Table II: 0.5 against the default 0.9)")
    p.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                   help="other TrainConfig fields to change (flat names, e.g. theta_range=5)")
    p.add_argument("--time-scale", type=positive_float, default=1.0,
                   help="multiply every row's time limit (1: the acceptance times)")
    p.add_argument("--before-episodes", type=positive_int, default=1000,
                   help="random starts for the untrained group's figure (1000)")
    p.add_argument("--runs-at-once", action="store_true",
                   help="with --backend processes: train the runs one per worker at once "
                        "(each serial inside) instead of one after another")
    add_executor_arguments(p)
    p.set_defaults(func=cmd_table1)


def parse_set(items: list[str]) -> dict[str, Any]:
    """``FIELD=VALUE`` items as typed configuration changes (flat names), each read as its
    flag would be (``learn.config.coerce``)."""
    changes: dict[str, Any] = {}
    for item in items:
        name, eq, value = item.partition("=")
        if not eq or name not in field_types():
            raise ShapeformError(f"--set {item!r}: use FIELD=VALUE with a TrainConfig field "
                                 "(flat names: shapeform train --help)")
        try:
            changes[name] = coerce(name, value, text=True)
        except ShapeformError as exc:
            raise ShapeformError(f"--set {exc}") from None
    return changes


LIMITS = "limits"
"""Where ``study table1 --out DIR`` keeps the rows' limits (``DIR/limits/``)."""


def cmd_table1(args: argparse.Namespace) -> int:
    if args.report is not None:
        if args.out is not None:
            raise ShapeformError("give --out DIR (train, then report) or --report ROOT... "
                                 "(report only), not both")
        groups = table1.collect(args.report)
        if not groups:
            raise ShapeformError("no finished Table I runs under "
                                 + " ".join(map(str, args.report)))
        caches = [Path(root) / LIMITS for root in args.report if (Path(root) / LIMITS).is_dir()]
        limits = table1.limits_for(groups, caches[0] if caches else None)
        print(table1.report_markdown(groups, limits), end="")
        return 0
    if args.out is None:
        raise ShapeformError("--out DIR is required (or --report ROOT... to report only)")
    changes = table1.setting_changes(args.schedule, args.tables, args.beta,
                                     parse_set(args.set))
    print(f"settings: {table1.setting_label(changes)} (other fields: TrainConfig defaults)",
          flush=True)
    with executor_from_args(args) as executor:
        table1.train_table1(
            args.out, args.rows, args.seeds, changes, args.time_scale, args.before_episodes,
            executor, runs_at_once=args.runs_at_once, log=lambda line: print(line, flush=True),
            limits_cache=Path(args.out) / LIMITS)
    report = Path(args.out) / table1.REPORT
    print()
    print(report.read_text(encoding="utf-8"), end="")
    print(f"wrote {report}, {Path(args.out) / table1.RESULTS}")
    return 0


# --- consistency and obstacles ----------------------------------------------------------

def add_group_arguments(parser: argparse.ArgumentParser, groups: int, groups_help: str,
                        episodes: int, episodes_help: str) -> None:
    """The flags every group study has: output, groups, episodes, seed and step cap."""
    parser.add_argument("--out", required=True, type=Path, metavar="DIR",
                        help="output folder")
    parser.add_argument("--groups", type=positive_int, default=groups,
                        help=f"{groups_help} ({groups})")
    parser.add_argument("--episodes", type=positive_int, default=episodes,
                        help=f"{episodes_help} ({episodes})")
    parser.add_argument("--seed", type=int, default=0, help="study seed (0)")
    parser.add_argument("--max-steps", type=positive_int, default=DEFAULT_MAX_STEPS,
                        help=f"step cap per episode ({DEFAULT_MAX_STEPS:,}; longer: censored)")


def add_study_arguments(parser: argparse.ArgumentParser, groups: int,
                        episodes_help: str) -> None:
    """The flags both comparison studies share: output, groups, episodes, seed, cap,
    training budgets, run folders and the executor."""
    add_group_arguments(parser, groups, "groups per method", 100, episodes_help)
    parser.add_argument("--runs-dir", type=Path, default=None, metavar="DIR",
                        help="where groups trained here go (default: OUT/runs)")
    parser.add_argument("--pg-iterations", type=positive_int, default=10,
                        help="gradient-ascent iterations of a group trained here (10, the "
                             "paper's)")
    parser.add_argument("--hql-steps", type=positive_int, default=5_000_000,
                        help="HQL training steps of a group trained here (5,000,000, the "
                             "paper's)")
    parser.add_argument("--preset", choices=("paper", "v0.1"), default="paper",
                        help="the gradient-ascent groups' learner: the paper's Algorithm 1 "
                             "(paper, the default) or version 0.1's (v0.1: one table per "
                             "agent, adaptive T, a floor under every probability)")
    add_executor_arguments(parser)


def add_consistency(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "consistency", help="Fig. 5: spread of groups trained by each method (square4, 7x7)",
        description="Train groups per method on square4 in 7x7, evaluate each on random "
                    "starts, and write a CSV of every episode, a box plot per group (like "
                    "the paper's Fig. 5) and a summary table.")
    add_study_arguments(p, groups=5, episodes_help="random starts per group")
    p.set_defaults(func=cmd_consistency)


def add_obstacles(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "obstacles", help="Figs. 6-7: trained groups in worlds with unseen obstacles",
        description="Evaluate trained groups of each method and an untrained group in the "
                    "empty world and the five obstacle worlds of the paper's Fig. 6; write "
                    "a CSV of every episode, a log-scale plot like Fig. 7 and a table with "
                    "the paper's figures.")
    add_study_arguments(p, groups=3, episodes_help="random starts per group and world")
    p.add_argument("--runs", type=Path, nargs="*", default=[], metavar="PATH",
                   help="run folders to reuse, or folders holding them (e.g. a "
                        "consistency study's runs/); missing groups are trained")
    p.add_argument("--corner-episodes", type=positive_int, default=500,
                   help="random starts of the corner report that picks each group's "
                        "corner (500)")
    p.set_defaults(func=cmd_obstacles)


def _budgets(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    return {"gpomdp": {**preset_changes(args.preset), "iterations": args.pg_iterations},
            "hql": {"hql_steps": args.hql_steps}}


def cmd_consistency(args: argparse.Namespace) -> int:
    budgets = _budgets(args)
    summary = consistency.run_consistency(
        args.out, args.groups, args.episodes, args.seed, args.max_steps,
        pg_overrides=budgets["gpomdp"], hql_overrides=budgets["hql"], runs_dir=args.runs_dir,
        executor=executor_from_args(args))
    print(consistency.summary_markdown(summary))
    print(f"wrote {args.out}/{', '.join(consistency.OUTPUTS)}")
    return 0


def cmd_obstacles(args: argparse.Namespace) -> int:
    summary = obstacles.run_obstacles(
        args.out, args.groups, args.episodes, args.seed, args.max_steps, args.runs,
        args.corner_episodes, _budgets(args), runs_dir=args.runs_dir,
        executor=executor_from_args(args))
    print(obstacles.summary_markdown(summary))
    print(f"wrote {args.out}/{', '.join(obstacles.OUTPUTS)}")
    return 0


# --- robust -----------------------------------------------------------------------------

def add_robust(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "robust", help="groups trained over a world distribution, tested in unseen worlds",
        description="Train square4 groups of each learner over a distribution of random "
                    "worlds and in the empty 7x7 world only; evaluate each, and an untrained "
                    "group, in the empty world, the Fig. 6 worlds (corner ones at all four "
                    "corners) and held-out random worlds; write a table and a Fig. 7-style "
                    "plot.")
    add_group_arguments(p, 3, "groups per learner and training", 200,
                        "random starts per group and world")
    p.add_argument("--worlds", default=robust.TRAINING,
                   help=f"the training distribution ({robust.TRAINING})")
    p.add_argument("--pg-seconds", type=positive_float, default=240.0,
                   help="gradient-ascent training seconds per group (240)")
    p.add_argument("--hql-steps", type=positive_int, default=1_100_000_000,
                   help="HQL training steps per group (1,100,000,000: about the gradient "
                        "ascent's 240 s on this machine)")
    p.add_argument("--reset-after", type=int, default=robust.RESET_AFTER,
                   help="training runs give up a start after this many steps (0: never; "
                        f"{robust.RESET_AFTER})")
    p.add_argument("--corner-episodes", type=positive_int, default=500,
                   help="random starts of the corner report that finds each group's "
                        "preferred corner (500)")
    add_executor_arguments(p)
    p.set_defaults(func=cmd_robust)


def cmd_robust(args: argparse.Namespace) -> int:
    summary = robust.run_robust(
        args.out, args.groups, args.episodes, args.seed, args.max_steps,
        robust.GroupTraining(args.pg_seconds, args.hql_steps, args.reset_after),
        args.corner_episodes, args.worlds,
        log=lambda line: print(line, flush=True), executor=executor_from_args(args))
    print(robust.summary_markdown(summary))
    print(f"wrote {args.out}/{', '.join(robust.OUTPUTS)}")
    return 0


# --- modelbased -------------------------------------------------------------------------

def add_modelbased(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("modelbased",
                       help="planners vs a learned policy on line2 in 3x3 and 5x5")
    p.add_argument("--out", required=True, help="folder for the table, plot and config")
    p.add_argument("--time-limit", type=positive_float, default=600.0,
                   help="wall-time budget per planner run, seconds (default 600)")
    p.add_argument("--horizons", default="1-8", help="e.g. 1-8 or 1,2,3 (default 1-8)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the planners")
    p.add_argument("--policy-3x3", default=None, help="a policy file trained in 3x3")
    p.add_argument("--policy-5x5", default=None, help="a policy file trained in 5x5")
    p.set_defaults(func=cmd_modelbased)


def cmd_modelbased(args: argparse.Namespace) -> int:
    policies = {w: p for w, p in (("3x3", args.policy_3x3), ("5x5", args.policy_5x5)) if p}
    config = modelbased.StudyConfig(
        out=args.out, time_limit=args.time_limit,
        horizons=modelbased.parse_horizons(args.horizons), seed=args.seed, policies=policies)
    modelbased.run_study(config, log=lambda line: print(line, flush=True))
    print(f"wrote {args.out}/{', '.join(modelbased.OUTPUTS)}")
    return 0


# --- requirements -----------------------------------------------------------------------

def level(text: str) -> float:
    """A perturbation level: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"level {text!r} is outside [0, 1]")
    return value


def add_requirements(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "requirements", help="what a robot must guarantee: trained groups under perturbations",
        description="Evaluate Table I's trained groups (square4, plus5, ring8), the robust "
                    "square4 group, an HQL square4 group, the hold-trained groups that exist "
                    "and the untrained ones under each perturbation at each level; train "
                    "square4 groups with each perturbation (and a control without) into "
                    "OUT/runs; write a figure per perturbation, the table of the largest "
                    "level each group works at, and the rows (levels.csv).")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument("--docs", type=Path, default=Path("docs"), metavar="DIR",
                   help="the repository's docs folder, where the committed groups are read "
                        "(default: docs)")
    p.add_argument("--runs-dir", type=Path, default=None, metavar="DIR",
                   help="where groups trained here go (default: OUT/runs)")
    p.add_argument("--perturbations", nargs="+", default=list(requirements.PERTURBATIONS),
                   metavar="NAME", help="perturbations to vary, one at a time (default: all: "
                                        f"{' '.join(requirements.PERTURBATIONS)})")
    p.add_argument("--levels", nargs="+", type=level, default=list(requirements.LEVELS),
                   metavar="P", help="levels, in [0, 1], including 0 (default: "
                                     f"{' '.join(f'{x:g}' for x in requirements.LEVELS)})")
    p.add_argument("--train-levels", nargs="*", type=level,
                   default=list(requirements.TRAIN_LEVELS), metavar="P",
                   help="levels at which square4 groups are trained with each perturbation "
                        f"({' '.join(f'{x:g}' for x in requirements.TRAIN_LEVELS)})")
    p.add_argument("--pg-iterations", type=positive_int, default=150,
                   help="iterations of every group trained here (150)")
    p.add_argument("--episodes", type=positive_int, default=200,
                   help="random starts per group and level (200)")
    p.add_argument("--random-episodes", type=positive_int, default=100,
                   help="random starts per untrained group and level (100)")
    p.add_argument("--seed", type=int, default=0, help="study seed (0)")
    p.add_argument("--max-steps", type=positive_int, default=requirements.MAX_STEPS,
                   help=f"step cap to goal ({requirements.MAX_STEPS:,}; longer: censored)")
    p.add_argument("--hold", type=int, default=requirements.HOLD, metavar="H",
                   help=f"steps a formation must hold ({requirements.HOLD}; 0: not measured)")
    p.add_argument("--hold-max-steps", type=positive_int, default=requirements.HOLD_MAX_STEPS,
                   help=f"step cap to a held formation ({requirements.HOLD_MAX_STEPS:,})")
    p.add_argument("--quick", action="store_true",
                   help="a smoke run: slip only, levels 0 and 0.2, trained at 0.2, 3 "
                        "iterations, 10 starts, caps 20,000 and 500")
    add_executor_arguments(p)
    p.set_defaults(func=cmd_requirements)


def cmd_requirements(args: argparse.Namespace) -> int:
    if args.hold < 0:
        raise ShapeformError(f"--hold {args.hold}: must be a whole number >= 0")
    settings: dict[str, Any] = {
        "perturbations": tuple(p.replace("-", "_") for p in args.perturbations),
        "levels": tuple(args.levels), "train_levels": tuple(args.train_levels),
        "pg_iterations": args.pg_iterations, "episodes": args.episodes,
        "random_episodes": args.random_episodes, "seed": args.seed,
        "max_steps": args.max_steps, "hold": args.hold, "hold_max_steps": args.hold_max_steps}
    if args.quick:
        settings.update(perturbations=("slip",), levels=(0.0, 0.2), train_levels=(0.2,),
                        pg_iterations=3, episodes=10, random_episodes=10, max_steps=20_000,
                        hold_max_steps=500)
    summary = requirements.run_requirements(
        args.out, args.docs, runs_dir=args.runs_dir, executor=executor_from_args(args),
        log=lambda line: print(line, flush=True), **settings)
    print(requirements.study_markdown(summary))
    print(f"wrote {args.out}/{', '.join(requirements.outputs(summary))}")
    return 0
