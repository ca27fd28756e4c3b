"""``shapeform reevaluate``, ``current-policy``, ``replay-curriculum``: a finished
reproduction, run or curriculum, read back."""

from __future__ import annotations

import argparse
from pathlib import Path

from shapeform.atomic import write_text_atomic
from shapeform.cli.common import positive_int
from shapeform.learn.replay import current_policy, replay_curriculum
from shapeform.policy import save_policy
from shapeform.studies.reevaluate import reevaluate


def cmd_reevaluate(args: argparse.Namespace) -> int:
    rows = 0
    outside = 0
    for row in reevaluate(Path(args.root), args.episodes, args.seed):
        rows += 1
        outside += abs(row.z) > 3
        print(row.line(), flush=True)
    print(f"{rows - outside} of {rows} within 3 combined standard errors")
    return 0


def cmd_current_policy(args: argparse.Namespace) -> int:
    policy, iteration = current_policy(Path(args.run))
    save_policy(args.out, policy)
    print(f"wrote {args.out}: iteration {iteration} of {args.run}")
    return 0


def cmd_replay_curriculum(args: argparse.Namespace) -> int:
    text, stages = replay_curriculum(Path(args.folder))
    write_text_atomic(Path(args.out), text)
    print(f"wrote {args.out}: {stages} stages")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``reevaluate``, ``current-policy`` and ``replay-curriculum``."""
    p = sub.add_parser(
        "reevaluate", help="re-evaluate a reproduction's policies on new random starts",
        description="Evaluate every policy of a reproduction's table1.csv on new random "
                    "starts and print each row's difference in combined standard errors (z).")
    p.add_argument("root", help="a reproduction's folder (with table1.csv)")
    p.add_argument("--episodes", type=positive_int, default=2000, help="default 2000")
    p.add_argument("--seed", type=int, default=777, help="default 777")
    p.set_defaults(func=cmd_reevaluate)
    p = sub.add_parser(
        "current-policy", help="write a gradient-ascent run's last iterate as a policy",
        description="Write a gradient-ascent run's current policy (its last iterate, from "
                    "the checkpoint) beside the best one that the run keeps in policy.npz.")
    p.add_argument("run", help="the run folder")
    p.add_argument("out", help="the policy file to write (.npz)")
    p.set_defaults(func=cmd_current_policy)
    p = sub.add_parser(
        "replay-curriculum", help="a curriculum file that replays a finished one exactly",
        description="Write a curriculum file whose stages are a finished curriculum's "
                    "configurations with each stage's wall-clock budget replaced by the "
                    "iterations it did: the same policies, bit for bit, on any machine.")
    p.add_argument("folder", help="a finished train --curriculum folder")
    p.add_argument("out", help="the curriculum file to write (.toml)")
    p.set_defaults(func=cmd_replay_curriculum)
