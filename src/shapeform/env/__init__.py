"""The PettingZoo environment: shape formation as a ``ParallelEnv``.

- ``parallel``: ``ShapeFormationEnv`` (its docstring is the environment's documentation:
  spaces, reward, starts, seeding, rendering), ``parallel_env`` and ``env`` (the AEC form),
  PettingZoo's conventional constructors.
- ``actions``: the checks every action passes before anything moves.
- ``observation``: the two observation forms, codes and 3x3 views.
- ``render``: drawing a configuration as text (``draw_frame``) or as an RGB image;
  ``window``: showing the images in a matplotlib window (``render_mode="human"``).

Importing ``shapeform.env`` registers the environment as ``ENV_ID``
(``shapeform/ShapeFormation-v1``) with PettingZoo's parallel registry::

    import pettingzoo, shapeform.env
    env = pettingzoo.make("parallel", "shapeform/ShapeFormation-v1", shape="square4",
                          world="7x7")
"""

from pettingzoo import parallel_registry, register

from shapeform.env.actions import WAIT, check_action, joint_action
from shapeform.env.observation import OBSERVATIONS, VIEWS, observation_space
from shapeform.env.parallel import ShapeFormationEnv, env, parallel_env
from shapeform.env.render import CELL, agent_label, draw_frame, draw_image

ENV_ID = "shapeform/ShapeFormation-v1"
"""The environment's id in PettingZoo's parallel registry."""


def register_env() -> None:
    """Register ``ENV_ID`` with PettingZoo's parallel registry (idempotent)."""
    if ENV_ID not in parallel_registry:
        register("parallel", ENV_ID, entry_point="shapeform.env:parallel_env", max_cycles=1000)


register_env()

__all__ = [
    "CELL", "ENV_ID", "OBSERVATIONS", "VIEWS", "WAIT", "ShapeFormationEnv", "agent_label",
    "check_action", "draw_frame", "draw_image", "env", "joint_action", "observation_space",
    "parallel_env", "register_env",
]
