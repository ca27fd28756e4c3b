"""Which reading of the paper's Algorithm 1 reproduces its Fig. 2 (issue 21).

Every reading is the paper's algorithm with the open constants set one way (reading A is
the ablation's first row as it ran before issue 21, reading N the ``paper`` preset): where GSEARCH's
first step starts and what it measures, the sign test's eps, the step cap, ``T``, the CG
rule and what the estimate after an agent's line search refreshes. Each reading trains
line4 in 7x7 (30 iterations), ring8 in 5x5 (20) or square4 in 7x7 (10) for every seed;
the per-iteration evaluations are written to ``OUT/grid.csv`` (one row per reading, task,
seed and iteration) and drawn against the values read off the paper's Fig. 2.

    python -m benchmarks fidelity_grid --task line4 --readings A,B,C --seeds 0,1,2 \
        --out benchmarks/fidelity --workers 2
    python -m benchmarks fidelity_grid --plot benchmarks/fidelity

Run folders: ``OUT/runs/<task>/<reading>-seed<seed>`` (reused, resumed).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from shapeform.learn import rundir
from shapeform.learn.config import PAPER, TrainConfig
from shapeform.learn.run import train_job
from shapeform.parallel import make_executor

TASKS = {"line4": ("7x7", 30), "ring8": ("5x5", 20), "square4": ("7x7", 10)}
"""Task -> (world, iterations): Fig. 2's two curves and Fig. 5's training."""
PAPER_FIG2 = {"line4": ((0, 1e4), (30, 25.0)), "ring8": ((0, 1e5), (20, 5e3))}
"""Fig. 2's ends, read off the paper's plot (../shared/paper/README.md): (iteration,
steps to goal) at the start and at the end (the plot is log scale and falls steadily)."""
PAPER_FIG5_MEDIAN = 30.0
"""Fig. 5's gradient-ascent group medians, about 30 (read off the paper's plot)."""
EVAL = {"eval_episodes": 100, "eval_budget": 1_000_000, "eval_max_steps": 200_000,
        "final_eval_episodes": 200}
"""The grid's evaluations (smaller than the defaults: a deadlocked group costs its cap)."""
_FREE = {"step_reuse": False}
READINGS: dict[str, tuple[str, dict[str, Any]]] = {
    "A": ("as the ablation ran it: s0 = the last step, largest change; eps 1 s.e.",
          {"step_reuse": True}),
    "B": ("s0 = 1 (largest change) at every search", _FREE),
    "C": ("s0 = 0.01 raw direction at every search (Baxter & Bartlett)",
          {**_FREE, "step_unit": "raw", "step0": 0.01, "step_min": 1e-12, "step_max": 1e12}),
    "D": ("B, pure signs (eps 0)", {**_FREE, "sign_z": 0.0}),
    "E": ("B, step capped at 8 (largest change)", {**_FREE, "step_max": 8.0}),
    "F": ("B, every agent's g, h refreshed after each search", {**_FREE, "refresh": "all"}),
    "G": ("B, steepest ascent (no CG)", {**_FREE, "cg_rule": "steepest"}),
    "H": ("B, T = 100,000", {**_FREE, "estimate_steps": 100_000}),
    "I": ("B, T = 1,000,000", {**_FREE, "estimate_steps": 1_000_000}),
    "J": ("B, bracket cap 8", {**_FREE, "max_brackets": 8}),
    "K": ("A, step capped at 8 (largest change)", {"step_reuse": True, "step_max": 8.0}),
    "L": ("B, eps 2 s.e.", {**_FREE, "sign_z": 2.0}),
    "M": ("F, eps 2 s.e. (the paper preset before)", {**_FREE, "refresh": "all",
                                                       "sign_z": 2.0}),
    "N": ("M, eps 3 s.e. (= the paper preset)", {**_FREE, "refresh": "all", "sign_z": 3.0}),
    "O": ("M, bracket cap 8", {**_FREE, "refresh": "all", "sign_z": 2.0, "max_brackets": 8}),
    "P": ("M, T = 1,000,000", {**_FREE, "refresh": "all", "sign_z": 2.0,
                               "estimate_steps": 1_000_000}),
}
"""Reading -> (what it sets, its flat changes to ``PAPER_ALGORITHM``)."""
COLUMNS = ("reading", "task", "seed", "iteration", "eval_steps_mean", "eval_censored",
           "best_steps_mean", "step_length", "simulated_steps", "cap_s_max", "cap_bracket",
           "line_search_probes", "final_mean", "final_median", "final_censored")


