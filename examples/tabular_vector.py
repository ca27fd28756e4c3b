"""Independent tabular Q-learners trained through the vector API (numpy only).

Agent ``i`` of every instance uses one table ``Q[i, code, action]``: the instances are independent
copies of the task, so agent ``i``'s experience in all of them feeds one learner; agents
never share tables (as in the paper). Epsilon-greedy actions and one-step hysteretic
Q-learning (Matignon et al. 2007: a larger rate for good surprises than for bad ones, which
the others' exploration causes), each table entry moved by the mean error of its visits in
a step; a truncated episode bootstraps
from its final observation, which the same-step autoreset hands over in
``infos["final_obs"]``.

    python examples/tabular_vector.py [--shape line2] [--world 5x5] [--instances 1024] \
        [--steps 3000]

Prints the mean steps per goal of the uniform random policy, of the epsilon-greedy policy
as it learns, and of the best tables found, epsilon-greedy and greedy (a deterministic
memoryless policy can deadlock: the paper's case for stochastic ones).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from shapeform.task import N_ACTIONS, N_OBS
from shapeform.vector import VectorEnv

Policy = Callable[[np.ndarray], np.ndarray]


def steps_per_goal(envs: VectorEnv, policy: Policy, steps: int = 300) -> float:
    """Instance steps per goal reached in ``steps`` steps of every instance, from fresh starts."""
    obs, _ = envs.reset()
    goals = 0
    for _ in range(steps):
        obs, rewards, _, _, _ = envs.step(policy(obs))
        goals += int(rewards.sum())
    return steps * envs.num_envs / max(goals, 1)


def epsilon_greedy(q: np.ndarray, epsilon: float, rng: np.random.Generator) -> Policy:
    agent = np.arange(q.shape[0])[None, :]

    def policy(obs: np.ndarray) -> np.ndarray:
        greedy = q[agent, obs].argmax(axis=-1)
        return np.where(rng.random(obs.shape) < epsilon,
                        rng.integers(0, N_ACTIONS, obs.shape), greedy)

    return policy


def q_update(q: np.ndarray, obs, actions, rewards, after, terminated, alpha, beta,
             gamma) -> None:
    """One hysteretic Q-learning step for every agent of every instance (``after``: the
    observations the actions led to): rate ``alpha`` up, ``beta`` down."""
    n = q.shape[0]
    agent = np.broadcast_to(np.arange(n)[None, :], obs.shape)
    target = rewards[:, None] + gamma * q[agent, after].max(axis=-1) * ~terminated[:, None]
    error = target - q[agent, obs, actions]
    flat = ((agent * N_OBS + obs) * N_ACTIONS + actions).ravel()
    total = np.bincount(flat, weights=error.ravel(), minlength=q.size)
    visits = np.bincount(flat, minlength=q.size)
    seen = visits > 0
    mean = total[seen] / visits[seen]
    q.reshape(-1)[seen] += np.where(mean > 0, alpha, beta) * mean


def train(envs: VectorEnv, steps: int, alpha: float, beta: float, gamma: float,
          epsilon: float, rng: np.random.Generator) -> np.ndarray:
    """The tables after ``steps`` steps of every instance; the best of those scored every
    tenth of the way (independent learners drift in and out of good joint policies)."""
    q = rng.random((envs.n_agents, N_OBS, N_ACTIONS)) * 1e-3  # random ties
    policy = epsilon_greedy(q, epsilon, rng)
    best, best_score = q.copy(), np.inf
    obs, _ = envs.reset(seed=0)
    for t in range(1, steps + 1):
        actions = policy(obs)
        nxt, rewards, terminated, _, infos = envs.step(actions)
        after = nxt.copy()
        if infos:  # the instances that ended: learn from where they ended, not the new start
            ended = np.flatnonzero(infos["_final_obs"])
            after[ended] = np.stack(infos["final_obs"][ended])
        q_update(q, obs, actions, rewards, after, terminated, alpha, beta, gamma)
        obs = nxt
        if t % (steps // 10) == 0:
            score = steps_per_goal(envs, policy)
            print(f"  step {t:>6}: epsilon-greedy policy {score:7.1f} steps per goal")
            if score < best_score:
                best, best_score = q.copy(), score
            obs, _ = envs.reset()
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", default="line2")
    parser.add_argument("--world", default="5x5")
    parser.add_argument("--instances", type=int, default=1024, help="instances stepped together")
    parser.add_argument("--steps", type=int, default=3000, help="training steps of each instance")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    envs = VectorEnv(args.shape, args.world, args.instances, seed=0, max_cycles=200)
    uniform = steps_per_goal(envs, lambda obs: rng.integers(0, N_ACTIONS, obs.shape))
    print(f"{args.shape} in {args.world}, {args.instances} instances; uniform random policy "
          f"{uniform:.1f} steps per goal")
    q = train(envs, args.steps, alpha=0.05, beta=0.005, gamma=0.9, epsilon=0.1, rng=rng)
    for epsilon in (0.1, 0.0):
        print(f"after training, epsilon {epsilon}: "
              f"{steps_per_goal(envs, epsilon_greedy(q, epsilon, rng)):.1f} steps per goal")


if __name__ == "__main__":
    main()
