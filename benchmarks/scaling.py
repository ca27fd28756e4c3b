"""Scale-out: gradient estimation on 1 and 2 workers, and the cost of a training iteration
for groups of 2 to 64 agents.

    python -m benchmarks scaling [--steps 4000000] [--chains 2] [--repeat 3]
                                 [--iter-steps 100000] [--iterations 3]
                                 [--sizes 2,4,8,16,32,64] [--plot docs/scaling.png]

1. Workers: one GPOMDP estimate on ring8 in 5x5 (``--steps`` group steps in ``--chains``
   chains, at a random softmax policy theta ~ N(0, 1)) with one worker (the chains one
   after the other, in this process) and with two worker processes; the best of
   ``--repeat`` timings each, their ratio, and a check that both gave the same gradient
   bit for bit. The pool is started and warmed up (kernels loaded) before timing. Then
   each half's wall and CPU seconds, here and on the workers: equal CPU seconds mean the
   executor adds no work, and CPU over wall says how many cores the workers were given
   (on a shared machine, fewer than two).
2. Groups: filled rectangles of n = 2, 4, 8, 16, 32, 64 agents (1x2, 2x2, 2x4, 4x4, 4x8,
   8x8) in square worlds sized to keep the density of the paper's 7x7 runs (4 agents in 49
   cells: side ``ceil(sqrt(49 n / 4))``). For each, ``--iterations`` MAGRADASCENT
   iterations (joint schedule, one table per agent or, with ``--shared``, one for all)
   with a fixed T of ``--iter-steps``
   group steps per estimate; it prints the mean seconds per iteration, estimates per
   iteration, seconds per estimate and ns per agent-step, and the log-log slope of the
   cost per estimate against n from 8 to 64 (1 is linear). The number of estimates per
   iteration depends on what the line search meets (in the large worlds an untrained group
   sees no goal in T steps: its gradient is zero and the iteration is one estimate), so
   the per-estimate cost is the like-for-like figure. ``--plot`` draws both against n on
   log-log axes.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.machine import describe
from benchmarks.parallel import warm
from shapeform.learn.ascent import MaGradAscent
from shapeform.learn.config import ONE_CHAIN, TrainConfig
from shapeform.learn.gpomdp import GpomdpEstimator, chain_plan, run_chains
from shapeform.parallel import ProcessExecutor, SerialExecutor
from shapeform.policy import cumulative, softmax
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world

RECTANGLES = {2: (1, 2), 4: (2, 2), 8: (2, 4), 16: (4, 4), 32: (4, 8), 64: (8, 8)}
PAPER_DENSITY = 4 / 49
"""Agents per cell in the paper's 7x7 runs (square4, line4)."""


def world_side(n: int) -> int:
    """The smallest square side with at least ``49 n / 4`` cells."""
    side = 1
    while 4 * side * side < 49 * n:
        side += 1
    return side


def rectangle_file(folder: Path, n: int) -> str:
    rows, cols = RECTANGLES[n]
    path = folder / f"rect{n}.txt"
    path.write_text("\n".join("o" * cols for _ in range(rows)) + "\n")
    return str(path)


def time_estimate(estimator: GpomdpEstimator, theta: np.ndarray, steps: int,
                  repeat: int) -> tuple[float, np.ndarray]:
    best, grad = math.inf, None
    for r in range(repeat):
        start = time.perf_counter()
        est = estimator.estimate(theta, steps, (7, r))
        best = min(best, time.perf_counter() - start)
        if r == 0:
            grad = est.grad
    return best, grad


def timed_chains(piece: tuple) -> tuple[float, float]:
    """``run_chains`` on a worker: (wall seconds, CPU seconds of this process)."""
    wall, cpu = time.perf_counter(), time.process_time()
    run_chains(piece)
    return time.perf_counter() - wall, time.process_time() - cpu


def workers_benchmark(steps: int, chains: int, repeat: int) -> float:
    task = make_task(load_world("5x5"), load_shape("ring8"))
    theta = np.random.default_rng(0).normal(0.0, 1.0, size=(task.n_agents, N_OBS, N_ACTIONS))
    one = GpomdpEstimator(task, 0.9, seed=1, chains=chains, executor=SerialExecutor())
    one.estimate(theta, 10_000, (0,))  # compile / load the kernels here
    t1, g1 = time_estimate(one, theta, steps, repeat)
    with ProcessExecutor(2) as pool:
        two = GpomdpEstimator(task, 0.9, seed=1, chains=chains, executor=pool,
                              parallel_min=0)
        warm(pool, two, theta)
        t2, g2 = time_estimate(two, theta, steps, repeat)
        # where the time goes: each worker's wall and CPU seconds for its half
        cum = cumulative(softmax(theta))
        empty = (np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS)))
        pieces = two.pieces(cum, *empty, chain_plan((8,), steps, chains), 2)
        here = [timed_chains(p) for p in pieces]
        there = pool.map(timed_chains, pieces)
    same = np.array_equal(g1, g2)
    print(f"ring8 5x5, one estimate of {steps:,} steps in {chains} chains (best of {repeat}):")
    print(f"  1 worker   {t1:7.3f} s   {steps * 8 / t1 / 1e6:6.1f} M agent-steps/s")
    print(f"  2 workers  {t2:7.3f} s   {steps * 8 / t2 / 1e6:6.1f} M agent-steps/s")
    print(f"  speed-up   {t1 / t2:.2f}x   (same gradient bit for bit: {same})")
    print("  per piece, wall / CPU seconds: here " +
          ", ".join(f"{w:.2f} / {c:.2f}" for w, c in here) + "; on the workers " +
          ", ".join(f"{w:.2f} / {c:.2f}" for w, c in there))
    busy = sum(c for _, c in there) / max(w for w, _ in there)
    print(f"  the workers got {busy:.2f} cores between them (2.00 on an idle machine)")
    return t1 / t2