BASE = {**PAPER, "step_reuse": False, "refresh": "own", "sign_z": 1.0}
"""Reading B, from which the others differ: the paper preset (``learn.config.PAPER``) but
for what an agent's estimate refreshes and the sign test's eps (the preset's ``refresh
all`` and eps of 3 standard errors are reading N)."""


def config_of(reading: str, task: str, seed: int) -> TrainConfig:
    world, iterations = TASKS[task]
    flat = {**BASE, **READINGS[reading][1], **EVAL, "shape": task, "world": world,
            "seed": seed, "iterations": iterations}
    return TrainConfig.from_flat(flat, f"reading {reading}")


def run(out: Path, task: str, readings: list[str], seeds: list[int], workers: int) -> None:
    jobs = [(config_of(r, task, s), str(out / "runs" / task / f"{r}-seed{s}"))
            for r in readings for s in seeds]

    def report(i: int, result: tuple[dict[str, Any], float]) -> None:
        folder = jobs[i][1]
        print(f"{folder}: {result[0]['steps_to_goal_mean']:.4g} after "
              f"{result[0]['iterations']} iterations ({result[1]:.0f} s)", flush=True)

    with make_executor("processes" if workers > 1 else "serial", workers) as executor:
        executor.map(train_job, jobs, on_result=report)
    collect(out)


