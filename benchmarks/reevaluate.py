"""Re-evaluate every policy of a reproduction on new random starts, against its
``table1.csv`` row: the difference in combined standard errors (``z``).

    python benchmarks/reevaluate.py docs/reproduction [--episodes 2000] [--seed 777]
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

from machine import describe

from shapeform.evaluate import steps_to_goal
from shapeform.policy import load_policy, policy_task


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", help="a reproduction's folder (with table1.csv)")
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=777)
    args = parser.parse_args(argv)
    root = Path(args.root)
    if not (root / "table1.csv").is_file():
        parser.error(f"{root}: no table1.csv (give a reproduction's folder)")
    print(describe(), flush=True)
    outside = 0
    with open(root / "table1.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    for r in rows:
        policy = load_policy(root / r["policy"])
        new = steps_to_goal(policy_task(policy), policy, args.episodes, args.seed,
                            int(r["max_steps"]))
        old, old_sem = float(r["after_mean"]), float(r["after_sem"])
        z = (new.mean - old) / math.hypot(new.sem, old_sem)
        outside += abs(z) > 3
        print(f"{r['policy']:36s} table {old:.3f} +- {old_sem:.3f}; {args.episodes} new "
              f"starts {new.mean:.3f} +- {new.sem:.3f}; z {z:+.2f}", flush=True)
    print(f"{len(rows) - outside} of {len(rows)} within 3 combined standard errors")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
