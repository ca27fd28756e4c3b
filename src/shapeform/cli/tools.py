"""``shapeform reevaluate``, ``current-policy``, ``replay-curriculum``: a finished
reproduction, run or curriculum, read back; ``soften``: a trained table's rows off the
shape's views mixed with the uniform policy (``shapeform.soften``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from shapeform.atomic import write_text_atomic
from shapeform.cli.common import positive_int
from shapeform.learn.replay import current_policy, replay_curriculum
from shapeform.policy import load_policy, policy_task, save_policy
from shapeform.soften import goal_views, soften
from shapeform.studies.reevaluate import reevaluate
from shapeform.task import N_OBS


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


def cmd_soften(args: argparse.Namespace) -> int:
    policy = load_policy(args.policy)
    task = policy_task(policy, args.world, source=str(args.policy))
    softened = soften(policy, task, args.mix, args.goal_mix)
    save_policy(args.out, softened)
    spared = len(goal_views(task))
    print(f"wrote {args.out}: {args.mix:g} of the uniform policy mixed into the "
          f"{N_OBS - spared} rows that are not views of {task.shape.name} in "
          f"{task.world.name}, {args.goal_mix:g} into its {spared} views' rows")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``reevaluate``, ``current-policy``, ``replay-curriculum`` and ``soften``."""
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
    p = sub.add_parser(
        "soften", help="mix the uniform policy into a table's rows off the shape's views",
        description="Write a softmax policy whose rows for the observations that are not "
                    "views of the formed shape (every agent of every placement of the shape "
                    "in the world) are (1 - mix) of the table's and mix of the uniform "
                    "policy's: a group that holds its shape keeps it, and a deadlock "
                    "elsewhere is left (docs/requirements/hold.md).")
    p.add_argument("--policy", type=Path, required=True, help="the softmax policy file")
    p.add_argument("--out", type=Path, required=True, help="the policy file to write (.npz)")
    p.add_argument("--mix", type=float, required=True,
                   help="share of the uniform policy in the rows off the shape's views")
    p.add_argument("--goal-mix", type=float, default=0.0,
                   help="the same for the rows of the shape's views (default 0: unchanged)")
    p.add_argument("--world", default=None,
                   help="the world whose placements give the views (default: the policy's)")
    p.set_defaults(func=cmd_soften)