def groups_benchmark(sizes: list[int], iter_steps: int, iterations: int,
                     shared: bool = False) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            side = world_side(n)
            shape = rectangle_file(Path(tmp), n)
            config = TrainConfig.from_flat({"shape": shape, "world": f"{side}x{side}", "seed": 0,
                                            "estimate_steps": iter_steps,
                                            "shared_policy": shared, **ONE_CHAIN})
            task = make_task(load_world(config.world), load_shape(shape))
            learner = MaGradAscent(task, config)
            learner.estimator.estimate(learner.theta, 1_000, (99,))  # warm the kernels
            seconds, estimates, steps = [], [], []
            for _ in range(iterations):
                before = learner.simulated_steps
                start = time.perf_counter()
                row = learner.iterate()
                seconds.append(time.perf_counter() - start)
                estimates.append(row["estimates"])
                steps.append(learner.simulated_steps - before)
            total = sum(seconds)
            rows.append({
                "n": n, "world": config.world, "density": n / side**2,
                "s_per_iteration": total / iterations,
                "estimates_per_iteration": sum(estimates) / iterations,
                "s_per_estimate": total / sum(estimates),
                "ns_per_agent_step": total / (sum(steps) * n) * 1e9,
                "goals": row["goals"]})
            r = rows[-1]
            print(f"  {n:>3} agents  {r['world']:>6}  density {r['density']:.3f}  "
                  f"{r['s_per_iteration']:8.2f} s/iteration  "
                  f"{r['estimates_per_iteration']:5.1f} estimates/it  "
                  f"{r['s_per_estimate']:7.3f} s/estimate  "
                  f"{r['ns_per_agent_step']:6.1f} ns/agent-step", flush=True)
    return rows


def slope(rows: list[dict], key: str, lo: int = 8, hi: int = 64) -> float:
    pts = [(math.log(r["n"]), math.log(r[key])) for r in rows if lo <= r["n"] <= hi]
    if len(pts) < 2:
        return math.nan
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def plot(rows: list[dict], path: str, iter_steps: int) -> None:
    from shapeform.figures import pyplot

    plt = pyplot()

    n = np.array([r["n"] for r in rows], dtype=float)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for key, label, marker in (("s_per_iteration", "seconds per iteration", "o"),
                               ("s_per_estimate", "seconds per estimate", "s")):
        y = np.array([r[key] for r in rows])
        ax.plot(n, y, marker=marker, label=label)
        ref = n / n[0] * y[0]
        ax.plot(n, ref, ":", color=ax.lines[-1].get_color(), alpha=0.6)
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xticks(n)
    ax.set_xticklabels([f"{int(k)}" for k in n])
    ax.set_xlabel("agents (filled rectangle; world at the paper's 7x7 density)")
    ax.set_ylabel("seconds")
    ax.set_title(f"MAGRADASCENT cost, T = {iter_steps:,} steps per estimate\n"
                 "(dotted: linear in the number of agents)", fontsize=9)
    ax.grid(which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4_000_000)
    parser.add_argument("--chains", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--iter-steps", type=int, default=100_000)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--sizes", default="2,4,8,16,32,64")
    parser.add_argument("--plot", default="", help="write the groups plot here (.png)")
    parser.add_argument("--shared", action="store_true",
                        help="groups with one shared table (default: one table per agent)")
    parser.add_argument("--skip-workers", action="store_true")
    parser.add_argument("--skip-groups", action="store_true")
    args = parser.parse_args(argv)
    print(describe())
    if not args.skip_workers:
        workers_benchmark(args.steps, args.chains, args.repeat)
    if not args.skip_groups:
        sizes = [int(s) for s in args.sizes.split(",")]
        tables = "one shared table" if args.shared else "one table per agent"
        print(f"cost of a training iteration (joint schedule, {tables}, T = "
              f"{args.iter_steps:,}, {args.iterations} iterations each):")
        rows = groups_benchmark(sizes, args.iter_steps, args.iterations, args.shared)
        print(f"  log-log slope 8..64 agents: {slope(rows, 's_per_estimate'):.2f} per "
              f"estimate, {slope(rows, 's_per_iteration'):.2f} per iteration (1 = linear)")
        if args.plot:
            plot(rows, args.plot, args.iter_steps)
            print(f"  wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
