"""``puffer_env``: ``VectorEnv``'s instances as a native PufferLib environment.

PufferLib steps a native ``pufferlib.PufferEnv`` in place: the environment writes its
observations, rewards and flags into buffers PufferLib hands it (shared memory, under
``pufferlib.vector.Multiprocessing``), one row per agent. This adapter is such an
environment over one ``VectorEnv`` of ``instances`` instances, ``num_agents = instances *
n`` rows (row ``g * n + i`` is agent ``i`` of instance ``g``, ``SharedPolicyVectorEnv``'s
order), each step one numba call for all instances and one gather of the one-hot
observations (``shapeform.env.observation``) straight into PufferLib's buffer:

- observations ``float32[num_agents, 24]`` (``Box(0, 1, (24,), float32)``; PufferLib's
  native environments take a ``Box``), actions ``Discrete(5)`` per row;
- rewards, ``terminals`` (the shape formed) and ``truncations`` (``max_cycles`` steps)
  per row, each agent its instance's; an instance that ends restarts in the same step
  (``VectorEnv``'s same-step autoreset);
- seeding: PufferLib seeds its sub-environment ``k`` with ``s + k``; this environment
  seeded ``s`` is ``VectorEnv(seed=s * instances)``, so the instances of all
  sub-environments have distinct streams (instance ``j`` of sub-environment ``k`` is
  ``ShapeFormationEnv`` seeded ``(s + k) * instances + j``).

PufferLib is not a dependency of shapeform: it is imported when ``puffer_env`` is first
called (``make deeprl-venv`` installs it).
"""

from __future__ import annotations

from functools import cache
from typing import Any, ClassVar

import numpy as np

from shapeform.env.observation import ONEHOTS
from shapeform.vector.instances import VectorEnv
from shapeform.world import Shape, World


def puffer_env(shape: str | Shape = "line2", world: str | World = "5x5", instances: int = 1,
               seed: int | None = None, max_cycles: int = 1000, symmetric: bool = False,
               buf: dict | None = None, perturbations: Any = None) -> Any:
    """A native PufferLib environment of ``instances`` instances (see the module
    docstring); ``buf`` is the buffers PufferLib passes (``None``: its own)."""
    vector = VectorEnv(shape, world, instances, max_cycles=max_cycles, symmetric=symmetric,
                       perturbations=perturbations)
    return _adapter()(vector, seed, buf)


def _vector_seed(seed: int | None, instances: int) -> int | None:
    return None if seed is None else int(seed) * instances


@cache
def _adapter() -> type:
    """The adapter class, built once PufferLib is imported."""
    import pufferlib

    class ShapeformPufferEnv(pufferlib.PufferEnv):
        """``VectorEnv`` as a native PufferLib environment (``shapeform.vector.puffer``)."""

        metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
        render_mode = None

        def __init__(self, vector: VectorEnv, seed: int | None, buf: dict | None) -> None:
            self.vector = vector
            self.single_observation_space = ShapeformPufferEnv.space()
            self.single_action_space = vector.single_action_space
            self.num_agents = vector.num_envs * vector.n_agents
            self._seed = seed
            super().__init__(buf)
            self._shape = (vector.num_envs, vector.n_agents)

        @staticmethod
        def space() -> Any:
            from gymnasium.spaces import Box

            return Box(0.0, 1.0, (ONEHOTS.shape[1],), dtype=np.float32)

        def _write(self, codes: np.ndarray) -> None:
            np.take(ONEHOTS, codes.reshape(-1), axis=0, out=self.observations)

        def reset(self, seed: int | None = None) -> tuple[np.ndarray, list]:
            seed = self._seed if seed is None else seed
            self._seed = None  # later resets without a seed go on with the streams
            codes, _ = self.vector.reset(seed=_vector_seed(seed, self.vector.num_envs))
            self._write(codes)
            self.rewards[:] = 0.0
            self.terminals[:] = False
            self.truncations[:] = False
            return self.observations, []

        def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                      np.ndarray, list]:
            codes, rewards, terminated, truncated, _ = self.vector.step(
                np.reshape(actions, self._shape))
            self._write(codes)
            self.rewards.reshape(self._shape)[:] = rewards[:, None]
            self.terminals.reshape(self._shape)[:] = terminated[:, None]
            self.truncations.reshape(self._shape)[:] = truncated[:, None]
            return self.observations, self.rewards, self.terminals, self.truncations, []

        def close(self) -> None:
            self.vector.close()

    return ShapeformPufferEnv
