"""What the goal test and the intermediate-goal test cost a training step as the group
grows, and the speed-up of one source tree over another (issue 24).

    python -m benchmarks goal_tests [--against DIR] [--steps 2000000] [--repeat 3]
        [--cases 16:14x14,25:18x18,64:28x28] [--slacks 0 2 8]
        [--policy docs/large-groups/square16-14x14.npz]

For each case ``n:WORLD`` (the filled ``sqrt(n)`` square, ``benchmarks/shapes/squareN.txt``,
in that world; by default the paper's density, 8 % of the cells taken) and each slack
(0: the exact goal, ``rules.is_goal``; ``k > 0``: the intermediate goal, all but ``k``
agents on one placement), the training run (``kernels.continuing_run``, the run a GPOMDP
estimate simulates) of ``--steps`` group steps with ``--policy``'s shared table (a trained
16-agent table: it gathers, so the goals and near-goals are frequent, as in training). It
prints ns per group step and per agent-step, and the goals seen.

With ``--against DIR`` (another checkout's root, e.g. a ``git worktree`` of main), every
measurement runs in a fresh subprocess, this tree's (B) and ``DIR``'s (A) one after the
other, ``--repeat`` times (A/B interleaved, kernels compiled and warmed before timing);
it prints the best of each, the ratio A / B and whether both saw the same goals (the same
draws: a seeded run must not change). The load average is printed beside every ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.machine import describe

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def time_training_run(task, theta, steps: int, slack: int) -> tuple[float, int]:
    """Seconds and goals of one training run (``kernels.continuing_run``) of ``steps``
    group steps of ``task`` with the shared table ``theta`` (float[1, ...]) and
    intermediate goals of slack ``slack``, timed after a short warm-up run that compiles
    the kernels."""
    import numpy as np

    from shapeform import kernels
    from shapeform.policy import cumulative, softmax
    from shapeform.seeding import stream_state

    cum = cumulative(softmax(theta))
    cells, rewards = np.zeros((0, task.n_agents), dtype=np.int64), np.zeros(0, dtype=np.int8)
    training = kernels.Training(0, 0, slack)
    kernels.continuing_run(task.kernel(), cum, False, 1000, training, stream_state(0, 1),
                           cells, rewards)
    start = time.perf_counter()
    goals = kernels.continuing_run(task.kernel(), cum, False, steps, training,
                                   stream_state(0, 2, slack), cells, rewards)
    return time.perf_counter() - start, int(goals)


def measure(n: int, world: str, slack: int, steps: int, policy: str) -> dict:
    """One timed training run of the filled square of ``n`` agents in ``world``."""
    from shapeform.policy import load_policy
    from shapeform.task import make_task
    from shapeform.world import load_shape, load_world

    task = make_task(load_world(world), load_shape(str(HERE / "shapes" / f"square{n}.txt")))
    seconds, goals = time_training_run(task, load_policy(policy).theta[:1], steps, slack)
    return {"seconds": seconds, "goals": goals, "ns_step": 1e9 * seconds / steps,
            "ns_agent_step": 1e9 * seconds / steps / n}


def run_in(tree: Path, n: int, world: str, slack: int, steps: int, policy: str) -> dict:
    """``measure`` in a fresh interpreter on ``tree``'s source (``tree/src`` first)."""
    env = dict(os.environ, PYTHONPATH=f"{tree / 'src'}{os.pathsep}{ROOT}")
    code = ("import json, sys; from benchmarks.goal_tests import measure; "
            "print(json.dumps(measure(*json.loads(sys.argv[1]))))")
    out = subprocess.run([sys.executable, "-c", code, json.dumps([n, world, slack, steps,
                                                                   policy])],
                         env=env, cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def parse_cases(text: str) -> list[tuple[int, str]]:
    cases = []
    for item in text.split(","):
        n, world = item.split(":")
        cases.append((int(n), world))
    return cases


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", default="", help="another checkout (A) to compare this one "
                   "(B) with, run by run")
    p.add_argument("--steps", type=int, default=2_000_000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--cases", default="16:14x14,25:18x18,64:28x28")
    p.add_argument("--slacks", nargs="+", type=int, default=[0, 2, 8])
    p.add_argument("--policy", default=str(ROOT / "docs/large-groups/square16-14x14.npz"))
    args = p.parse_args(argv)
    print(describe(), flush=True)
    print(f"training run, {args.steps:,} group steps per measurement, policy {args.policy}")
    for n, world in parse_cases(args.cases):
        for slack in args.slacks:
            label = f"n={n:>3} {world:>6} slack {slack}"
            if not args.against:
                r = measure(n, world, slack, args.steps, args.policy)
                print(f"{label}: {r['ns_step']:8.1f} ns/step, {r['ns_agent_step']:6.2f} "
                      f"ns/agent-step, {r['goals']:,} goals", flush=True)
                continue
            a_runs, b_runs = [], []
            for _ in range(args.repeat):
                a_runs.append(run_in(Path(args.against), n, world, slack, args.steps,
                                     args.policy))
                b_runs.append(run_in(ROOT, n, world, slack, args.steps, args.policy))
            a = min(r["ns_step"] for r in a_runs)
            b = min(r["ns_step"] for r in b_runs)
            same = {r["goals"] for r in a_runs} == {r["goals"] for r in b_runs}
            print(f"{label}: A {a:8.1f} ns/step ({a / n:6.2f} per agent), B {b:8.1f} "
                  f"({b / n:6.2f}), A/B {a / b:5.2f}; goals {b_runs[0]['goals']:,} "
                  f"{'same in A and B' if same else 'DIFFER'}; load average "
                  f"{os.getloadavg()[0]:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
