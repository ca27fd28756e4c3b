"""How far from the best possible the learner stops: every task whose exact limit
(``shapeform exact --optimize``) can be computed here, several seeds, the learner's defaults
within a time limit, each result evaluated independently on fresh starts.

    python -m benchmarks gap                         # all tasks, seeds 0-4
    python -m benchmarks gap --tasks line2:5x5 --seeds 0 1 2 3 4 --seconds 30

Prints the machine, one line per run (after training: mean of ``--episodes`` new starts,
and the trained policy's exact value), and per task the limit (best memoryless policy,
shared table, ``studies.limits``) with every seed's distance above it. Run folders and the
limits go under ``--out`` (a finished run is reused).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from threadpoolctl import threadpool_limits

from benchmarks.machine import describe
from shapeform.evaluate import steps_to_goal
from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend_from
from shapeform.learn import rundir
from shapeform.learn.config import ONE_CHAIN, TrainConfig
from shapeform.learn.run import ensure_trained, task_of
from shapeform.policy import load_policy
from shapeform.studies.limits import limit

TASKS = {  # name: (shape file or name, world, seconds of training)
    "line2:3x3": ("line2", "3x3", 10),
    "line2:5x5": ("line2", "5x5", 30),
    "ltromino:4x4": ("benchmarks/shapes/ltromino.txt", "4x4", 60),
    "square4:3x3": ("square4", "3x3", 120),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--seconds", type=float, default=None,
                        help="training time of every run (default: the task's own)")
    parser.add_argument("--episodes", type=int, default=2000,
                        help="fresh random starts of the independent evaluation")
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="TrainConfig fields to change (flat names, JSON values)")
    parser.add_argument("--basin", action="store_true",
                        help="also descend the exact value from each learned policy: the "
                             "optimum of the basin it is in (not converged, or a worse basin)")
    parser.add_argument("--out", default="runs/gap")
    args = parser.parse_args(argv)
    changes = {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}
    print(describe(), flush=True)
    for name in args.tasks:
        shape, world, seconds = TASKS[name]
        best = limit(shape, world, True, Path(args.out) / "limits")
        print(f"{name}: limit {best.value:.4f} (shared table, {best.restarts} restarts; "
              f"median {best.median:.4f}, worst {best.worst:.4f})", flush=True)
        gaps = []
        for seed in args.seeds:
            config = TrainConfig.from_flat({
                "shape": shape, "world": world, "seed": seed,
                "time_limit": args.seconds or seconds, **ONE_CHAIN, **changes})
            folder = Path(args.out) / f"{name.replace(':', '-')}-seed{seed}"
            summary = ensure_trained(config, folder)
            task = task_of(config)
            policy = load_policy(folder / rundir.POLICY)
            fresh = steps_to_goal(task, policy, args.episodes, seed=900_000 + seed)
            with threadpool_limits(limits=1):
                chain = build_chain(task)
                exact = exact_steps(task, policy, chain=chain)
                basin = descend_from(chain, policy)[1] if args.basin else None
            gaps.append(exact / best.value - 1)
            more = (f"; its basin's optimum {basin:.4f} ({100 * (basin / best.value - 1):+.1f} %)"
                    if basin is not None else "")
            print(f"  seed {seed}: {summary['iterations']} iterations, "
                  f"{summary['wall_seconds']:.1f} s; fresh {args.episodes} starts "
                  f"{fresh.mean:.4f} +- {fresh.sem:.4f}; exact {exact:.4f} "
                  f"({100 * gaps[-1]:+.1f} % above the limit){more}", flush=True)
        print(f"  worst {100 * max(gaps):+.1f} %, mean {100 * sum(gaps) / len(gaps):+.1f} %",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
