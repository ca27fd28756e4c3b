"""Checking the actions an environment is given, before anything moves.

An action is a whole number in ``0..4`` (0 up, 1 right, 2 down, 3 left, 4 wait): a Python
``int``, a numpy integer or a 0-d integer array. A bool, a float (even ``2.0``), or any
other value is refused, and so is an action for an agent that is not live, or a live agent
left without one. Each refusal is a ``ShapeformError`` (a ``ValueError``) naming the agent
and the value; the environment's state is left as it was.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.task import N_ACTIONS

WAIT = 4
"""The action that leaves an agent where it is."""


def check_action(agent: str, value: Any) -> int:
    """``value`` as an ``int`` if it is an action, else a ``ShapeformError``."""
    if type(value) is int and 0 <= value < N_ACTIONS:  # the common case, first
        return value
    whole = (isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))) \
        or (isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iu")
    if not whole:
        raise ShapeformError(f"{agent}: action {value!r} is not an integer in 0..{N_ACTIONS - 1}")
    if not 0 <= int(value) < N_ACTIONS:
        raise ShapeformError(f"{agent}: action {value!r} is not one of 0..{N_ACTIONS - 1}")
    return int(value)


def joint_action(actions: Mapping[str, Any], agents: Sequence[str]) -> list[int]:
    """Every agent's checked action, in agent order: ``actions`` must hold exactly the
    live ``agents``. (The common case, a dict of every live agent's ``int``, is checked
    first and fast: it is most of a single environment's step.)"""
    if type(actions) is not dict and not isinstance(actions, Mapping):
        raise ShapeformError(f"actions {actions!r}: give a dict from agent name to action")
    if len(actions) == len(agents):
        try:
            values = [actions[a] for a in agents]
        except KeyError:
            pass  # a key that is no live agent: named below
        else:
            return [v if type(v) is int and 0 <= v < N_ACTIONS else check_action(a, v)
                    for a, v in zip(agents, values)]
    for key, value in actions.items():
        if key not in agents:
            raise ShapeformError(f"{key!r}: not a live agent (action {value!r}); the "
                                 f"live agents are {', '.join(agents) or 'none'}")
    missing = [a for a in agents if a not in actions]
    raise ShapeformError(f"{missing[0]}: no action given (every live agent acts each "
                         f"step; {WAIT} is wait)")
