"""The paper's Table I (and, with --beta, Table II) here: train each row with the default
settings, in one process, within the row's time, and evaluate the best policy on 1,000
random starts.

    python benchmarks/table1.py                       # every row, seed 0
    python benchmarks/table1.py --seeds 0 1 2 --schedule per-agent --tables independent
    python benchmarks/table1.py --rows square4 line4 --beta 0.5   # Table II's other column

Prints the machine, one line per run (steps before and after, wall time, iterations,
simulated steps) and, per row, the mean and worst over seeds. Run folders are kept under
--out (one per row and seed) so any figure can be re-examined or plotted.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe

from shapeform.evaluate import steps_to_goal
from shapeform.learn.config import SCHEDULES, TrainConfig, field_types
from shapeform.learn.run import eval_seed, task_of, train
from shapeform.policy import uniform_policy

ROWS = {  # shape: (world, time limit s, must reach, stretch, paper after, paper time)
    "line2": ("5x5", 30, 5, 4, "8", "1 h"),
    "square4": ("7x7", 300, 20, 12, "36", "24 h"),
    "line4": ("7x7", 300, 15, 9, "35", "24 h"),
    "plus5": ("7x7", 900, 60, 35, "111", "24 h"),
    "ring8": ("5x5", 1800, 100, 25, "4,689", "500 h"),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--schedule", default=None, choices=SCHEDULES)
    parser.add_argument("--tables", default=None, choices=["shared", "independent"],
                        help="one table for all agents or one per agent (default: TrainConfig's)")
    parser.add_argument("--beta", type=float, default=None)
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="other TrainConfig fields to change, e.g. theta_range=5")
    parser.add_argument("--time-scale", type=float, default=1.0,
                        help="multiply every row's time limit (1: the acceptance times)")
    parser.add_argument("--before-episodes", type=int, default=1000,
                        help="random starts for the untrained group's figure")
    parser.add_argument("--out", default="runs/table1", help="folder for the run folders")
    args = parser.parse_args(argv)
    print(describe())
    changes = {}
    if args.schedule:
        changes["schedule"] = args.schedule
    if args.tables:
        changes["shared_policy"] = args.tables == "shared"
    if args.beta is not None:
        changes["beta"] = args.beta
    types = field_types()
    for item in args.set:
        name, _, value = item.partition("=")
        if name not in types:
            parser.error(f"--set: unknown field {name!r}")
        kind = types[name]
        changes[name] = (value.lower() in ("1", "true", "yes")) if kind is bool else kind(value)
    label = "-".join(f"{k}={v}" for k, v in changes.items()) or "defaults"
    print(f"settings: {label} (other fields: TrainConfig defaults)", flush=True)
    results: dict[str, list[dict]] = {}
    for shape in args.rows:
        world, limit, must, stretch, paper, paper_time = ROWS[shape]
        config0 = TrainConfig(shape=shape, world=world, **changes)
        task = task_of(config0)
        before = steps_to_goal(task, uniform_policy(task), args.before_episodes,
                               eval_seed(12345, True), config0.eval_max_steps)
        for seed in args.seeds:
            config = config0.replace(seed=seed, time_limit=limit * args.time_scale)
            out = Path(args.out) / label / f"{shape}-seed{seed}"
            start = time.perf_counter()
            summary = train(config, out)
            total = time.perf_counter() - start
            results.setdefault(shape, []).append(summary)
            verdict = "ok" if summary["steps_to_goal_mean"] <= must else "MISSED"
            print(f"{shape:8s} {world} seed {seed}: before {before.mean:,.1f} "
                  f"({args.before_episodes} starts) -> after {summary['steps_to_goal_mean']:.2f}"
                  f" +- {summary['steps_to_goal_sem']:.2f} ({summary['final_eval_episodes']} "
                  f"starts, {summary['censored']} censored) in {summary['wall_seconds']:.0f} s "
                  f"training ({total:.0f} s with evaluations), {summary['iterations']} "
                  f"iterations, {summary['simulated_steps']:,} simulated steps; must reach "
                  f"<= {must}: {verdict}; stretch <= {stretch}; paper {paper} in {paper_time}",
                  flush=True)
    print()
    print("| shape, world | seeds | after: mean of seeds | worst | training time | must reach |")
    print("|---|---|---|---|---|---|")
    for shape, runs in results.items():
        world, limit, must, *_ = ROWS[shape]
        means = [r["steps_to_goal_mean"] for r in runs]
        print(f"| {shape}, {world} | {len(runs)} | {sum(means) / len(means):.2f} | "
              f"{max(means):.2f} | {limit * args.time_scale:.0f} s | <= {must} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
