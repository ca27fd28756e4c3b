"""``shapeform shapes|worlds|eval|show``: the built-ins, and a policy run from random starts."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from shapeform.cli.common import (
    add_executor_arguments,
    add_perturbation_arguments,
    add_task_arguments,
    executor_from_args,
    format_stats,
    perturbations_from_args,
    positive_int,
    progress_bar,
    task_and_policy,
)
from shapeform.env import draw_frame
from shapeform.episode import record_episode
from shapeform.errors import ShapeformError
from shapeform.evaluate import DEFAULT_MAX_STEPS, HeldFormations, steps_to_goal, steps_to_hold
from shapeform.figures import episodes as figures
from shapeform.task import make_world_set_task
from shapeform.world import OBSTACLE_WORLDS, PAPER_WORLDS, SHAPES, load_shape, load_world
from shapeform.worldset import load_world_set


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
    noise = perturbations_from_args(args)
    task, policy = task_and_policy(args)
    if args.worlds:
        worlds = load_world_set(args.worlds, task.shape, training=False)
        task = make_world_set_task(worlds, task.shape, task.symmetric, name=args.worlds)
        args.world = f"{args.worlds} ({len(worlds)} worlds)"
    held: HeldFormations | None = None
    task = task.perturbed(noise)
    trained = policy.perturbations if policy is not None else None
    with executor_from_args(args) as executor, progress_bar(args.episodes, "eval") as bar:
        if args.hold > 0:
            held = steps_to_hold(task, policy, args.episodes, args.seed, args.hold,
                                 args.max_steps, greedy=args.greedy, on_block=bar.update,
                                 executor=executor)
            stats = held.steps
        else:
            stats = steps_to_goal(task, policy, args.episodes, args.seed, args.max_steps,
                                  greedy=args.greedy, on_block=bar.update, executor=executor)
    if args.json:
        result = stats.as_dict() if held is None else held.as_dict()
        result.update(shape=args.shape, world=args.world, policy=args.policy, seed=args.seed,
                      perturbations=noise.as_dict(),
                      trained_with=None if trained is None else trained.as_dict())
        if policy is not None:
            result.update(off_goal_mix=policy.off_goal_mix, goal_mix=policy.goal_mix)
        print(json.dumps(result))
    else:
        print(f"{args.shape} in {args.world}, policy {args.policy}, seed {args.seed}")
        if trained is not None:
            print(f"trained with perturbations: {trained.label()}")
        if policy is not None and (policy.off_goal_mix or policy.goal_mix):
            print(f"softened: {policy.off_goal_mix:g} uniform off the shape's views, "
                  f"{policy.goal_mix:g} on them")
        print(f"evaluated with perturbations: {noise.label()}")
        print(format_stats(stats) if held is None else format_held(held))
    return 0


def format_held(held: HeldFormations) -> str:
    """``format_stats`` of the steps to a held formation, and the share that held."""
    text = format_stats(held.steps).replace(
        "steps to goal over", f"steps to a formation held for {held.hold} steps over", 1)
    share = (f"{100 * held.share_held:.1f} %" if held.formations else "none formed")
    return (f"{text}\nfirst formations that held for {held.hold} steps: "
            f"{held.first_held} of {held.formations} ({share})")


def cmd_show(args: argparse.Namespace) -> int:
    if args.out is not None and args.out.suffix not in figures.ANIMATION_SUFFIXES:
        raise ShapeformError(f"{args.out}: --out writes an animation, .gif or .mp4")
    noise = perturbations_from_args(args)
    task, policy = task_and_policy(args)
    task = task.perturbed(noise)
    episode = record_episode(task, policy, args.seed, args.max_steps, args.greedy)
    if args.out is not None:
        figures.animate_episode(args.out, task, episode, args.fps)
        print(f"wrote {args.out}: {episode.steps + 1} frames, "
              + (f"shape formed after {episode.steps} steps" if episode.reached
                 else f"shape not formed within {args.max_steps} steps"))
        return 0
    for t in range(episode.steps + 1):
        print(f"t = {t}")
        print(draw_frame(task.world, episode.frame(t)))
        print()
    print(f"shape formed after {episode.steps} steps" if episode.reached
          else f"shape not formed within {args.max_steps} steps")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``shapes``, ``worlds``, ``eval`` and ``show``."""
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
    p.add_argument("--hold", type=int, default=0, metavar="H",
                   help="count an episode done when the shape has held for H steps (a goal "
                        "at H+1 consecutive times): report the steps to a held formation "
                        "(the step it appeared) and the share of first formations that "
                        "held (0: steps to goal); a group that never holds runs to the cap, so "
                        "give a --max-steps")
    p.add_argument("--worlds", default="", metavar="SPEC",
                   help="evaluate over a world set instead, a world drawn for every start "
                        "(as train --worlds: random:KEY=VALUE,..., a folder or a comma list; "
                        "here held-out worlds may be named, and a random set may draw "
                        "them)")
    add_perturbation_arguments(p, "the evaluation")
    add_executor_arguments(p)
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("show", help="print one episode as ASCII frames, or animate it")
    add_task_arguments(p)
    p.add_argument("--max-steps", type=positive_int, default=200, help="step cap")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="write the episode as an animation instead (.gif; .mp4 needs "
                        "ffmpeg), each frame with the agents' chosen actions")
    p.add_argument("--fps", type=positive_int, default=4, help="animation frames per second")
    add_perturbation_arguments(p, "the episode")
    p.set_defaults(func=cmd_show)
