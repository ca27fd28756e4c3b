"""The PettingZoo environment: shape formation as a ``ParallelEnv``.

- ``parallel``: ``ShapeFormationEnv`` (its docstring is the environment's documentation:
  spaces, reward, starts, seeding, rendering) and ``parallel_env``, PettingZoo's
  conventional constructor.
- ``render``: drawing a configuration as text (``draw_frame``) or as an RGB image.

Importing ``shapeform.env`` registers the environment as ``ENV_ID``
(``shapeform/ShapeFormation-v0``) with PettingZoo's parallel registry::

    import pettingzoo, shapeform.env
    env = pettingzoo.make("parallel", "shapeform/ShapeFormation-v0", shape="square4",
                          world="7x7")
"""

from pettingzoo import parallel_registry, register

from shapeform.env.parallel import ShapeFormationEnv, parallel_env
from shapeform.env.render import CELL, agent_label, draw_frame, draw_image

ENV_ID = "shapeform/ShapeFormation-v0"
"""The environment's id in PettingZoo's parallel registry."""


def register_env() -> None:
    """Register ``ENV_ID`` with PettingZoo's parallel registry (idempotent)."""
    if ENV_ID not in parallel_registry:
        register("parallel", ENV_ID, entry_point="shapeform.env:parallel_env", max_cycles=1000)


register_env()

__all__ = [
    "CELL", "ENV_ID", "ShapeFormationEnv", "agent_label", "draw_frame", "draw_image",
    "parallel_env", "register_env",
]
