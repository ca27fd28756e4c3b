"""A square4 policy against the robustness targets: the empty 7x7 world, every Fig. 6
world at every corner, and 20 held-out random worlds (6x6 to 9x9, not in the training set),
beside the untrained group in each.

    python -m benchmarks robust docs/robust/square4-robust.npz --episodes 1000

Prints the machine, one line per world (the policy's mean, the untrained group's, their
ratio) and the verdict on each target of issue 14: empty 7x7 <= 15; every Fig. 6 world
and corner variant <= 500 and <= 1/10 of the untrained group; the held-out mean <= 200.
"""

from __future__ import annotations

import argparse
import time

from benchmarks.machine import describe
from shapeform.policy import load_policy
from shapeform.studies.robust import (
    HELD_OUT,
    TRAINING,
    VALIDATION,
    evaluate_everywhere,
    fixed_worlds,
    held_out_mean,
    worst_ratio,
)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policy")
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=1_000_000)
    p.add_argument("--worlds", default=TRAINING, help="the training distribution whose "
                   "worlds the held-out random ones avoid")
    p.add_argument("--validation", action="store_true", help="the validation worlds (seed "
                   "2000) instead of the held-out ones, to choose settings on")
    args = p.parse_args(argv)
    print(describe())
    start = time.perf_counter()
    policy = load_policy(args.policy)
    random = VALIDATION if args.validation else HELD_OUT
    mine = evaluate_everywhere(policy, args.episodes, args.seed, args.max_steps, args.worlds,
                               random)
    base = evaluate_everywhere(None, args.episodes, args.seed, args.max_steps, args.worlds,
                               random)
    print(f"{args.policy}: {args.episodes} random starts per world, seed {args.seed}, cap "
          f"{args.max_steps:,}; random worlds: {random.spec()}"
          + (" (validation, not the held-out ones)" if args.validation else " (held out)"))
    print(f"{'world':<22} {'policy':>10} {'censored':>8} {'untrained':>10} {'ratio':>7}")
    for a, b in zip(mine, base):
        print(f"{a['world']:<22} {a['mean']:>10.1f} {a['censored']:>8} {b['mean']:>10.1f} "
              f"{a['mean'] / b['mean']:>7.4f}")
    empty = mine[0]["mean"]
    worst = max(a["mean"] for a in mine[1:len(fixed_worlds())])
    ratio = worst_ratio(mine, base)
    held = held_out_mean(mine)
    print(f"empty 7x7: {empty:.2f} (target <= 15, stretch <= 10): "
          f"{'met' if empty <= 15 else 'missed'}")
    print(f"worst Fig. 6 world or corner variant: {worst:.1f} (target <= 500, stretch <= 50), "
          f"worst ratio to untrained {ratio:.4f} (target <= 0.1): "
          f"{'met' if worst <= 500 and ratio <= 0.1 else 'missed'}")
    kind = "validation" if args.validation else "held-out"
    print(f"{kind} random worlds, mean of 20 means: {held:.1f} (target <= 200, stretch "
          f"<= 50): {'met' if held <= 200 else 'missed'}")
    print(f"({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