def collect(out: Path, keep: Path | None = None) -> list[dict[str, Any]]:
    """Every finished run under ``OUT/runs`` as rows of ``OUT/grid.csv``; with ``keep``
    (an earlier ``grid.csv``), also its rows of every (reading, task, seed) that has no
    finished run here (a grid grown over sessions whose old run folders are gone)."""
    rows = []
    for folder in sorted((out / "runs").glob("*/*-seed*")):
        if not rundir.is_finished(folder):
            continue
        reading, seed = folder.name.split("-seed")
        summary = rundir.read_summary(folder)
        for h in rundir.read_history(folder):
            rows.append({"reading": reading, "task": folder.parent.name, "seed": int(seed),
                         **{k: h.get(k, math.nan) for k in COLUMNS[3:12]},
                         "final_mean": summary["steps_to_goal_mean"],
                         "final_median": summary["steps_to_goal_median"],
                         "final_censored": summary["censored"]})
    if keep is not None:
        have = {(r["reading"], r["task"], str(r["seed"])) for r in rows}
        with open(keep, encoding="utf-8", newline="") as handle:
            rows += [r for r in csv.DictReader(handle)
                     if (r["reading"], r["task"], r["seed"]) not in have]
        rows.sort(key=lambda r: (r["reading"], r["task"], int(r["seed"]),
                                 float(r["iteration"])))
    tmp = out / "grid.csv.tmp"
    with open(tmp, "w", encoding="utf-8", newline="") as handle:
        writer = csv.DictWriter(handle, COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(out / "grid.csv")
    return rows


def verdicts(rows: list[dict[str, Any]]) -> list[str]:
    """Per reading and task (markdown): each seed's last per-iteration evaluation and their
    median; the median of the seeds' final evaluations (the best policy on fresh starts) and
    of their medians (Fig. 5's statistic); and how many seeds ran away (an evaluation after
    iteration 5 over 10x the seed's best so far)."""
    lines = [("| reading | task | seeds | last evaluation per seed | median of last | "
             "median of final means | median of final medians | runaway seeds |"),
             "|---|---|---|---|---|---|---|---|"]
    keys = sorted({(r["reading"], r["task"]) for r in rows})
    for reading, task in keys:
        mine = [r for r in rows if r["reading"] == reading and r["task"] == task]
        seeds = sorted({int(r["seed"]) for r in mine})
        last, finals, medians, runaway = [], [], [], 0
        for s in seeds:
            curve = sorted((r for r in mine if int(r["seed"]) == s),
                           key=lambda r: int(float(r["iteration"])))
            values = [float(r["eval_steps_mean"]) for r in curve]
            last.append(values[-1])
            finals.append(float(curve[-1]["final_mean"]))
            medians.append(float(curve[-1]["final_median"]))
            best = np.minimum.accumulate(values)
            runaway += any(v > 10 * b for v, b, r in zip(values, best, curve)
                           if float(r["iteration"]) > 5)
        lines.append(f"| {reading} | {task} | {len(seeds)} | "
                     f"{', '.join(f'{v:.4g}' for v in last)} | {np.median(last):.4g} | "
                     f"{np.median(finals):.4g} | {np.median(medians):.4g} | {runaway} |")
    return lines


def plot(out: Path) -> None:
    """``OUT/grid.png``: every reading's per-iteration evaluation (median over seeds, the
    seeds faint) against Fig. 2's readings, one panel per task."""
    from shapeform.figures import pyplot, save_figure

    plt = pyplot()

    with open(out / "grid.csv", encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    tasks = [t for t in TASKS if any(r["task"] == t for r in rows)]
    fig, axes = plt.subplots(1, len(tasks), figsize=(5.2 * len(tasks), 4.4), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        mine = [r for r in rows if r["task"] == task]
        for reading in sorted({r["reading"] for r in mine}):
            runs = [r for r in mine if r["reading"] == reading]
            seeds = sorted({r["seed"] for r in runs})
            curves = []
            for s in seeds:
                c = sorted((r for r in runs if r["seed"] == s),
                           key=lambda r: int(float(r["iteration"])))
                curves.append([float(r["eval_steps_mean"]) for r in c])
            n = min(len(c) for c in curves)
            med = np.median([c[:n] for c in curves], axis=0)
            line, = ax.plot(range(1, n + 1), med, "-", lw=1.4,
                            color=plt.get_cmap("tab20")(list(READINGS).index(reading) % 20),
                            label=f"{reading} ({len(seeds)} seeds)")
            for c in curves:
                ax.plot(range(1, len(c) + 1), c, "-", lw=0.5, alpha=0.3,
                        color=line.get_color())
        if task in PAPER_FIG2:
            (x0, y0), (x1, y1) = PAPER_FIG2[task]
            ax.plot([x0, x1], [y0, y1], "k--", lw=2,
                    label="paper Fig. 2 (ends read off the plot)")
        if task == "square4":
            ax.axhline(PAPER_FIG5_MEDIAN, color="k", ls="--", lw=2,
                       label="paper Fig. 5 median (read off the plot)")
        ax.set_yscale("log")
        ax.set_xlabel("iteration (one line search per agent)")
        ax.set_ylabel("evaluated steps to goal (median of seeds; seeds faint)")
        ax.set_title(f"{task} {TASKS[task][0]}: readings of Algorithm 1", fontsize=9)
        ax.grid(which="both", alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
    save_figure(fig, out / "grid.png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=tuple(TASKS), default="line4")
    parser.add_argument("--readings", default="A,B")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/fidelity")
    parser.add_argument("--plot", metavar="OUT", help="only collect and draw OUT's runs")
    parser.add_argument("--keep", metavar="CSV", help="an earlier grid.csv whose runs "
                        "have no folder here: its rows are kept")
    args = parser.parse_args(argv)
    if args.plot:
        out = Path(args.plot)
    else:
        out = Path(args.out)
        readings = args.readings.split(",")
        unknown = [r for r in readings if r not in READINGS]
        if unknown:
            print(f"unknown readings {unknown} (use {','.join(READINGS)})", file=sys.stderr)
            return 2
        run(out, args.task, readings, [int(s) for s in args.seeds.split(",")], args.workers)
    rows = collect(out, Path(args.keep) if args.keep else None)
    table = "\n".join(verdicts(rows))
    (out / "verdicts.md").write_text(table + "\n", encoding="utf-8")
    print(table)
    for name, (text, changes) in READINGS.items():
        print(f"{name}: {text} {changes}")
    plot(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
