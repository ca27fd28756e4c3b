"""Environment throughput against a peer: POGEMA 1.4's env, our ParallelEnv, our VectorEnv.

Random actions, the same grid sizes and agent counts: square4 (4 agents) in 7x7 and ring8
(8 agents) in 5x5. POGEMA runs in its own virtualenv (``make peers-venv``; it pins
gymnasium 0.28.1), as a subprocess of this script with that venv's python, in the same
run, so every figure is taken on the same machine at the same time.

    make peers-venv && python -m benchmarks peers [--seconds 2] [--repeats 3]

POGEMA is configured as close to our task as it goes: an empty grid (``density=0``), the
3x3 view (``obs_radius=1``), 1,000 steps an episode (our ``max_cycles``) and its
cooperative mode (``on_target="nothing"``: the episode ends when all agents have reached
their targets); it is measured through its native list API and through its PettingZoo
integration, and the faster of the two is the one the ratios divide by. POGEMA's default
configuration (density 0.3, radius 5, 64-step episodes, agents leaving at their targets) is
printed for context.

What is timed: ``step`` with actions drawn uniformly beforehand (a pool of 1,024 steps'
worth, fewer for large vector runs to keep it to 32 MB, each already in the form the API
takes, used in turn), plus the resets when an
episode ends (every peer resets when all its agents are done). Each figure is the best of
``--repeats`` runs of about ``--seconds`` seconds: on a shared machine, the least disturbed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
POGEMA_PYTHON = HERE.parent / ".venv" / "pogema" / "bin" / "python"
CASES = (("square4", "7x7", 7, 4), ("ring8", "5x5", 5, 8))
POOL = 1024


def timed(step, reset, seconds: float, repeats: int) -> float:
    """Best steps per second of ``repeats`` runs; ``step(t)`` returns True when the
    episode is over (then ``reset()`` is called, inside the timing)."""
    reset()
    for t in range(200):
        if step(t):
            reset()
    best = 0.0
    for _ in range(repeats):
        reset()
        n, start = 0, time.perf_counter()
        while True:
            for _ in range(500):
                if step(n):
                    reset()
                n += 1
            elapsed = time.perf_counter() - start
            if elapsed >= seconds:
                break
        best = max(best, n / elapsed)
    return best


# --- POGEMA, in its own interpreter ----------------------------------------------------

def pogema_rates(size: int, agents: int, seconds: float, repeats: int) -> dict[str, float]:
    from pogema import GridConfig, pogema_v0  # only in POGEMA's virtualenv

    rng = np.random.default_rng(0)
    lists = rng.integers(0, 5, size=(POOL, agents)).tolist()
    matched = {"size": size, "num_agents": agents, "density": 0.0, "obs_radius": 1,
               "max_episode_steps": 1000, "on_target": "nothing", "seed": 0}
    default = {"size": size, "num_agents": agents, "seed": 0}
    rates = {}
    for label, config in (("native", matched), ("default", default)):
        env = pogema_v0(grid_config=GridConfig(**config))

        def step(t, env=env):
            _, _, terminated, truncated, _ = env.step(lists[t % POOL])
            return all(terminated) or all(truncated)

        rates[label] = timed(step, env.reset, seconds, repeats)
    env = pogema_v0(grid_config=GridConfig(integration="PettingZoo", **matched))
    env.reset()
    dicts = [dict(zip(env.possible_agents, row)) for row in lists]

    def pz_step(t):
        env.step(dicts[t % POOL])
        return not env.agents

    rates["pettingzoo"] = timed(pz_step, env.reset, seconds, repeats)
    return rates


def run_pogema(seconds: float, repeats: int) -> dict[str, dict[str, float]]:
    """POGEMA's rates for every case, from a subprocess in POGEMA's virtualenv."""
    if not POGEMA_PYTHON.exists():
        sys.exit(f"peers.py: {POGEMA_PYTHON} not found: run `make peers-venv` first")
    out = subprocess.run([str(POGEMA_PYTHON), __file__, "--pogema", "--seconds", str(seconds),
                          "--repeats", str(repeats)], check=True, capture_output=True,
                         text=True).stdout
    return json.loads(out.splitlines()[-1])


# --- ours ------------------------------------------------------------------------------

def ours_parallel(shape: str, world: str, seconds: float, repeats: int) -> float:
    from shapeform.env import ShapeFormationEnv  # not in POGEMA's virtualenv

    env = ShapeFormationEnv(shape=shape, world=world)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    dicts = [dict(zip(env.possible_agents, row))
             for row in rng.integers(0, 5, size=(POOL, env.shape.n)).tolist()]

    def step(t):
        env.step(dicts[t % POOL])
        return not env.agents

    return timed(step, env.reset, seconds, repeats)


def ours_vector(shape: str, world: str, instances: int, seconds: float, repeats: int,
                shared: bool = False) -> float:
    """Instance steps per second of a VectorEnv (or its Gymnasium face) of ``instances``."""
    from shapeform.vector import SharedPolicyVectorEnv, VectorEnv

    env = (SharedPolicyVectorEnv(shape, world, instances, seed=0) if shared
           else VectorEnv(shape, world, instances, seed=0))
    n = env.n_agents
    rng = np.random.default_rng(0)
    pool = [rng.integers(0, 5, size=(instances * n,) if shared else (instances, n))
            for _ in range(min(POOL, max(8, 2**22 // (instances * n))))]

    def step(t):
        env.step(pool[t % len(pool)])
        return False  # instances restart by themselves

    return timed(step, lambda: env.reset(), seconds, repeats) * instances


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="length of one timed run")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs; the best counts")
    parser.add_argument("--pogema", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--no-pogema", action="store_true",
                        help="time ours only (POGEMA's columns read 0)")
    parser.add_argument("--instances", default="1,64,4096",
                        help="VectorEnv instance counts to time")
    args = parser.parse_args(argv)
    if args.pogema:
        print(json.dumps({shape: pogema_rates(size, n, args.seconds, args.repeats)
                          for shape, _, size, n in CASES}))
        return
    from benchmarks.machine import describe

    print(describe())
    none = {"native": 0.0, "pettingzoo": 0.0, "default": 0.0}
    pogema = ({shape: none for shape, *_ in CASES} if args.no_pogema
              else run_pogema(args.seconds, args.repeats))
    print(f"{'case':<13}{'environment':<34}{'env-steps/s':>14}{'agent-steps/s':>16}"
          f"{'x POGEMA':>10}")
    for shape, world, _, n in CASES:
        peer = pogema[shape]
        best = max(peer["native"], peer["pettingzoo"]) or float("nan")
        rows = [("POGEMA 1.4 native (matched)", peer["native"]),
                ("POGEMA 1.4 PettingZoo (matched)", peer["pettingzoo"]),
                ("POGEMA 1.4 native (its defaults)", peer["default"]),
                ("ours ParallelEnv (PettingZoo)", ours_parallel(shape, world, args.seconds,
                                                                args.repeats))]
        instances_list = [int(g) for g in args.instances.split(",")]
        for instances in instances_list:
            rows.append((f"ours VectorEnv, {instances} instances",
                         ours_vector(shape, world, instances, args.seconds, args.repeats)))
        most = max(instances_list)
        rows.append((f"ours SharedPolicyVectorEnv, {most}",
                     ours_vector(shape, world, most, args.seconds, args.repeats, shared=True)))
        for label, rate in rows:
            print(f"{shape + ' ' + world:<13}{label:<34}{rate:>14,.0f}{rate * n:>16,.0f}"
                  f"{rate / best:>10.1f}")


if __name__ == "__main__":
    main()
