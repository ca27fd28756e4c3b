"""PPO with parameter sharing on PufferLib's vectorisation of shapeform's ``VectorEnv``.

``shapeform.vector.puffer_env`` is a native PufferLib environment: all instances of a
``VectorEnv`` in one numba call, the one-hot observations gathered straight into
PufferLib's buffers. ``pufferlib.vector.make(..., backend=Serial)`` runs two of them; one
network (an MLP, in torch) acts for every agent. PufferLib's own trainer
(``pufferlib.pufferl``) needs its compiled extension, which pufferlib-core 3.0.23 links
against CUDA libraries that a CPU machine does not have, so the update here is a short
clipped PPO (GAE, minibatches), in the CleanRL form PufferLib's trainer descends from.
Training runs for a wall-time budget; then shapeform's evaluator measures the network as
the tables are measured.

    make deeprl-venv
    .venv/deeprl/bin/python examples/pufferlib_ppo.py [--shape line2] [--world 5x5] \\
        [--seconds 90] [--instances 256] [--seed 0] [--episodes 2000]
"""

from __future__ import annotations

import time

import numpy as np
import pufferlib.vector
import torch
from deeprl_common import parser_for, report
from torch import nn

from shapeform.task import N_ACTIONS
from shapeform.vector.puffer import puffer_env


class Agent(nn.Module):
    """One network for every agent: the policy's logits and the value, from 24 inputs."""

    def __init__(self, hidden: int = 64) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Linear(24, hidden), nn.Tanh(), nn.Linear(hidden, hidden),
                                  nn.Tanh())
        self.policy = nn.Linear(hidden, N_ACTIONS)
        self.value = nn.Linear(hidden, 1)

    def forward(self, obs: torch.Tensor) -> tuple[torch.distributions.Categorical, torch.Tensor]:
        h = self.body(obs)
        return torch.distributions.Categorical(logits=self.policy(h)), self.value(h)[:, 0]


def rollout(envs, agent: Agent, obs: np.ndarray, horizon: int) -> tuple:
    """``horizon`` steps of every agent: the batch PPO learns from, and the last
    observations."""
    shape = (horizon, envs.num_agents)
    buf = {k: torch.zeros(shape) for k in ("logp", "value", "reward", "done", "action")}
    buf["obs"] = torch.zeros((*shape, 24))
    for t in range(horizon):
        o = torch.as_tensor(obs)
        with torch.no_grad():
            dist, value = agent(o)
            action = dist.sample()
        buf["obs"][t], buf["action"][t], buf["value"][t] = o, action, value
        buf["logp"][t] = dist.log_prob(action)
        obs, reward, terminal, truncation, _ = envs.step(action.numpy().astype(np.int32))
        obs = obs.copy()
        buf["reward"][t] = torch.as_tensor(reward)
        buf["done"][t] = torch.as_tensor(terminal | truncation, dtype=torch.float32)
    with torch.no_grad():
        _, last = agent(torch.as_tensor(obs))
    return buf, last, obs


def advantages(buf: dict, last: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """GAE over the horizon; an ended episode (formed or cut) is not bootstrapped."""
    adv = torch.zeros_like(buf["reward"])
    gae = torch.zeros_like(last)
    for t in reversed(range(adv.shape[0])):
        nxt = last if t == adv.shape[0] - 1 else buf["value"][t + 1]
        live = 1.0 - buf["done"][t]
        delta = buf["reward"][t] + gamma * nxt * live - buf["value"][t]
        gae = delta + gamma * lam * live * gae
        adv[t] = gae
    return adv


def update(agent: Agent, optimiser, buf: dict, adv: torch.Tensor, epochs: int = 4,
           minibatch: int = 4096, clip: float = 0.2, ent: float = 0.01) -> None:
    flat = {k: v.reshape(-1, *v.shape[2:]) for k, v in buf.items()}
    ret, adv = (adv + buf["value"]).reshape(-1), adv.reshape(-1)
    for _ in range(epochs):
        order = torch.randperm(adv.shape[0])
        for lo in range(0, adv.shape[0], minibatch):
            idx = order[lo:lo + minibatch]
            dist, value = agent(flat["obs"][idx])
            ratio = torch.exp(dist.log_prob(flat["action"][idx]) - flat["logp"][idx])
            a = (adv[idx] - adv[idx].mean()) / (adv[idx].std() + 1e-8)
            loss = -torch.min(ratio * a, ratio.clamp(1 - clip, 1 + clip) * a).mean()
            loss = loss + 0.5 * ((value - ret[idx]) ** 2).mean() - ent * dist.entropy().mean()
            optimiser.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
            optimiser.step()


def acting(agent: Agent, deterministic: bool):
    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            dist, _ = agent(torch.as_tensor(obs))
            return (dist.probs.argmax(-1) if deterministic else dist.sample()).numpy()

    return act


def make_envs(shape: str, world: str, instances: int, max_cycles: int, seed: int):
    """Two ``puffer_env`` of ``instances`` instances each on PufferLib's Serial backend."""
    return pufferlib.vector.make(
        puffer_env, env_kwargs={"shape": shape, "world": world, "instances": instances,
                                "max_cycles": max_cycles},
        backend=pufferlib.vector.Serial, num_envs=2, seed=seed)


def start(envs, seed: int) -> tuple[Agent, torch.optim.Optimizer, np.ndarray]:
    """A seeded network, its optimiser, and the first observations of ``envs``."""
    torch.manual_seed(seed)
    obs, _ = envs.reset(seed=seed)
    agent = Agent()
    return agent, torch.optim.Adam(agent.parameters(), lr=1e-3), obs.copy()


def learn_batch(envs, agent: Agent, optimiser, obs: np.ndarray, horizon: int) -> np.ndarray:
    """One PPO batch: ``horizon`` steps of every agent, then the update; returns the last
    observations."""
    buf, last, obs = rollout(envs, agent, obs, horizon)
    update(agent, optimiser, buf, advantages(buf, last, gamma=0.95, lam=0.95))
    return obs


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument("--instances", type=int, default=256, help="instances per env")
    parser.add_argument("--horizon", type=int, default=32, help="steps per PPO batch")
    args = parser.parse_args()
    envs = make_envs(args.shape, args.world, args.instances, args.max_cycles, args.seed)
    agent, optimiser, obs = start(envs, args.seed)
    start_time, steps = time.perf_counter(), 0
    while time.perf_counter() - start_time < args.seconds:
        obs = learn_batch(envs, agent, optimiser, obs, args.horizon)
        steps += args.horizon * envs.num_agents
    seconds = time.perf_counter() - start_time
    print(f"{args.shape} in {args.world}: PPO on PufferLib's Serial vectorisation, "
          f"{envs.num_agents} agents, seed {args.seed}: {steps:,} agent-steps in "
          f"{seconds:.0f} s")
    report(envs.driver_env.vector.task, lambda d: acting(agent, d), args)
    envs.close()


if __name__ == "__main__":
    main()
