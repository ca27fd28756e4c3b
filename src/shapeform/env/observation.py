"""What an agent observes, in the two forms the environments give it.

- ``"code"`` (the default): the observation code of SEMANTICS.md, ``sum_k c_k 3**k`` over
  the 8 cells around the agent (NW, N, NE, E, SE, S, SW, W), each ``c_k`` ``0`` empty, ``1``
  another agent, ``2`` blocked; an ``np.int64`` in ``Discrete(6561)``.
- ``"view"``: the same cells laid out as the 3x3 window around the agent, ``int8[3, 3]``
  in ``MultiDiscrete(full((3, 3), 3))``, row 0 the row above the agent; the centre is the
  agent itself, always ``1``. The form a convolutional network takes.
- ``"onehot"``: the same 8 cells, each one-hot over its 3 states, as a flat
  ``float32[24]`` in ``Box(0, 1, (24,), float32)``: entry ``3 k + c_k`` is 1 (cell ``k`` in
  the order above), the other two entries of cell ``k`` are 0. The form deep-RL libraries
  take as it is (Stable-Baselines3, SuperSuit's wrappers, PufferLib, RLlib: an MLP's input).

``VIEWS[code]`` is the view of a code and ``ONEHOTS[code]`` its one-hot form, so a batch of
codes becomes either in one gather (``observation_table``).
"""

from __future__ import annotations

import numpy as np
from gymnasium.spaces import Box, Discrete, MultiDiscrete, Space

from shapeform.errors import ShapeformError
from shapeform.task import AGENT, N_OBS, NEIGHBOURS

OBSERVATIONS = ("code", "view", "onehot")
"""The observation forms, by name (the environments' ``observation=`` argument)."""
VIEW_SIDE = 3
CELL_STATES = 3
"""A cell is empty (0), another agent (1) or blocked (2)."""
ONEHOT_SIZE = len(NEIGHBOURS) * CELL_STATES
"""Entries of a one-hot observation: 8 cells x 3 states."""


def _view_table() -> np.ndarray:
    table = np.full((N_OBS, VIEW_SIDE, VIEW_SIDE), AGENT, dtype=np.int8)
    codes = np.arange(N_OBS)
    for k, (dr, dc) in enumerate(NEIGHBOURS):  # c_k = (code // 3**k) % 3, as ``decode``
        table[:, 1 + dr, 1 + dc] = (codes // 3**k) % 3
    table.setflags(write=False)
    return table


VIEWS = _view_table()
"""``int8[6561, 3, 3]``: the 3x3 view each observation code stands for."""


def _onehot_table() -> np.ndarray:
    table = np.zeros((N_OBS, ONEHOT_SIZE), dtype=np.float32)
    codes = np.arange(N_OBS)
    for k in range(len(NEIGHBOURS)):
        table[codes, CELL_STATES * k + (codes // 3**k) % 3] = 1.0
    table.setflags(write=False)
    return table


ONEHOTS = _onehot_table()
"""``float32[6561, 24]``: the one-hot form of each observation code."""


def observation_table(observation: str) -> np.ndarray | None:
    """The table that turns codes into the form ``observation`` (``None`` for codes)."""
    return {"code": None, "view": VIEWS, "onehot": ONEHOTS}[check_observation(observation)]


def check_observation(observation: str) -> str:
    """``observation`` if it names a form, else a ``ShapeformError``."""
    if observation not in OBSERVATIONS:
        raise ShapeformError(f"observation {observation!r}: use one of {OBSERVATIONS}")
    return observation


def observation_space(observation: str) -> Space:
    """One agent's observation space for the form ``observation``."""
    form = check_observation(observation)
    if form == "code":
        return Discrete(N_OBS)
    if form == "onehot":
        return Box(0.0, 1.0, (ONEHOT_SIZE,), dtype=np.float32)
    return MultiDiscrete(np.full((VIEW_SIDE, VIEW_SIDE), 3), dtype=np.int8)
