"""``shapeform reproduce``: every experiment of the paper, one report
(``shapeform.studies.reproduce``). Thin: parse, call the library, print."""

from __future__ import annotations

import argparse
from pathlib import Path

from shapeform.cli.common import add_executor_arguments
from shapeform.studies.reproduce import BUDGETS, reproduce
from shapeform.studies.reproduce_limits import refresh_limits, refresh_peers


def _log(line: str) -> None:
    print(line, flush=True)


def cmd_reproduce(args: argparse.Namespace) -> int:
    if args.refresh_limits or args.refresh_peers:
        if args.refresh_limits:
            refresh_limits(args.out, log=_log)
        if args.refresh_peers:
            refresh_peers(args.out, log=_log)
        return 0
    reproduce(args.out, args.budget, args.backend, args.workers, log=_log)
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``reproduce``."""
    p = sub.add_parser(
        "reproduce", help="run every experiment of the paper and write one report",
        description="Train and evaluate Tables I-II, draw Figs. 1-7 and an animation, run "
                    "the consistency and obstacle comparisons at two training levels, "
                    "section V-C and the ablation, and write DIR/report.md, "
                    "DIR/report.html, DIR/figures/, DIR/table1.csv, DIR/policies/, "
                    "DIR/claims.csv and DIR/config.json. Run again, it reuses the finished "
                    "run folders under DIR/runs (an interrupted run resumes).")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument("--budget", choices=list(BUDGETS), default="smoke",
                   help="smoke: minutes, proves the pipeline; quick: Table I at a tenth of its "
                        "times, 25 minutes on 2 cores with --backend processes --workers 2 "
                        "(docs/reproduction); paper: the full budgets "
                        "(hours; or a Ray cluster with --backend ray). Default: smoke")
    p.add_argument("--refresh-limits", action="store_true",
                   help="recompute the exact limits of the finished reproduction in DIR with "
                        "the current optimiser and rewrite table1.csv, results.json and the "
                        "report from its stored results (nothing is trained)")
    p.add_argument("--refresh-peers", action="store_true",
                   help="read the deep-RL benchmark's committed runs (docs/deeprl/runs) again "
                        "into the finished reproduction in DIR: results.json and the "
                        "report's deep-RL section (nothing is trained)")
    add_executor_arguments(p)
    p.set_defaults(func=cmd_reproduce)
