"""Tables of the run folders that ``benchmarks/table1.py`` wrote: per row of Table I and
per setting, the steps to goal after training of every seed, their mean and worst, the
longest training time (the time limit is checked between iterations, so a long iteration
overruns it), and how soon each seed's per-iteration evaluation (its 200 starts) first
reached the row's stretch target.

    python benchmarks/table1_report.py runs/grid runs/table1-full

Each ROOT holds one folder per setting (``defaults``, ``schedule=joint-...``), each with
one run folder per row and seed (``square4-seed0``); only finished runs (with a
``summary.json``) are counted. The setting is described from the runs' own
``config.json``, so a table cannot name settings its runs did not have. Prints markdown.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from table1 import ROWS

from shapeform.learn.run import CONFIG, HISTORY, SUMMARY, read_history


def setting_of(config: dict) -> str:
    """A run's learner settings in words: schedule, tables, beta (and CRN when off)."""
    words = [config["schedule"], "shared" if config["shared_policy"] else "independent",
             f"beta {config['beta']:g}"]
    if not config["crn"]:
        words.append("no CRN")
    return ", ".join(words)


def first_reached(history: list[dict[str, float]], threshold: float) -> float:
    """Training seconds at the first iteration whose evaluation was <= threshold (nan:
    never)."""
    for row in history:
        if row.get("eval_steps_mean", math.nan) <= threshold:
            return row["wall_seconds"]
    return math.nan


def collect(roots: list[Path]) -> dict[tuple[str, str, float], list[dict]]:
    """Finished runs grouped by (row, setting, time limit), seeds in order."""
    groups: dict[tuple[str, str, float], list[dict]] = {}
    for root in roots:
        for summary_path in sorted(root.glob(f"*/*/{SUMMARY}")):
            folder = summary_path.parent
            config = json.loads((folder / CONFIG).read_text())
            summary = json.loads(summary_path.read_text())
            if config["shape"] not in ROWS:
                continue
            stretch = ROWS[config["shape"]][3]
            run = {"seed": config["seed"], "after": summary["steps_to_goal_mean"],
                   "censored": summary["censored"], "trained": summary["wall_seconds"],
                   "to_stretch": first_reached(read_history(folder / HISTORY), stretch)}
            key = (config["shape"], setting_of(config), config["time_limit"])
            groups.setdefault(key, []).append(run)
    for runs in groups.values():
        runs.sort(key=lambda r: r["seed"])
    return groups


def seconds(x: float) -> str:
    return "never" if math.isnan(x) else f"{x:.0f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+", type=Path, help="folders given to table1.py --out")
    args = parser.parse_args(argv)
    groups = collect(args.roots)
    if not groups:
        print("no finished runs under " + " ".join(map(str, args.roots)), file=sys.stderr)
        return 2
    print("| row | settings | time limit | longest run | seeds | after, per seed | mean | worst "
          "| s to stretch, per seed |")
    print("|---|---|---|---|---|---|---|---|---|")
    order = list(ROWS)
    for (shape, setting, limit), runs in sorted(
            groups.items(), key=lambda kv: (order.index(kv[0][0]), kv[0][2], kv[0][1])):
        world, _, must, stretch, *_ = ROWS[shape]
        afters = [r["after"] for r in runs]
        censored = sum(r["censored"] for r in runs)
        note = f" ({censored} censored)" if censored else ""
        longest = max(r["trained"] for r in runs)
        print(f"| {shape} {world} (<= {must}, stretch {stretch}) | {setting} | {limit:g} s "
              f"| {longest:.0f} s | {' '.join(str(r['seed']) for r in runs)} "
              f"| {' / '.join(f'{a:.2f}' for a in afters)}{note} "
              f"| {sum(afters) / len(afters):.2f} | {max(afters):.2f} "
              f"| {' / '.join(seconds(r['to_stretch']) for r in runs)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
