"""Stable-Baselines3 PPO with parameter sharing, through SuperSuit (PettingZoo's tutorial path).

The PettingZoo environment with one-hot observations (a flat ``Box`` an ``MlpPolicy``
takes as it is), seeded by its constructor (SuperSuit never passes a seed to ``reset``; its
copies get streams of their own), turned into a Stable-Baselines3 vector environment by
SuperSuit, one sub-environment per agent of each copy, all agents sharing one network.
PPO trains for a wall-time budget; then shapeform's evaluator measures the network exactly
as the tables are measured (the same starts, cap, censoring and statistics).

    make deeprl-venv
    .venv/deeprl/bin/python examples/sb3_supersuit.py [--shape line2] [--world 5x5] \\
        [--seconds 90] [--copies 8] [--seed 0] [--episodes 2000] [--out model.zip]

``--vec shapeform`` trains on ``shapeform.vector.sb3_vec_env`` instead (the same agents,
all instances in one numba call; there ``PPO(..., seed=...)`` works too). SuperSuit's
``ConcatVecEnv`` has no ``seed`` method, so with SuperSuit the networks are seeded with
SB3's ``set_random_seed`` and the environment by its constructor.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import supersuit as ss
import torch
from deeprl_common import parser_for, report
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import set_random_seed

from shapeform.env import parallel_env
from shapeform.vector.sb3 import sb3_vec_env


class TimeBudget(BaseCallback):
    """Stops training once ``seconds`` of wall time have passed."""

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.deadline = time.perf_counter() + seconds

    def _on_step(self) -> bool:
        return time.perf_counter() < self.deadline


def acting(model: PPO, deterministic: bool):
    """The trained network as ``evaluate_policy`` calls a policy: a batch of one-hot
    observations, one row per agent, to one action per row."""
    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            dist = model.policy.get_distribution(torch.as_tensor(obs))
            return dist.get_actions(deterministic=deterministic).numpy()

    return act


def ppo(venv, seed: int | None) -> PPO:
    """The example's PPO: an MLP of two 64-unit layers shared by every agent."""
    return PPO("MlpPolicy", venv, n_steps=256, batch_size=1024, n_epochs=4, gamma=0.95,
               learning_rate=1e-3, ent_coef=0.01, policy_kwargs={"net_arch": [64, 64]},
               seed=seed, verbose=0)


def vector_env(args: argparse.Namespace):
    if args.vec == "shapeform":
        return sb3_vec_env(args.shape, args.world, args.copies, seed=args.seed,
                           max_cycles=args.max_cycles)
    env = parallel_env(shape=args.shape, world=args.world, observation="onehot",
                       seed=args.seed, max_cycles=args.max_cycles)
    return ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), args.copies,
                                 num_cpus=0, base_class="stable_baselines3")


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument("--copies", type=int, default=8, help="environment copies")
    parser.add_argument("--vec", choices=("supersuit", "shapeform"), default="supersuit")
    parser.add_argument("--out", help="save the trained model here (.zip)")
    args = parser.parse_args()
    set_random_seed(args.seed)
    venv = vector_env(args)
    model = ppo(venv, args.seed if args.vec == "shapeform" else None)
    start = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=TimeBudget(args.seconds))
    seconds = time.perf_counter() - start
    print(f"{args.shape} in {args.world}: SB3 PPO through {args.vec}, {args.copies} copies, "
          f"seed {args.seed}: {model.num_timesteps:,} agent-steps in {seconds:.0f} s")
    if args.out:
        model.save(args.out)
    task = venv.envs.vector.task if args.vec == "shapeform" else \
        parallel_env(shape=args.shape, world=args.world).task
    report(task, lambda d: acting(model, d), args)


if __name__ == "__main__":
    main()
