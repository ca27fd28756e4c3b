"""``sb3_vec_env``: the instances' agents as a Stable-Baselines3 ``VecEnv`` (parameter sharing).

Stable-Baselines3 takes its own ``VecEnv`` (a ``gymnasium.vector.VectorEnv`` it refuses:
"not a Gymnasium environment"), so this adapter gives it ``SharedPolicyVectorEnv``'s
sub-environments, one per agent of each instance, in its order (sub-environment
``g * n + i`` is agent ``i`` of instance ``g``), all stepped in one numba call:

- ``PPO(..., seed=s)`` works: SB3's ``VecEnv.seed(s)`` is kept for the next ``reset``, which
  resets the vector environment with seed ``s`` (instance ``i`` is then
  ``ShapeFormationEnv`` seeded ``s + i``; the agents of an instance share its stream);
  a constructor ``seed`` serves the first reset, as ``VectorEnv``'s does;
- an episode cut at ``max_cycles`` reaches SB3 as truncated: ``infos[k]["TimeLimit.truncated"]``
  is ``True`` (and ``infos[k]["terminal_observation"]`` holds the last observation), so SB3
  bootstraps it; an episode that forms the shape has ``TimeLimit.truncated`` ``False``;
- ``render_mode`` is defined (``None``), so SB3's wrappers do not warn;
- the observation defaults to ``"onehot"`` (a flat ``Box``: SB3's ``MlpPolicy`` input);
- ``perturbations`` (issue 23) reach the vector environment as ``VectorEnv`` takes them.

Stable-Baselines3 is not a dependency of shapeform: it is imported when ``sb3_vec_env`` is
first called (``make deeprl-venv`` installs it).
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from shapeform.vector.shared import SharedPolicyVectorEnv
from shapeform.world import Shape, World


def sb3_vec_env(shape: str | Shape = "line2", world: str | World = "5x5", instances: int = 1,
                seed: int | None = None, observation: str = "onehot", max_cycles: int = 1000,
                symmetric: bool = False, perturbations: Any = None) -> Any:
    """A Stable-Baselines3 ``VecEnv`` of ``instances * n`` agents (see the module
    docstring); the arguments are ``SharedPolicyVectorEnv``'s (``perturbations``: slips,
    sensor errors, asynchrony, stalls, as ``VectorEnv`` takes them; default off)."""
    return _adapter()(SharedPolicyVectorEnv(shape, world, instances, seed=seed,
                                            observation=observation, max_cycles=max_cycles,
                                            symmetric=symmetric, perturbations=perturbations))


@cache
def _adapter() -> type:
    """The adapter class, built once Stable-Baselines3 is imported."""
    from stable_baselines3.common.vec_env import VecEnv

    class ShapeformVecEnv(VecEnv):
        """``SharedPolicyVectorEnv`` as an SB3 ``VecEnv`` (``shapeform.vector.sb3``)."""

        render_mode = None

        def __init__(self, envs: SharedPolicyVectorEnv) -> None:
            self.envs = envs
            super().__init__(envs.num_envs, envs.single_observation_space,
                             envs.single_action_space)
            self._actions = np.zeros(envs.num_envs, dtype=np.int64)

        def reset(self) -> np.ndarray:
            seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
            obs, _ = self.envs.reset(seed=seed)
            self._reset_seeds()
            self.reset_infos = [{} for _ in range(self.num_envs)]
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.asarray(actions)

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
            obs, rewards, terminated, truncated, found = self.envs.step(self._actions)
            infos: list[dict] = [{} for _ in range(self.num_envs)]
            if found:
                final = found["final_obs"]
                for k in np.flatnonzero(found["_final_obs"]):
                    infos[k] = {"terminal_observation": final[k],
                                "TimeLimit.truncated": bool(truncated[k] and not terminated[k])}
            return obs, rewards.astype(np.float32), terminated | truncated, infos

        def close(self) -> None:
            self.envs.close()

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            value = getattr(self, attr_name) if attr_name == "render_mode" \
                else getattr(self.envs.vector, attr_name)
            return [value] * len(self._get_indices(indices))

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            setattr(self.envs.vector, attr_name, value)

        def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                       **method_kwargs: Any) -> list[Any]:
            result = getattr(self.envs.vector, method_name)(*method_args, **method_kwargs)
            return [result] * len(self._get_indices(indices))

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
            return [False] * len(self._get_indices(indices))

    return ShapeformVecEnv
