"""What GSEARCH sees when the paper's Algorithm 1 runs away (issue 21).

Trains line4 in 7x7 with one reading of Algorithm 1 (``benchmarks/fidelity_grid.py``'s
readings; A is the ablation's first row before issue 21, N the ``paper`` preset) and prints,
for every iteration, the training steps per goal, the largest parameter change of the
step, the largest parameter, and for every agent's line search each probe as
``s:p/eps`` (``s`` the multiple of the direction, ``p = grad . d``, ``eps`` the sign test's
threshold), the step chosen and the caps that fired.

    python -m benchmarks runaway --reading A --seed 1 --iterations 12

With ``--evaluate EPISODES`` it also evaluates the policy after every iteration on
``EPISODES`` fixed random starts (step cap 200,000, the grid's) and prints the mean, median,
99th percentile and longest episode, how many episodes took over 1,000 and over 10,000
steps, and the smallest action probability of the tables: an excursion of the grid's
100-start evaluation shows here as a tail of long episodes (a near-deadlock that a few
starts fall into), or not.

    python -m benchmarks runaway --reading M --seed 2 --iterations 11 --evaluate 2000
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from benchmarks.fidelity_grid import READINGS, config_of
from shapeform.evaluate import iter_episode_steps
from shapeform.learn import ascent
from shapeform.learn.ascent import MaGradAscent
from shapeform.learn.gsearch import SearchResult
from shapeform.learn.run import task_of

TAIL_SEED = 777
"""The evaluation starts of ``--evaluate`` (the same at every iteration)."""
TAIL_CAP = 200_000


def tail(task, policy, episodes: int) -> str:
    """One line: the policy's steps to goal on ``episodes`` fixed starts, and its tail."""
    raw = np.concatenate(list(iter_episode_steps(task, policy, episodes, TAIL_SEED, TAIL_CAP)))
    steps = np.where(raw < 0, -1 - raw, raw)
    p = policy.probabilities()
    return (f"evaluation on {episodes} starts: mean {steps.mean():.1f}, median "
            f"{np.median(steps):.0f}, p99 {np.percentile(steps, 99):.0f}, longest "
            f"{steps.max()}, censored {int((raw < 0).sum())}, over 1,000 steps "
            f"{int((steps > 1000).sum())}, over 10,000 {int((steps > 10_000).sum())}; "
            f"smallest probability {p.min():.1e}, share under 1e-3 {(p < 1e-3).mean():.4f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reading", default="A", choices=tuple(READINGS))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=12)
    parser.add_argument("--evaluate", type=int, default=0, metavar="EPISODES")
    args = parser.parse_args(argv)
    config = config_of(args.reading, "line4", args.seed).replace(iterations=args.iterations)
    task = task_of(config)
    learner = MaGradAscent(task, config)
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
        if args.evaluate:
            print("    " + tail(task, learner.policy(), args.evaluate))
        for agent, r in enumerate(searches):
            probes = " ".join(f"{p.step:.3g}:{p.p:+.2e}/{p.eps:.1e}" for p in r.probes)
            print(f"    agent {agent}: {probes} -> s = {r.step:.3g}"
                  + (f" ({', '.join(r.fired)} cap)" if r.fired else ""))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
