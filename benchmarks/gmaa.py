"""GMAA*-ICE's targets (issue 27): certified optima on the shared benchmarks and on line2.

    python -m benchmarks gmaa                     # everything (tens of minutes)
    python -m benchmarks gmaa --only benchmarks   # the shared .dpomdp files only
    python -m benchmarks gmaa --only line2        # line2 in 3x3 (h = 2-4), 5x5 (h = 2, 3)

Prints the machine, then one line per run: problem, discount, horizon, solver settings,
value, certified upper bound, whether the optimum is certified, the value in
``../shared/decpomdp/optimal-values.txt`` (where it has one; ``|diff|`` to it), nodes
expanded and wall time. On line2 the approximate planners (DICEPS, JESP, GMAA-AM; seed 0,
default settings) run beside the exact search, and the exact optimum is checked to be at
least the best of them. Every exact run has a ``--time-limit`` (default 600 s), every
approximate one ``--approx-time-limit`` (default 60 s), on one core (BLAS on one thread).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from benchmarks.machine import describe
from shapeform.decpomdp.dpomdp_file import read_dpomdp
from shapeform.decpomdp.model import shape_formation_model
from shapeform.decpomdp.planners import evaluate_policy, solve
from shapeform.world import load_shape, load_world

SHARED = Path(__file__).resolve().parents[2] / "shared" / "decpomdp"

BENCHMARKS = (  # (file, table name, discount as written in the table, horizons)
    [("dectiger", "DecTiger", "1", h) for h in range(2, 7)]
    + [("GridSmall", "GridSmall", "1", h) for h in range(2, 6)]
    + [("Grid3x3corners", "Grid3x3corners", "1", h) for h in range(2, 5)]
    + [("recycling", "recycling", "0.9", h) for h in range(2, 11)]
    + [("recycling", "recycling", "0.8999999761581421", 10)]
)


def table() -> dict[tuple[str, str, int], float]:
    out = {}
    for line in (SHARED / "optimal-values.txt").read_text().splitlines()[1:]:
        name, d, h, v = line.split()
        out[(name, d, int(h))] = float(v)
    return out


def line(name: str, discount: str, h: int, settings: str, result, reference: float | None,
         ) -> str:
    st = result.stats
    ref = "-" if reference is None else f"{reference:.10g} (|diff| " \
        f"{abs(result.value - reference):.1e})"
    upper = st.get("upper_bound", math.nan)
    cert = "certified" if st.get("certified") else ("finished" if result.finished
                                                    else "did not finish")
    return (f"{name:15s} d={discount:<9s} h={h:<2d} {settings:28s} value {result.value:.10g}  "
            f"upper {upper:.10g}  {cert}  table {ref}  nodes {st.get('nodes_expanded', '-')}"
            f"  {result.seconds:.2f} s")


def run_benchmarks(args: argparse.Namespace) -> None:
    ref = table()
    for file, name, discount, h in BENCHMARKS:
        model = read_dpomdp(SHARED / f"{file}.dpomdp")
        result = solve(model, "gmaa-ice", h, heuristic=args.heuristic, bg_solver="exact",
                       time_limit=args.time_limit, discount=float(discount))
        check = evaluate_policy(model, result.policy, h, discount=float(discount))
        assert abs(check - result.value) < 1e-9, (check, result.value)
        print(line(name, discount, h, f"gmaa-ice {args.heuristic} exact", result,
                   ref.get((name, discount, h))), flush=True)


def run_line2(args: argparse.Namespace) -> None:
    for world, horizons in (("3x3", (2, 3, 4)), ("5x5", (2, 3))):
        model = shape_formation_model(load_world(world), load_shape("line2"))
        for h in horizons:
            approx = {}
            for solver, opts in (("diceps", {}), ("jesp", {}),
                                 ("gmaa", {"heuristic": "qmdp", "bg_solver": "am"})):
                r = solve(model, solver, h, time_limit=args.approx_time_limit, **opts)
                label = "gmaa-am qmdp" if solver == "gmaa" else solver
                approx[label] = r.value
                print(line(f"line2 {world}", "1", h, label, r, None), flush=True)
            r = solve(model, "gmaa-ice", h, heuristic=args.heuristic, bg_solver="exact",
                      time_limit=args.time_limit)
            print(line(f"line2 {world}", "1", h, f"gmaa-ice {args.heuristic} exact", r, None),
                  flush=True)
            best = max(approx.values())
            verdict = "yes" if r.value >= best - 1e-9 else "NO"
            gap = r.stats["upper_bound"] - r.value
            print(f"  line2 {world} h={h}: exact {r.value:.10g} >= best approximate "
                  f"{best:.10g} ({max(approx, key=approx.get)}): {verdict}; certified gap "
                  f"{gap:.3g} ({gap / r.value:.2%} of the value)", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("benchmarks", "line2"), default=None)
    parser.add_argument("--heuristic", default="qbg", choices=("qmdp", "qpomdp", "qbg"))
    parser.add_argument("--time-limit", type=float, default=600.0)
    parser.add_argument("--approx-time-limit", type=float, default=60.0)
    args = parser.parse_args(argv)
    print(describe())
    print(f"{' '.join(sys.argv)}")
    start = time.perf_counter()
    with threadpool_limits(1):
        if args.only in (None, "benchmarks"):
            if not SHARED.is_dir():
                print(f"skipped the shared benchmarks: {SHARED} is absent")
            else:
                run_benchmarks(args)
        if args.only in (None, "line2"):
            run_line2(args)
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
