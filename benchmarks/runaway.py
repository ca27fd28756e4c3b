"""What GSEARCH sees when the paper's Algorithm 1 runs away (issue 21).

Trains line4 in 7x7 with one reading of Algorithm 1 (``benchmarks/fidelity_grid.py``'s
readings; A is the ablation's first row before issue 21, F the ``paper`` preset) and prints,
for every iteration, the training steps per goal, the largest parameter change of the
step, the largest parameter, and for every agent's line search each probe as
``s:p/eps`` (``s`` the multiple of the direction, ``p = grad . d``, ``eps`` the sign test's
threshold), the step chosen and the caps that fired.

    python -m benchmarks runaway --reading A --seed 1 --iterations 12
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from benchmarks.fidelity_grid import READINGS, config_of
from shapeform.learn import ascent
from shapeform.learn.ascent import MaGradAscent
from shapeform.learn.gsearch import SearchResult
from shapeform.learn.run import task_of


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reading", default="A", choices=tuple(READINGS))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=12)
    args = parser.parse_args(argv)
    config = config_of(args.reading, "line4", args.seed).replace(iterations=args.iterations)
    learner = MaGradAscent(task_of(config), config)
    searches: list[SearchResult] = []
    original = ascent.gsearch

    def recording(*a, **k) -> SearchResult:
        result = original(*a, **k)
        searches.append(result)
        return result

    ascent.gsearch = recording
    print(f"reading {args.reading}: {READINGS[args.reading][0]}; seed {args.seed}")
    for _ in range(args.iterations):
        searches.clear()
        row = learner.iterate()
        print(f"iteration {int(learner.iteration)}: training steps per goal "
              f"{row['train_steps_per_goal']:.4g}, step length {row['step_length']:.3g}, "
              f"largest |theta| {np.abs(learner.theta).max():.3g}")
        for agent, r in enumerate(searches):
            probes = " ".join(f"{p.step:.3g}:{p.p:+.2e}/{p.eps:.1e}" for p in r.probes)
            print(f"    agent {agent}: {probes} -> s = {r.step:.3g}"
                  + (f" ({', '.join(r.fired)} cap)" if r.fired else ""))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
