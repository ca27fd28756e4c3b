"""Large groups' policies against issues 13's and 24's targets, and a curriculum's stages.

    python -m benchmarks large_groups docs/large-groups/square16-6x6.npz \\
        docs/large-groups/square16-8x8.npz [--curriculum DIR] [--episodes 1000]

For each policy file: the mean steps to the goal (the exact 4x4 square) from
``--episodes`` uniformly random starts in the policy's own world (seed ``--seed``, episodes
capped at ``--max-steps`` and counted at the cap if censored), with the standard error,
median, 90th percentile and the censored count, and the verdict on the world's targets:
6x6 <= 100 (stretch 40), 8x8 <= 2,000 (stretch 100), 14x14 stretch <= 5,000 (the
32-agent stretch has no number: any density below 50 %, printed); issue 24's 18x18 <= 150
(25 agents), 28x28 <= 1,000 (stretch 300; 64 agents), 35x35 stretch <= 3,000, 20x20 <= 500
(the 32-agent rectangle). With
``--curriculum DIR`` (a ``train --curriculum`` folder) it also prints the stages: each
stage's world, options, result, training seconds and the running total. With ``--bound
N``, also the centralised lower bound (``shapeform.lower_bound``: the expected steps of a
planner that knows every position, over ``N`` random starts, seed ``--seed``) and the
policy's mean over it.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from benchmarks.machine import describe
from shapeform.evaluate import steps_to_goal
from shapeform.lower_bound import expected_bound
from shapeform.policy import load_policy
from shapeform.task import make_task
from shapeform.world import parse_shape, parse_world

TARGETS = {"6x6": (100.0, 40.0), "8x8": (2000.0, 100.0), "14x14": (None, 5000.0),
           "18x18": (150.0, None), "28x28": (1000.0, 300.0), "35x35": (None, 3000.0),
           "20x20": (500.0, None)}
"""World: (must reach, stretch) mean steps to the goal from 1,000 random starts (issue 13's
16-agent worlds; issue 24's square25 in 18x18, square64 in 28x28, square100 in 35x35 and
rect32 in 20x20)."""


def verdict(world: str, mean: float) -> str:
    must, stretch = TARGETS.get(world, (None, None))
    parts = []
    if must is not None:
        parts.append(f"must reach <= {must:,.0f}: {'met' if mean <= must else 'NOT met'}")
    if stretch is not None:
        parts.append(f"stretch <= {stretch:,.0f}: {'met' if mean <= stretch else 'not met'}")
    return "; ".join(parts) or "no target"


def print_stages(folder: Path) -> None:
    with open(folder / "stages.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    print(f"\ncurriculum {folder}: {len(rows)} stages (training seconds; the per-iteration "
          "evaluations come on top)")
    print(f"{'stage':<18} {'world':>6} {'slack':>5} {'near':>4} {'mean':>10} {'censored':>8} "
          f"{'iters':>6} {'seconds':>8} {'total':>8}")
    for r in rows:
        print(f"{r['stage']:<18} {r['world']:>6} {r.get('goal_slack', '?'):>5} {r['near_goal']:>4} "
              f"{float(r['steps_to_goal_mean']):>10.1f} {r['censored']:>8} "
              f"{r['iterations']:>6} {float(r['wall_seconds']):>8.1f} "
              f"{float(r['total_wall_seconds']):>8.1f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policies", nargs="+")
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=1_000_000)
    p.add_argument("--curriculum", default="", help="a train --curriculum folder")
    p.add_argument("--bound", type=int, default=0, help="random starts for the centralised "
                   "lower bound (0: none)")
    args = p.parse_args(argv)
    print(describe(), flush=True)
    for path in args.policies:
        policy = load_policy(path)
        world = parse_world(policy.world_ascii, source=path)
        task = make_task(world, parse_shape(policy.shape_ascii, source=path))
        result = steps_to_goal(task, policy, args.episodes, args.seed, args.max_steps)
        density = task.n_agents / world.n_free
        print(f"{path} ({task.n_agents} agents, world {policy.world_name}, density "
              f"{100 * density:.0f} %): mean "
              f"{result.mean:,.1f} +- {result.sem:,.1f}, median {result.median:,.1f}, p90 "
              f"{result.p90:,.1f}, censored {result.censored} of {result.episodes} at "
              f"{args.max_steps:,} ({result.seconds:.1f} s; seed {args.seed}); "
              f"{verdict(policy.world_name, result.mean)}", flush=True)
        if args.bound:
            shape = parse_shape(policy.shape_ascii, source=path)
            bound, sem = expected_bound(world, shape, args.bound, args.seed)
            print(f"  centralised lower bound ({args.bound:,} random starts): {bound:.2f} +- "
                  f"{sem:.2f} steps; the policy's mean / bound = {result.mean / bound:.2f}",
                  flush=True)
    if args.curriculum:
        print_stages(Path(args.curriculum))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
