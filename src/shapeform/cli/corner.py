"""``shapeform corner``: where a policy's final formations lie (corners, walls, elsewhere)."""

from __future__ import annotations

import argparse
import json

from shapeform.cli.common import positive_int, progress_bar
from shapeform.corner import CORNER_MAX_STEPS, DEFAULT_EPISODES, corner_report
from shapeform.policy import load_policy, policy_task


def cmd_corner(args: argparse.Namespace) -> int:
    policy = load_policy(args.policy)
    task = policy_task(policy, args.world, source=str(args.policy))
    with progress_bar(args.episodes, "corner") as bar:
        report = corner_report(task, policy, args.episodes, args.seed, args.max_steps,
                               args.greedy, on_block=bar.update)
    if args.json:
        print(json.dumps(report.as_dict(), indent=2, sort_keys=True))
    else:
        print(report.to_text())
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``corner``."""
    p = sub.add_parser(
        "corner", help="where a policy's final formations lie (corners, walls, elsewhere)",
        description="Run a policy from many random starts and report where the final "
                    "formations lie: each corner, along a wall, elsewhere; and the corner "
                    "the group prefers.")
    p.add_argument("--policy", required=True, metavar="FILE", help="policy file (.npz)")
    p.add_argument("--world", default=None, metavar="W",
                   help="world to play in (default: the policy's own world)")
    p.add_argument("--episodes", type=positive_int, default=DEFAULT_EPISODES, metavar="K",
                   help=f"random starts (default {DEFAULT_EPISODES})")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed (default 0)")
    p.add_argument("--max-steps", type=positive_int, default=CORNER_MAX_STEPS, metavar="T",
                   help=f"step cap per episode (default {CORNER_MAX_STEPS:,})")
    p.add_argument("--greedy", action="store_true",
                   help="act greedily (a Q policy is epsilon-greedy by default)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=cmd_corner)
