"""What the deep-RL examples share: their common flags and the evaluation they print.

Each example trains for ``--seconds`` of wall time, then ``report`` measures its network with
``shapeform.evaluate.evaluate_policy`` (the tables' starts, cap, censoring and statistics),
with sampled actions (cap ``--eval-max-steps``) and argmax actions (cap
``--argmax-max-steps``: a deterministic memoryless policy can deadlock).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import torch

from shapeform.evaluate import evaluate_policy
from shapeform.task import Task


def parser_for(doc: str) -> argparse.ArgumentParser:
    """An argument parser with the flags every example takes."""
    torch.set_num_threads(1)  # two threads on a loaded 2-core machine: 10x slower calls
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--shape", default="line2")
    parser.add_argument("--world", default="5x5")
    parser.add_argument("--seconds", type=float, default=90.0, help="training wall time")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-cycles", type=int, default=200, help="training episode cap")
    parser.add_argument("--episodes", type=int, default=2000, help="evaluation episodes")
    parser.add_argument("--eval-seed", type=int, default=1)
    parser.add_argument("--eval-max-steps", type=int, default=10_000,
                        help="evaluation step cap, sampled actions (censored episodes "
                             "count at it)")
    parser.add_argument("--argmax-max-steps", type=int, default=200,
                        help="evaluation step cap, argmax actions (which can deadlock)")
    return parser


def report(task: Task, acting: Callable[[bool], Callable], args: argparse.Namespace) -> None:
    """Print steps to goal of ``acting(deterministic)``, sampled and argmax, on one-hot
    observations."""
    for deterministic in (False, True):
        cap = args.argmax_max_steps if deterministic else args.eval_max_steps
        stats = evaluate_policy(task, acting(deterministic), args.episodes,
                                seed=args.eval_seed, max_steps=cap, observation="onehot")
        print(f"  {'argmax' if deterministic else 'sampled'} actions: steps to goal "
              f"{stats.mean:.3f} +- {stats.sem:.3f} (sem) over {stats.episodes} episodes, "
              f"median {stats.median:g}, censored {stats.censored} at "
              f"{stats.max_steps:,} ({stats.seconds:.1f} s)")
