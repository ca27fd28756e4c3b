"""Vector environments: many shape-formation instances stepped in one numba call.

- ``instances``: ``VectorEnv``, ``num_envs`` independent instances with per-instance arrays
  (observations ``[num_envs, n]``, rewards and flags ``[num_envs]``), same-step autoreset,
  instance ``i`` of seed ``s`` bit for bit ``ShapeFormationEnv`` seeded ``s + i``.
- ``shared``: ``SharedPolicyVectorEnv``, the same instances as a ``gymnasium.vector.VectorEnv``
  whose sub-environments are the agents of all instances (one shared policy).
- ``sb3``: ``sb3_vec_env``, the same as a Stable-Baselines3 ``VecEnv`` (imports SB3 when
  called; ``make deeprl-venv``).
- ``puffer``: ``puffer_env``, the instances as a native PufferLib environment (imports
  PufferLib when called).

    from shapeform.vector import VectorEnv
    envs = VectorEnv("square4", "7x7", num_envs=4096, seed=0)
    obs, infos = envs.reset()                      # int64[4096, 4] observation codes
    obs, rewards, terminated, truncated, infos = envs.step(actions)   # int64[4096, 4]
"""

from shapeform.vector.instances import VectorEnv, check_actions
from shapeform.vector.shared import SharedPolicyVectorEnv

__all__ = ["SharedPolicyVectorEnv", "VectorEnv", "check_actions"]
