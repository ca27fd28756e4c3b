"""Does the learner reach the optimum on every seed: `shapeform train`'s defaults on line2 in
5x5 (issue 25), each returned policy's exact value against the exact limit.

    python -m benchmarks optimum                          # seeds 0-19, 30 s each
    python -m benchmarks optimum --steps 130000000        # a fixed budget instead
    python -m benchmarks optimum --seeds 13 --set anneal_start=0
    python -m benchmarks optimum --steps 130000000 --preset continuation
    python -m benchmarks optimum --steps 130000000 --preset projected   # 20 of 20

Every run is a real ``learn.run.Run`` (the defaults of ``shapeform train``, or a
``--preset``'s values, with ``--set`` changes) in ``--out``; after every iteration the current iterate's exact steps to
goal is solved on the task's chain (outside the run's clock), so each seed's line says both
what the run returned (``select_by``'s choice, exact) and the best iterate it passed
through: a returned policy far above its best iterate lost a better iterate; one whose best
iterate is as far above the limit stalled in a worse local optimum. The limit is
``studies.limits.limit`` (``exact.optimize``'s defaults, cached in ``--out``). A wall-clock
budget depends on the machine's load (the load average is printed); ``--iterations`` or
``--steps`` give the same numbers on any machine.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from benchmarks.machine import describe
from shapeform.exact import build_chain, exact_steps
from shapeform.learn import rundir
from shapeform.learn.config import PRESET_NAMES, TrainConfig, preset
from shapeform.learn.run import Run
from shapeform.policy import load_policy
from shapeform.studies.limits import limit


def traced_run(config: TrainConfig, folder: Path,
               steps: int = 0) -> tuple[dict, float, int, float]:
    """Train ``config`` in ``folder`` (a fresh one), also stopping once it has simulated
    ``steps`` steps (0: no such budget): its summary, the returned policy's exact value,
    and the best iterate's iteration and exact value."""
    if folder.exists():
        shutil.rmtree(folder)
    run = Run.create(config, folder, progress=False)
    chain = build_chain(run.task)
    best, best_iteration = np.inf, 0
    try:
        while run.budget_left():
            row = run.step()
            with threadpool_limits(limits=1):
                value = exact_steps(run.task, run.learner.policy(), chain=chain)
            if value < best:
                best, best_iteration = value, run.iteration
            if steps and row.get("simulated_steps", 0) >= steps:
                break
        summary = run.finish()
    finally:
        run.close()
    with threadpool_limits(limits=1):
        returned = exact_steps(run.task, load_policy(folder / rundir.POLICY), chain=chain)
    return summary, returned, best_iteration, best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", default="line2")
    parser.add_argument("--world", default="5x5")
    parser.add_argument("--seeds", nargs="+", type=int, default=list(range(20)))
    parser.add_argument("--seconds", type=float, default=30.0,
                        help="training time of every run (the run's --time-limit)")
    parser.add_argument("--iterations", type=int, default=0,
                        help="a fixed number of iterations instead of --seconds")
    parser.add_argument("--steps", type=int, default=0,
                        help="a fixed number of simulated steps instead of --seconds (the "
                             "run stops after the iteration that reaches it): the same "
                             "numbers on any machine, at any load")
    parser.add_argument("--within", type=float, default=0.01,
                        help="the target: every returned policy within this fraction of "
                             "the limit (exact)")
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="TrainConfig fields to change (flat names, JSON values)")
    parser.add_argument("--preset", choices=PRESET_NAMES, default="",
                        help="start from this preset's values (learn.config.PRESETS), as "
                             "shapeform train --preset")
    parser.add_argument("--out", default="runs/optimum")
    args = parser.parse_args(argv)
    changes = {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}
    fixed = args.iterations or args.steps
    budget = ({"iterations": args.iterations, "time_limit": 0.0} if fixed
              else {"time_limit": args.seconds})
    what = ", ".join([*([f"{args.iterations} iterations"] if args.iterations else []),
                      *([f"{args.steps:,} simulated steps"] if args.steps else [])]) \
        or f"{args.seconds:g} s"
    print(describe(), flush=True)
    best = limit(args.shape, args.world, True, Path(args.out) / "limits")
    if best is None:
        parser.error(f"{args.shape} in {args.world}: no exact limit (the chain is too big)")
    print(f"{args.shape} in {args.world}: limit {best.value:.5f} (exact.optimize: "
          f"{best.restarts} restarts, bound {best.bound:g}, continuation "
          f"{'on' if best.continuation else 'off'}); budget {what}"
          f"{'; preset ' + args.preset if args.preset else ''}"
          f"{'; ' + ' '.join(args.set) if args.set else ''}", flush=True)
    gaps = []
    for seed in args.seeds:
        fields = {"shape": args.shape, "world": args.world, "seed": seed, **budget, **changes}
        config = (preset(args.preset, **fields) if args.preset
                  else TrainConfig.from_flat(fields))
        folder = Path(args.out) / f"{args.shape}-{args.world}-seed{seed}"
        summary, returned, at, lowest = traced_run(config, folder, args.steps)
        gaps.append(returned / best.value - 1)
        history = rundir.read_history(folder)
        restarts = int(history[-1].get("restarts", 0)) if history else 0
        print(f"  seed {seed}: {summary['iterations']} iterations, "
              f"{summary['wall_seconds']:.1f} s, {summary['simulated_steps']:,} steps, "
              f"{restarts} restarts; returned (iteration {summary['best_iteration']}) exact "
              f"{returned:.4f} ({100 * gaps[-1]:+.2f} %); best iterate {lowest:.4f} "
              f"(iteration {at}, {100 * (lowest / best.value - 1):+.2f} %)", flush=True)
    met = sum(g <= args.within for g in gaps)
    print(f"  {met} of {len(gaps)} within {100 * args.within:g} % of the limit; worst "
          f"{100 * max(gaps):+.2f} %, mean {100 * sum(gaps) / len(gaps):+.2f} %", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
