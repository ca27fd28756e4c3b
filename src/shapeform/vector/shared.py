"""``SharedPolicyVectorEnv``: the instances' agents as one Gymnasium vector environment.

For single-policy libraries (parameter sharing): every agent of every instance is one
sub-environment of a ``gymnasium.vector.VectorEnv``, ``num_envs = instances * n`` of them, in
the order instance 0's agents ``0 .. n-1``, then instance 1's, ...; sub-environment
``g * n + i`` is agent ``i`` of instance ``g``. Each sees its own observation, receives its
instance's reward and ends when its instance ends. Underneath is one ``VectorEnv`` (its module
docstring holds the rules, the seeding and the action checks), so all instances still step
in one numba call.

| | |
|---|---|
| Import | ``from shapeform.vector import SharedPolicyVectorEnv`` |
| ``single_action_space`` | ``Discrete(5)`` |
| ``single_observation_space`` | ``Discrete(6561)`` (``observation="code"``), ``MultiDiscrete(full((3, 3), 3), int8)`` (``"view"``) or ``Box(0, 1, (24,), float32)`` (``"onehot"``) |
| ``metadata["autoreset_mode"]`` | ``AutoresetMode.SAME_STEP`` |
| ``render_mode`` | ``None`` (``metadata["render_modes"]`` is empty) |

Stable-Baselines3 refuses a Gymnasium vector environment; ``shapeform.vector.sb3`` adapts
this one to its ``VecEnv`` (seeding, truncation, ``render_mode``).

In the same-step mode, the observation returned for an agent whose instance ended is its
instance's new start; ``infos["final_obs"]`` (object array, one entry per agent, ``None``
where its instance goes on) holds its last observation, ``infos["_final_obs"]`` the mask.
"""

from __future__ import annotations

import warnings
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from shapeform.vector.instances import VectorEnv
from shapeform.world import Shape, World


class SharedPolicyVectorEnv(gymnasium.vector.VectorEnv):
    """All agents of ``instances`` shape-formation instances as one Gymnasium vector env."""

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.SAME_STEP,
                                          "render_modes": []}

    def __init__(self, shape: str | Shape = "line2", world: str | World = "5x5",
                 instances: int = 1, seed: int | None = None, observation: str = "code",
                 max_cycles: int = 1000, symmetric: bool = False,
                 groups: int | None = None, perturbations: Any = None) -> None:
        if groups is not None:  # version 0.2's name for the instances
            warnings.warn("SharedPolicyVectorEnv(groups=...) is now instances=...",
                          DeprecationWarning, stacklevel=2)
            instances = groups
        self.vector = VectorEnv(shape, world, instances, seed=seed, observation=observation,
                                max_cycles=max_cycles, symmetric=symmetric,
                                perturbations=perturbations)
        self.n_agents = self.vector.n_agents
        self.num_envs = self.vector.num_envs * self.n_agents
        self.single_observation_space = self.vector.single_observation_space
        self.single_action_space = self.vector.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None

    def _flat(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self.num_envs, *obs.shape[2:])

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        obs, infos = self.vector.reset(seed=seed, options=options)
        return self._flat(obs), infos

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict]:
        """``actions``: one per agent, ``num_envs`` of them, in sub-environment order."""
        actions = np.asarray(actions)
        joint = actions.reshape(self.vector.num_envs, self.n_agents) \
            if actions.shape == (self.num_envs,) else actions  # the check names bad shapes
        obs, rewards, terminated, truncated, infos = self.vector.step(joint)
        n = self.n_agents
        if infos:
            ended = np.repeat(infos["_final_obs"], n)
            final = np.full(self.num_envs, None, dtype=object)
            for g in np.flatnonzero(infos["_final_obs"]):
                for i in range(n):
                    final[g * n + i] = infos["final_obs"][g][i]
            infos = {"final_obs": final, "_final_obs": ended, "final_info": {},
                     "_final_info": ended.copy()}
        return (self._flat(obs), np.repeat(rewards, n), np.repeat(terminated, n),
                np.repeat(truncated, n), infos)

    def close_extras(self, **kwargs: Any) -> None:
        self.vector.close()
