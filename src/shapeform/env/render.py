"""Drawing one configuration of the group: as text, or as an RGB image.

- ``draw_frame(world, positions)``: one line per grid row, ``.`` free, ``#`` blocked, agent
  ``i`` drawn as ``agent_label(i)`` (``0-9``, ``a-z``, ``A-Z``, then ``*``).
- ``draw_image(world, positions, formed)``: ``uint8[H * CELL, W * CELL, 3]``, each cell
  ``CELL`` pixels square; free cells light grey, obstacles dark grey, each agent a square of
  its own colour, or all agents gold when ``formed`` (the shape is formed).

``positions`` are world cells ``(row, col)``, in agent order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from shapeform.world import World

CELL = 16
"""Pixels per grid cell in ``draw_image``."""
FREE_COLOUR = (235, 235, 235)
BLOCKED_COLOUR = (40, 40, 40)
FORMED_COLOUR = (250, 215, 120)
_LABELS = "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"

Cell = tuple[int, int]


def agent_label(i: int) -> str:
    """One character for agent ``i`` in ASCII frames."""
    return _LABELS[i] if 0 <= i < len(_LABELS) else "*"


def agent_colour(i: int) -> tuple[int, int, int]:
    """Agent ``i``'s colour in images (distinct for neighbouring indices)."""
    return (60 + (97 * i) % 180, 90, 200 - (53 * i) % 150)


def draw_frame(world: World, positions: Sequence[Cell]) -> str:
    """The world as text with agents drawn at ``positions``."""
    rows = [["#" if b else "." for b in row] for row in world.blocked]
    for i, (r, c) in enumerate(positions):
        rows[r][c] = agent_label(i)
    return "\n".join("".join(row) for row in rows)


def draw_image(world: World, positions: Sequence[Cell], formed: bool = False,
               cell: int = CELL) -> np.ndarray:
    """The world as an ``uint8[H * cell, W * cell, 3]`` image with agents at ``positions``."""
    image = np.empty((world.height * cell, world.width * cell, 3), np.uint8)
    image[:] = FREE_COLOUR
    for r, c in zip(*np.nonzero(world.blocked)):
        image[r * cell:(r + 1) * cell, c * cell:(c + 1) * cell] = BLOCKED_COLOUR
    for i, (r, c) in enumerate(positions):
        colour = FORMED_COLOUR if formed else agent_colour(i)
        image[r * cell + 2:(r + 1) * cell - 2, c * cell + 2:(c + 1) * cell - 2] = colour
    return image
