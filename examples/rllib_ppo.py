"""RLlib's multi-agent PPO, one policy shared by every agent, on the PettingZoo environment.

The PettingZoo environment with one-hot observations, wrapped by RLlib's
``ParallelPettingZooEnv``; every agent maps to one RLModule ("shared": parameter
sharing). RLlib's new API stack, Ray started locally (Ray is also shapeform's distributed
engine, ``--executor ray``). PPO trains for a wall-time budget; then shapeform's
evaluator measures the module as the tables are measured.

    make deeprl-venv
    .venv/deeprl/bin/python examples/rllib_ppo.py [--shape line2] [--world 5x5] \\
        [--seconds 90] [--envs 8] [--seed 0] [--episodes 2000]
"""

from __future__ import annotations

import time

import numpy as np
import ray
import torch
from deeprl_common import parser_for, report
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

from shapeform.env import parallel_env


def make_env(config: dict) -> ParallelPettingZooEnv:
    return ParallelPettingZooEnv(parallel_env(observation="onehot", **config))


def acting(module, deterministic: bool):
    """The trained RLModule as ``evaluate_policy`` calls a policy."""
    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            logits = module.forward_inference({"obs": torch.as_tensor(obs)})["action_dist_inputs"]
        if deterministic:
            return logits.argmax(-1).numpy()
        return torch.distributions.Categorical(logits=logits).sample().numpy()

    return act


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument("--envs", type=int, default=8, help="environments in the runner")
    args = parser.parse_args()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    env_config = {"shape": args.shape, "world": args.world, "max_cycles": args.max_cycles,
                  "seed": args.seed}
    register_env("shapeform", make_env)
    config = (
        PPOConfig()
        .environment("shapeform", env_config=env_config)
        .multi_agent(policies={"shared"},
                     policy_mapping_fn=lambda agent_id, episode, **kwargs: "shared")
        .rl_module(rl_module_spec=MultiRLModuleSpec(
            rl_module_specs={"shared": RLModuleSpec(model_config={"fcnet_hiddens": [64, 64]})}))
        .env_runners(num_env_runners=0, num_envs_per_env_runner=args.envs)
        .training(train_batch_size_per_learner=4096, minibatch_size=1024, num_epochs=4,
                  gamma=0.95, lr=1e-3, entropy_coeff=0.01)
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    start, steps = time.perf_counter(), 0
    while time.perf_counter() - start < args.seconds:
        result = algo.train()
        steps = int(result["env_runners"]["num_env_steps_sampled_lifetime"])  # all act
    seconds = time.perf_counter() - start
    task = parallel_env(shape=args.shape, world=args.world).task
    steps *= task.n_agents
    print(f"{args.shape} in {args.world}: RLlib multi-agent PPO, one shared module, "
          f"{args.envs} environments, seed {args.seed}: {steps:,} agent-steps in "
          f"{seconds:.0f} s")
    module = algo.get_module("shared")
    report(task, lambda d: acting(module, d), args)
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
