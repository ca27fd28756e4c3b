"""Deep-RL libraries stepping shapeform: agent-steps per second through their own vectorisation.

Random actions (a pool drawn beforehand, used in turn), the rewards and flags every library
needs, one-hot observations (the form a network takes), for each task and instance count:

- ``VectorEnv``: our vector environment alone, codes (the kernel step and the action check)
  and one-hot (plus the gather of ``float32[24]`` rows): what bounds everything below;
- ``PufferLib Serial``: ``pufferlib.vector.make(shapeform.vector.puffer_env,
  backend=Serial, num_envs=2)``, each of the 2 sub-environments a ``VectorEnv`` of
  ``instances / 2`` instances writing into PufferLib's buffers;
- ``PufferLib Multiprocessing``: the same on 2 worker processes (shared memory);
- ``SB3 VecEnv``: ``shapeform.vector.sb3_vec_env`` (``step_async``/``step_wait``, the infos
  list SB3 needs);
- ``PufferLib PettingZoo emulation``: ``pufferlib.emulation.PettingZooPufferEnv`` of the
  single PettingZoo environment, 64 of them under ``Serial`` (PufferLib's path for any
  PettingZoo environment), for scale;
- ``SuperSuit``: ``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(env), copies)`` of the
  single PettingZoo environment, the tutorial path, for scale.

Run it in the deep-RL venv; a library that is not installed is skipped (a line says so):

    make deeprl-venv
    .venv/deeprl/bin/python -m benchmarks deeprl_throughput [--seconds 2] [--repeats 3]

Each figure is the best of ``--repeats`` runs of about ``--seconds`` seconds. Exit 0.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from collections.abc import Callable

import numpy as np

from benchmarks.machine import describe
from shapeform.env.observation import ONEHOTS
from shapeform.vector import VectorEnv

TASKS = (("line2", "5x5"), ("square4", "7x7"))
POOL = 16


def best_rate(step: Callable[[int], None], agents: int, seconds: float, repeats: int) -> float:
    """Best agent-steps per second of ``repeats`` runs of about ``seconds`` each."""
    for t in range(20):
        step(t)
    best = 0.0
    for _ in range(repeats):
        n, start = 0, time.perf_counter()
        while True:
            for _ in range(20):
                step(n)
                n += 1
            elapsed = time.perf_counter() - start
            if elapsed >= seconds:
                break
        best = max(best, n * agents / elapsed)
    return best


def pool(agents: int, dtype=np.int64, shape: tuple[int, ...] | None = None) -> list:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 5, size=shape or agents).astype(dtype) for _ in range(POOL)]


def vector_rates(shape: str, world: str, instances: int, seconds: float,
                 repeats: int) -> dict[str, float]:
    envs = VectorEnv(shape, world, instances, seed=0)
    envs.reset()
    agents = instances * envs.n_agents
    actions = pool(agents, shape=(instances, envs.n_agents))
    codes_rate = best_rate(lambda t: envs.step(actions[t % POOL]), agents, seconds, repeats)
    out = np.zeros((agents, ONEHOTS.shape[1]), dtype=np.float32)

    def onehot(t: int) -> None:
        codes = envs.step(actions[t % POOL])[0]
        np.take(ONEHOTS, codes.reshape(-1), axis=0, out=out)

    return {"VectorEnv, codes": codes_rate,
            "VectorEnv, one-hot": best_rate(onehot, agents, seconds, repeats)}


def puffer_rates(shape: str, world: str, instances: int, seconds: float,
                 repeats: int) -> dict[str, float]:
    import pufferlib.vector

    from shapeform.vector.puffer import puffer_env

    rates = {}
    for name, backend, extra in (("PufferLib Serial", pufferlib.vector.Serial, {}),
                                 ("PufferLib Multiprocessing", pufferlib.vector.Multiprocessing,
                                  {"num_workers": 2})):
        envs = pufferlib.vector.make(puffer_env, env_kwargs={
            "shape": shape, "world": world, "instances": instances // 2},
            backend=backend, num_envs=2, seed=0, **extra)
        envs.reset(seed=0)
        actions = pool(envs.num_agents, np.int32)
        rates[name] = best_rate(lambda t, e=envs, a=actions: e.step(a[t % POOL]), envs.num_agents,
                                seconds, repeats)
        envs.close()
    rates.update(emulation_rates(shape, world, instances, seconds, repeats))
    return rates


def emulation_rates(shape: str, world: str, instances: int, seconds: float,
                    repeats: int) -> dict[str, float]:
    import pufferlib.emulation
    import pufferlib.vector

    from shapeform.env import parallel_env

    def make(buf=None, seed=None):
        return pufferlib.emulation.PettingZooPufferEnv(
            env_creator=parallel_env, env_kwargs={"shape": shape, "world": world,
                                                  "observation": "onehot", "seed": seed or 0},
            buf=buf)

    copies = min(instances, 64)  # a Python loop over copies, as SuperSuit's
    envs = pufferlib.vector.make(make, backend=pufferlib.vector.Serial, num_envs=copies,
                                 seed=0)
    envs.reset(seed=0)
    actions = pool(envs.num_agents, np.int32)
    rate = best_rate(lambda t: envs.step(actions[t % POOL]), envs.num_agents, seconds, repeats)
    envs.close()
    return {f"PufferLib PettingZoo emulation ({copies} copies)": rate}


def sb3_rates(shape: str, world: str, instances: int, seconds: float,
              repeats: int) -> dict[str, float]:
    from shapeform.vector.sb3 import sb3_vec_env

    envs = sb3_vec_env(shape, world, instances, seed=0)
    envs.reset()
    actions = pool(envs.num_envs)

    def step(t: int) -> None:
        envs.step_async(actions[t % POOL])
        envs.step_wait()

    return {"SB3 VecEnv (sb3_vec_env)": best_rate(step, envs.num_envs, seconds, repeats)}


def supersuit_rates(shape: str, world: str, instances: int, seconds: float,
                    repeats: int) -> dict[str, float]:
    import supersuit as ss

    from shapeform.env import parallel_env

    copies = min(instances, 64)  # a Python loop over copies: more only takes longer
    envs = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(
        parallel_env(shape=shape, world=world, observation="onehot", seed=0)), copies,
        num_cpus=0, base_class="gymnasium")
    envs.reset(seed=0)
    actions = pool(envs.num_envs)
    return {f"SuperSuit ({copies} copies)": best_rate(
        lambda t: envs.step(actions[t % POOL]), envs.num_envs, seconds, repeats)}


LIBRARIES = (("pufferlib", puffer_rates), ("stable_baselines3", sb3_rates),
             ("supersuit", supersuit_rates))


def installed(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--instances", default="1024,4096",
                        help="instances per measurement, comma-separated")
    parser.add_argument("--tasks", default="line2:5x5,square4:7x7",
                        help="shape:world pairs, comma-separated")
    args = parser.parse_args(argv)
    counts = [int(x) for x in args.instances.split(",")]
    tasks = [tuple(t.split(":")) for t in args.tasks.split(",")]
    print(describe())
    missing = [m for m, _ in LIBRARIES if not installed(m)]
    if missing:
        print(f"skipped (not installed here: {', '.join(missing)}; make deeprl-venv, then "
              ".venv/deeprl/bin/python -m benchmarks deeprl_throughput)")
    print("| task | instances | agents | interface | agent-steps/s |")
    print("|---|---|---|---|---|")
    for shape, world in tasks:
        for instances in counts:
            rates = vector_rates(shape, world, instances, args.seconds, args.repeats)
            for module, measure in LIBRARIES:
                if module not in missing:
                    rates.update(measure(shape, world, instances, args.seconds, args.repeats))
            agents = instances * VectorEnv(shape, world).n_agents
            for name, rate in rates.items():
                print(f"| {shape} {world} | {instances:,} | {agents:,} | {name} | "
                      f"{rate:,.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
