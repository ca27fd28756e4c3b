"""Run in the deep-RL venv (``make deeprl-venv``) by tests/test_deeprl.py: the recipes'
conversions with the real libraries, a few steps each; prints what it saw as JSON.

- SuperSuit: ``pettingzoo_env_to_vec_env_v1`` and ``concat_vec_envs_v1`` into
  Stable-Baselines3, a few PPO steps, the copies' starts, and the infos at a truncation;
- ``shapeform.vector.sb3``: ``PPO(..., seed=0)`` twice (the same parameters);
- ``shapeform.vector.puffer`` under ``pufferlib.vector.Serial``: a few random steps;
- ``shapeform.evaluate.evaluate_policy`` of the PPO policy.
"""

from __future__ import annotations

import json
import warnings

import numpy as np


def supersuit_facts() -> dict:
    import supersuit as ss
    from stable_baselines3 import PPO

    from shapeform.env import parallel_env

    env = parallel_env(shape="line2", world="5x5", observation="onehot", seed=3, max_cycles=4)
    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 3, num_cpus=0,
                                 base_class="stable_baselines3")
    obs = venv.reset()
    starts = [obs[2 * k:2 * k + 2].tobytes() for k in range(3)]
    truncated = []
    for _ in range(4):
        obs, _, dones, infos = venv.step(np.full(6, 4))
        truncated += [i.get("TimeLimit.truncated") for i, d in zip(infos, dones) if d]
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=24, n_epochs=1, verbose=0)
    model.learn(48)
    return {"obs": list(obs.shape), "dtype": str(obs.dtype), "distinct_copies": len(set(starts)),
            "truncated": truncated, "ppo_steps": int(model.num_timesteps), "model": model}


def sb3_adapter_facts() -> dict:
    import torch
    from stable_baselines3 import PPO

    from shapeform.vector.sb3 import sb3_vec_env

    params = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(2):
            model = PPO("MlpPolicy", sb3_vec_env("line2", "5x5", 4, max_cycles=10), seed=0,
                        n_steps=8, batch_size=32, n_epochs=1, verbose=0)
            model.learn(64)
            params.append(model.get_parameters()["policy"])
    same = all(torch.equal(params[0][k], params[1][k]) for k in params[0])
    noisy = sb3_vec_env("line2", "5x5", 2, seed=0, perturbations={"slip": 0.2})
    return {"seeded_runs_equal": same,
            "perturbations_reach_the_env": noisy.envs.vector.perturbations.slip == 0.2,
            "render_mode_warnings": sum("render_mode" in str(w.message) for w in caught)}


def puffer_facts() -> dict:
    import pufferlib.vector

    from shapeform.vector.puffer import puffer_env

    envs = pufferlib.vector.make(puffer_env, env_kwargs={"instances": 8, "max_cycles": 5},
                                 backend=pufferlib.vector.Serial, num_envs=2, seed=0)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(12):
        obs, _, terminals, truncations, _ = envs.step(rng.integers(0, 5, envs.num_agents))
        ends += int(truncations.sum() + terminals.sum())
    return {"puffer_obs": list(obs.shape), "puffer_ends": ends}


def main() -> None:
    from shapeform.evaluate import evaluate_policy
    from shapeform.task import make_task
    from shapeform.world import load_shape, load_world

    facts = supersuit_facts()
    model = facts.pop("model")
    stats = evaluate_policy(make_task(load_world("5x5"), load_shape("line2")),
                            lambda obs: model.predict(obs, deterministic=False)[0], 10, seed=0,
                            max_steps=20, observation="onehot")
    facts.update(sb3_adapter_facts(), **puffer_facts(), episodes=stats.episodes)
    print(json.dumps(facts))


if __name__ == "__main__":
    main()
