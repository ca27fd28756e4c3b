"""Good at every wall time: best-so-far steps to goal against training time for both
learners (gradient ascent with the defaults, HQL with the paper's settings), several seeds.

    python -m benchmarks anytime                                  # square4, ring8; 3 seeds; 300 s
    python -m benchmarks anytime --tasks ring8 --seconds 60 --plot docs/anytime.png

Each run trains for ``--seconds`` of training time (``time_limit``; HQL is given steps
enough never to run out first) into ``--out/<task>-<method>-seed<seed>`` (a finished run is
reused). The best-so-far figure at time t is the lowest per-iteration evaluation (200
random starts, the run's fixed evaluation seed) of any iteration finished by then, as
``history.csv`` records it (``wall_seconds``, ``best_steps_mean``); "-" means no iteration
had finished. Prints the machine, the mean over seeds at every ``--at`` time, and whether
gradient ascent is at most HQL there; ``--plot`` draws both learners' mean curves.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from benchmarks.machine import describe
from shapeform.figures import pyplot, save_figure
from shapeform.learn import rundir
from shapeform.learn.config import ONE_CHAIN, TrainConfig
from shapeform.learn.run import ensure_trained
from shapeform.world import PAPER_WORLDS

METHODS = {"gpomdp": dict(ONE_CHAIN), "hql": {"hql_steps": 10**12, "hql_chunk": 250_000}}


def best_at(history: list[dict[str, float]], t: float) -> float:
    """The best-so-far evaluation of the iterations finished by training time ``t``."""
    seen = [r["best_steps_mean"] for r in history if r["wall_seconds"] <= t]
    return seen[-1] if seen else math.nan


def train_all(args: argparse.Namespace, changes: dict) -> dict[tuple[str, str], list]:
    histories: dict[tuple[str, str], list] = {}
    for shape in args.tasks:
        for method, extra in METHODS.items():
            for seed in args.seeds:
                config = TrainConfig.from_flat({
                    "shape": shape, "world": PAPER_WORLDS[shape], "method": method,
                    "seed": seed, "time_limit": args.seconds, **extra,
                    **(changes if method == "gpomdp" else {})})
                folder = Path(args.out) / f"{shape}-{method}-seed{seed}"
                summary = ensure_trained(config, folder)
                print(f"{shape} {method} seed {seed}: {summary['iterations']} iterations, "
                      f"{summary['wall_seconds']:.1f} s, best "
                      f"{summary['best_eval_steps_mean']:.4g}", flush=True)
                histories.setdefault((shape, method), []).append(rundir.read_history(folder))
    return histories


def wins(ours: list[float], peer: list[float]) -> list[str]:
    """At each time: "yes" if ``ours`` is at most ``peer`` (or the peer has no figure yet),
    "no" if not, "-" if ours has none."""
    return ["-" if math.isnan(g) else ("yes" if math.isnan(p) or g <= p else "no")
            for g, p in zip(ours, peer)]


def mean_curve(runs: list, times: list[float]) -> list[float]:
    values = [[best_at(h, t) for h in runs] for t in times]
    return [math.nan if any(math.isnan(v) for v in vs) else sum(vs) / len(vs)
            for vs in values]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["square4", "ring8"],
                        choices=list(PAPER_WORLDS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--seconds", type=float, default=300.0)
    parser.add_argument("--at", nargs="+", type=float, default=[10, 30, 60, 300])
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="gradient-ascent TrainConfig fields (flat names, JSON values)")
    parser.add_argument("--out", default="runs/anytime")
    parser.add_argument("--plot", default=None, help="write the curves here (.png)")
    args = parser.parse_args(argv)
    changes = {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}
    print(describe(), flush=True)
    histories = train_all(args, changes)
    times = [t for t in args.at if t <= args.seconds]
    print("\n| task | method | " + " | ".join(f"{t:g} s" for t in times) + " |")
    print("|---|---|" + "---|" * len(times))
    for shape in args.tasks:
        curves = {m: mean_curve(histories[shape, m], times) for m in METHODS}
        for method, curve in curves.items():
            print(f"| {shape} | {method} | " + " | ".join(
                "-" if math.isnan(v) else f"{v:,.2f}" for v in curve) + " |")
        wins = ["yes" if g <= h else "no" for g, h in zip(curves["gpomdp"], curves["hql"])]
        print(f"| {shape} | gpomdp <= hql | " + " | ".join(wins) + " |")
    if args.plot:
        plot(histories, args, args.plot)
        print(f"wrote {args.plot}")
    return 0


def plot(histories: dict, args: argparse.Namespace, path: str) -> None:
    plot_curves(histories, args.tasks, list(METHODS), args.seconds,
                {shape: PAPER_WORLDS[shape] for shape in args.tasks}, path)


def plot_curves(histories: dict, tasks: list[str], methods: list[str], seconds: float,
                worlds: dict[str, str], path: str, xlabel: str = "training time (s)") -> None:
    """One panel a task: each method's mean best-so-far curve over its runs
    (``histories[task, method]``, a list of histories: the legend says how many), log-log,
    up to ``seconds``; a method with no run on a task (absent or empty) is left out of its
    panel, and a panel with no curve says so."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(tasks), figsize=(5 * len(tasks), 4), squeeze=False)
    grid = [seconds * (i / 400) for i in range(1, 401)]
    for ax, shape in zip(axes[0], tasks):
        drawn = [m for m in methods if histories.get((shape, m))]
        for method in drawn:
            runs = histories[shape, method]
            ax.plot(grid, mean_curve(runs, grid),
                    label=f"{method} (mean of {len(runs)} seed{'s' * (len(runs) > 1)})")
        if not drawn:
            ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)
        else:
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.legend(fontsize="small")
        ax.set_title(f"{shape} in {worlds[shape]}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("best-so-far steps to goal")
        ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, path)


if __name__ == "__main__":
    raise SystemExit(main())
