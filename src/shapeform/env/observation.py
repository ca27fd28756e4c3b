"""What an agent observes, in the two forms the environments give it.

- ``"code"`` (the default): the observation code of SEMANTICS.md, ``sum_k c_k 3**k`` over
  the 8 cells around the agent (NW, N, NE, E, SE, S, SW, W), each ``c_k`` ``0`` empty, ``1``
  another agent, ``2`` blocked; an ``np.int64`` in ``Discrete(6561)``.
- ``"view"``: the same cells laid out as the 3x3 window around the agent, ``int8[3, 3]``
  in ``MultiDiscrete(full((3, 3), 3))``, row 0 the row above the agent; the centre is the
  agent itself, always ``1``. The form a convolutional network takes.

``VIEWS[code]`` is the view of a code, so a batch of codes becomes views in one gather.
"""

from __future__ import annotations

import numpy as np
from gymnasium.spaces import Discrete, MultiDiscrete, Space

from shapeform.errors import ShapeformError
from shapeform.task import AGENT, N_OBS, NEIGHBOURS

OBSERVATIONS = ("code", "view")
"""The observation forms, by name (the environments' ``observation=`` argument)."""
VIEW_SIDE = 3


def _view_table() -> np.ndarray:
    table = np.full((N_OBS, VIEW_SIDE, VIEW_SIDE), AGENT, dtype=np.int8)
    codes = np.arange(N_OBS)
    for k, (dr, dc) in enumerate(NEIGHBOURS):  # c_k = (code // 3**k) % 3, as ``decode``
        table[:, 1 + dr, 1 + dc] = (codes // 3**k) % 3
    table.setflags(write=False)
    return table


VIEWS = _view_table()
"""``int8[6561, 3, 3]``: the 3x3 view each observation code stands for."""


def check_observation(observation: str) -> str:
    """``observation`` if it names a form, else a ``ShapeformError``."""
    if observation not in OBSERVATIONS:
        raise ShapeformError(f"observation {observation!r}: use one of {OBSERVATIONS}")
    return observation


def observation_space(observation: str) -> Space:
    """One agent's observation space for the form ``observation``."""
    if check_observation(observation) == "code":
        return Discrete(N_OBS)
    return MultiDiscrete(np.full((VIEW_SIDE, VIEW_SIDE), 3), dtype=np.int8)
