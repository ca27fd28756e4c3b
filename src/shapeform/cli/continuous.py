"""``shapeform continuous``: trained grid policies run by robots in the plane, against the
actuation noise (``shapeform.continuous``; docs/continuous.md)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
from pathlib import Path

from shapeform.atomic import write_json_atomic, write_text_atomic
from shapeform.cli.common import positive_int, progress_bar
from shapeform.continuous import (
    COLUMNS,
    NOISE_LEVELS,
    WORKS_SLOWDOWN,
    WORKS_SUCCESS,
    Model,
    PolicyStudy,
    check_noise,
    study_policy,
    table_rows,
)
from shapeform.figures.continuous import noise_curves
from shapeform.policy import load_policy, policy_task
from shapeform.studies.reporting import csv_text, markdown_table

DEFAULTS = Model()


def noise_levels(text: str) -> tuple[float, ...]:
    """``--noise``: comma-separated levels (``ShapeformError``, one line, if bad)."""
    return check_noise([p for p in text.split(",") if p.strip()])


def cmd_continuous(args: argparse.Namespace) -> int:
    levels = noise_levels(args.noise)
    model = Model(radius=args.radius, sensing=args.sensing, eps=args.eps, period=args.period,
                  substeps=args.substeps, max_periods=args.max_periods)
    jobs = []
    for spec in args.policy:
        policy = load_policy(spec)
        task = policy_task(policy, args.world, source=spec)
        jobs.append((Path(spec).stem, task, policy))
    studies: list[PolicyStudy] = []
    total = args.episodes * len(levels) * len(jobs)
    with progress_bar(total, "continuous") as bar:
        for label, task, policy in jobs:
            studies.append(study_policy(label, task, policy, model, levels, args.episodes,
                                        args.seed, args.greedy, on_block=bar.update))
            if not args.json:
                print(f"{label}: {task.shape.name} in {task.world.name} done", file=sys.stderr)
    result = {"model": dataclasses.asdict(model), "episodes": args.episodes, "seed": args.seed,
              "noise": list(levels), "policies": [s.as_dict() for s in studies]}
    report = "\n\n".join([
        describe(model, args.episodes, args.seed),
        markdown_table(COLUMNS, table_rows(studies)),
        "\n".join(s.verdict() for s in studies)
        + f"\n(works: at least {100 * WORKS_SUCCESS:.0f} % formed within the cap, in at "
          f"most {WORKS_SLOWDOWN:g}x the grid's mean steps to goal)"])
    print(json.dumps(result) if args.json else report)
    if args.out is not None:
        write_outputs(args.out, result, studies, report,
                      describe(model, args.episodes, args.seed))
        write_text_atomic(args.out / "command.txt", command_line(args, levels) + "\n")
    return 0


def command_line(args: argparse.Namespace, levels: tuple[float, ...]) -> str:
    """The command that reproduces this run (every setting spelt out)."""
    words = ["shapeform", "continuous", "--policy", *args.policy,
             "--noise", ",".join(f"{s:g}" for s in levels), "--episodes", str(args.episodes),
             "--seed", str(args.seed), "--radius", f"{args.radius:g}",
             "--sensing", f"{args.sensing:g}", "--eps", f"{args.eps:g}",
             "--period", f"{args.period:g}",
             "--substeps", str(args.substeps), "--max-periods", str(args.max_periods)]
    words += ["--world", args.world] if args.world is not None else []
    words += ["--greedy"] if args.greedy else []
    return " ".join(shlex.quote(w) for w in [*words, "--out", str(args.out)])


def describe(model: Model, episodes: int, seed: int) -> str:
    return (f"continuous execution: radius {model.radius}, sensing r {model.sensing}, eps "
            f"{model.eps}, period {model.period:g} in {model.substeps} steps, cap "
            f"{model.max_periods} periods; "
            f"{episodes} episodes a level, seed {seed}")


def write_outputs(out: Path, result: dict, studies: list[PolicyStudy], report: str,
                  title: str) -> None:
    """``continuous.json``, ``continuous.csv``, ``continuous.md`` (the report),
    ``continuous.png`` (the figure) in ``out``, each atomically."""
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "continuous.json", result)
    write_text_atomic(out / "continuous.csv", csv_text(COLUMNS, table_rows(studies)))
    write_text_atomic(out / "continuous.md", report + "\n")
    noise_curves(out / "continuous.png", result["policies"], title)


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``continuous``."""
    p = sub.add_parser(
        "continuous", help="run trained grid policies as robots in the plane, against noise",
        description="Robots (discs) in the grid's box in R², at speed at most 1 with "
                    "Gaussian actuation noise, each running a grid policy through a "
                    "lattice controller (the paper's Problem 3.1; docs/continuous.md). "
                    "Reports the success rate and time to goal per noise level, beside "
                    "the grid's.")
    p.add_argument("--policy", required=True, nargs="+", metavar="FILE",
                   help="policy file(s) (.npz), each run in its own world")
    p.add_argument("--world", default=None, metavar="W",
                   help="world to run in (default: each policy's own)")
    p.add_argument("--noise", default=",".join(f"{s:g}" for s in NOISE_LEVELS),
                   metavar="S,S,...", help="actuation noise levels sigma (default: %(default)s)")
    p.add_argument("--episodes", type=positive_int, default=200,
                   help="episodes per policy and level (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--radius", type=float, default=DEFAULTS.radius,
                   help="robot disc radius, cells, below 0.5 (default: %(default)s)")
    p.add_argument("--sensing", type=float, default=DEFAULTS.sensing,
                   help="sensing radius r of paper eq. 2 (default: %(default)s)")
    p.add_argument("--eps", type=float, default=DEFAULTS.eps,
                   help="goal tolerance around each cell centre, below 0.5 "
                        "(default: %(default)s)")
    p.add_argument("--period", type=float, default=DEFAULTS.period,
                   help="a control period (one grid step) in time units; at speed 1 a "
                        "cell takes 1 (default: %(default)s)")
    p.add_argument("--substeps", type=positive_int, default=DEFAULTS.substeps,
                   help="integration steps per control period (default: %(default)s)")
    p.add_argument("--max-periods", type=positive_int, default=DEFAULTS.max_periods,
                   help="cap in control periods (time units) (default: %(default)s)")
    p.add_argument("--greedy", action="store_true",
                   help="act greedily (for HQL policies; default epsilon-greedy)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write the table (.md, .csv), the JSON, the figure and the command")
    p.set_defaults(func=cmd_continuous)

