"""Combine ``python -m benchmarks optimum`` outputs into one figure per setting.

Usage: ``python docs/optimum/combine.py FILE [FILE ...]`` (the outputs of one setting, e.g.
runs over different seeds). Reads every ``seed N: ...`` line; a seed run twice must agree
on everything but its training seconds (the figures depend only on the budget), else this
stops. Prints each seed's gap above the limit, then how many are within 1 %, the worst and
the mean (of the printed gaps, rounded to 0.01 %), over the seeds found, and how far the
returned policy is above the best iterate of its run at most (the best-policy choice's loss).
"""

import re
import sys

LINE = re.compile(r"seed (\d+): (\d+) iterations, [\d.]+ s, (.*)$")
GAP = re.compile(r"returned \(iteration \d+\) exact ([\d.]+) \(([+-][\d.]+) %\); "
                 r"best iterate ([\d.]+)")


def main(paths: list[str]) -> int:
    seen: dict[int, str] = {}
    for path in paths:
        with open(path, encoding="utf-8") as handle:
            for text in handle:
                match = LINE.search(text)
                if not match:
                    continue
                seed, rest = int(match.group(1)), match.group(2) + " " + match.group(3)
                if seed in seen and seen[seed] != rest:
                    print(f"seed {seed}: runs differ:\n  {seen[seed]}\n  {rest}")
                    return 1
                seen[seed] = rest
    gaps, lost = {}, {}
    for seed in sorted(seen):
        gap = GAP.search(seen[seed])
        gaps[seed] = float(gap.group(2))
        lost[seed] = 100 * (float(gap.group(1)) / float(gap.group(3)) - 1)
        print(f"seed {seed}: {gaps[seed]:+.2f} %")
    met = sum(g <= 1.0 for g in gaps.values())
    print(f"{len(gaps)} seeds ({min(gaps)}-{max(gaps)}): {met} within 1 %; worst "
          f"{max(gaps.values()):+.2f} % (seed {max(gaps, key=gaps.get)}), mean "
          f"{sum(gaps.values()) / len(gaps):+.2f} %; the returned policy at most "
          f"{max(lost.values()):.2f} % above its run's best iterate (seed "
          f"{max(lost, key=lost.get)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
