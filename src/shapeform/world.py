"""Worlds (grids with obstacles) and shapes: ASCII parsing, built-ins, validation.

A world is a grid of ``W`` columns by ``H`` rows; a cell is ``(row, col)``, row 0 at the
top. It is written as ASCII art, one line per row: ``.`` free, ``#`` obstacle; blank lines
and lines starting with ``;`` are ignored. The free cells must form one 4-connected region.

A shape is a set of cells written the same way with ``o`` (or ``#``) for a cell of the
shape and ``.`` for none; it is normalised so that its minimum row and column are 0. The
group has exactly one agent per cell of the shape (``../shared/spec/SEMANTICS.md``).

Built-ins: the paper's five shapes (``SHAPES``), empty worlds written ``WxH``, and the
obstacle test worlds of the paper's Fig. 6 (``OBSTACLE_WORLDS``), the corner ones in each
corner (``corner-block:tl|tr|bl|br``, default ``tl``).
"""

from __future__ import annotations

import re
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.schema import read_text

SHAPES: dict[str, str] = {
    "line2": "oo",
    "square4": "oo\noo",
    "line4": "oooo",
    "plus5": ".o.\nooo\n.o.",
    "ring8": "ooo\no.o\nooo",
}
"""The paper's named shapes, as ASCII art (``o`` a cell of the shape)."""

PAPER_WORLDS: dict[str, str] = {
    "line2": "5x5",
    "square4": "7x7",
    "line4": "7x7",
    "plus5": "7x7",
    "ring8": "5x5",
}
"""The world each named shape was trained in by the paper (Table I)."""

OBSTACLE_WORLDS: dict[str, str] = {
    "corner-block": "###....\n###....\n###....\n.......\n.......\n.......\n.......",
    "near-corner-block": ".......\n.###...\n.###...\n.###...\n.......\n.......\n.......",
    "center-block": ".......\n.......\n..###..\n..###..\n..###..\n.......\n.......",
    "vertical-wall": "...#...\n...#...\n...#...\n.......\n...#...\n...#...\n...#...",
    "horizontal-wall": ".......\n.......\n.......\n###.###\n.......\n.......\n.......",
}
"""The 7x7 obstacle test worlds of the paper's Fig. 6 (corner ones drawn top-left)."""

CORNER_WORLDS = ("corner-block", "near-corner-block")
CORNERS = ("tl", "tr", "bl", "br")

_EMPTY_WORLD = re.compile(r"^([0-9]{1,9})x([0-9]{1,9})$")

MAX_SIDE = 1000
"""The most rows, and the most columns, of a world."""
MAX_CELLS = 1_000_000
"""The most cells of a world (a 1000 x 1000 grid)."""
MAX_AGENTS = 256
"""The most cells of a shape, so the most agents of a group (their tables, 6561 x 5 floats
each, take 67 MB at this size)."""
MAX_ART_BYTES = 4 * 2**20
"""The largest world or shape file read (4 MiB: a 1000 x 1000 world and its comments)."""


@dataclass(frozen=True, eq=False)
class World:
    """A rectangular grid with obstacles.

    ``blocked`` is a read-only bool array of shape ``(H, W)``, True where a cell is an
    obstacle. ``name`` is how the user named it (a built-in name, ``WxH`` or a path).
    """

    blocked: np.ndarray
    name: str = "world"

    def __post_init__(self) -> None:
        self.blocked.setflags(write=False)

    @property
    def height(self) -> int:
        return int(self.blocked.shape[0])

    @property
    def width(self) -> int:
        return int(self.blocked.shape[1])

    @property
    def n_free(self) -> int:
        return int((~self.blocked).sum())

    def free_cells(self) -> list[tuple[int, int]]:
        """The free cells in row-major order."""
        rows, cols = np.nonzero(~self.blocked)
        return [(int(r), int(c)) for r, c in zip(rows, cols)]

    def is_free(self, row: int, col: int) -> bool:
        """True if ``(row, col)`` is inside the grid and not an obstacle."""
        return 0 <= row < self.height and 0 <= col < self.width and not self.blocked[row, col]

    def to_ascii(self) -> str:
        return "\n".join("".join("#" if b else "." for b in row) for row in self.blocked)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, World) and np.array_equal(self.blocked, other.blocked)

    def __hash__(self) -> int:
        return hash(self.blocked.tobytes()) ^ hash(self.blocked.shape)


@dataclass(frozen=True)
class Shape:
    """A goal shape: ``cells`` sorted row-major, normalised to minimum row and column 0."""

    cells: tuple[tuple[int, int], ...]
    name: str = "shape"
    _variants: tuple[tuple[tuple[int, int], ...], ...] = field(
        default=(), repr=False, compare=False
    )

    @property
    def n(self) -> int:
        """The number of agents in the group (one per cell)."""
        return len(self.cells)

    @property
    def height(self) -> int:
        return 1 + max(r for r, _ in self.cells)

    @property
    def width(self) -> int:
        return 1 + max(c for _, c in self.cells)

    def variants(self, symmetric: bool = False) -> list[tuple[tuple[int, int], ...]]:
        """The cell sets that count as this shape: itself, plus (with ``symmetric``) its
        distinct rotations and reflections, each normalised and sorted row-major."""
        if not symmetric:
            return [self.cells]
        seen: list[tuple[tuple[int, int], ...]] = []
        for flip in (False, True):
            for turns in range(4):
                cells = [(r, -c) if flip else (r, c) for r, c in self.cells]
                for _ in range(turns):
                    cells = [(c, -r) for r, c in cells]
                normal = _normalise(cells)
                if normal not in seen:
                    seen.append(normal)
        return seen

    def to_ascii(self) -> str:
        grid = [["."] * self.width for _ in range(self.height)]
        for r, c in self.cells:
            grid[r][c] = "o"
        return "\n".join("".join(row) for row in grid)


def _normalise(cells: list[tuple[int, int]]) -> tuple[tuple[int, int], ...]:
    r0 = min(r for r, _ in cells)
    c0 = min(c for _, c in cells)
    return tuple(sorted((r - r0, c - c0) for r, c in cells))


def _art_lines(text: str) -> list[str]:
    """The lines of an ASCII-art text that carry cells (not blank, not ``;`` comments)."""
    lines = [line.rstrip("\r\n").strip() for line in text.splitlines()]
    return [line for line in lines if line and not line.startswith(";")]


def parse_world(text: str, source: str = "world") -> World:
    """Parse a world from ASCII art; raise ShapeformError naming ``source`` if malformed."""
    lines = _art_lines(text)
    if not lines:
        raise ShapeformError(f"{source}: the world is empty (no rows of '.' and '#')")
    width = len(lines[0])
    _check_grid(source, width, len(lines))
    for number, line in enumerate(lines, start=1):
        if len(line) != width:
            raise ShapeformError(
                f"{source}: ragged rows: row {number} has {len(line)} cells, row 1 has {width}"
            )
        bad = sorted(set(line) - {".", "#"})
        if bad:
            raise ShapeformError(
                f"{source}: unknown character {bad[0]!r} in row {number} (use '.' and '#')"
            )
    blocked = np.array([[ch == "#" for ch in line] for line in lines], dtype=bool)
    return validate_world(World(blocked=blocked, name=source))


def _check_grid(source: str, width: int, height: int) -> None:
    """Refuse a grid over ``MAX_SIDE`` a side or ``MAX_CELLS`` cells, before building it."""
    if width > MAX_SIDE or height > MAX_SIDE or width * height > MAX_CELLS:
        raise ShapeformError(f"{source}: the grid is too large ({width}x{height}; at most "
                             f"{MAX_SIDE} a side and {MAX_CELLS:,} cells)")


def validate_world(world: World) -> World:
    """Check the grid is at least 2 cells and its free cells are one 4-connected region."""
    source = world.name
    if world.height * world.width < 2:
        raise ShapeformError(f"{source}: the grid is smaller than 2x1")
    free = world.free_cells()
    if not free:
        raise ShapeformError(f"{source}: the world has no free cell")
    seen = {free[0]}
    queue = deque([free[0]])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1)):
            cell = (r + dr, c + dc)
            if cell not in seen and world.is_free(*cell):
                seen.add(cell)
                queue.append(cell)
    if len(seen) != len(free):
        raise ShapeformError(
            f"{source}: the free cells are not connected ({len(seen)} of {len(free)} "
            f"reachable from {free[0]})"
        )
    return world


def parse_shape(text: str, source: str = "shape") -> Shape:
    """Parse a shape from ASCII art (``o`` or ``#`` a cell, ``.`` none)."""
    lines = _art_lines(text)
    if not lines:
        raise ShapeformError(f"{source}: the shape is empty (no rows of 'o' and '.')")
    cells = []
    _check_grid(source, max(len(line) for line in lines), len(lines))
    for r, line in enumerate(lines):
        for c, ch in enumerate(line):
            if ch in "o#":
                cells.append((r, c))
                if len(cells) > MAX_AGENTS:
                    raise ShapeformError(f"{source}: the shape has more than {MAX_AGENTS} "
                                         "cells (agents)")
            elif ch != ".":
                raise ShapeformError(
                    f"{source}: unknown character {ch!r} in row {r + 1} (use 'o' and '.')"
                )
    if not cells:
        raise ShapeformError(f"{source}: the shape has no cell (mark cells with 'o')")
    return Shape(cells=_normalise(cells), name=source)


def mirror_to_corner(world: World, corner: str) -> World:
    """The world mirrored so that its top-left content sits at ``corner`` (tl|tr|bl|br)."""
    blocked = np.array(world.blocked)
    if corner in ("tr", "br"):
        blocked = blocked[:, ::-1]
    if corner in ("bl", "br"):
        blocked = blocked[::-1, :]
    return World(blocked=np.ascontiguousarray(blocked), name=world.name)


def builtin_world(spec: str) -> World | None:
    """The built-in world ``spec`` names (``WxH``, a Fig. 6 name, ``name:corner``), or None."""
    match = _EMPTY_WORLD.match(spec)
    if match:
        width, height = int(match.group(1)), int(match.group(2))
        if width < 1 or height < 1 or width * height < 2:
            raise ShapeformError(f"{spec}: the grid is smaller than 2x1")
        _check_grid(spec, width, height)
        return World(blocked=np.zeros((height, width), dtype=bool), name=spec)
    name, _, corner = spec.partition(":")
    if name not in OBSTACLE_WORLDS:
        return None
    if corner and name not in CORNER_WORLDS:
        raise ShapeformError(f"{spec}: only {' and '.join(CORNER_WORLDS)} take a corner")
    if corner and corner not in CORNERS:
        raise ShapeformError(f"{spec}: unknown corner {corner!r} (use {'|'.join(CORNERS)})")
    world = parse_world(OBSTACLE_WORLDS[name], source=spec)
    world = mirror_to_corner(world, corner or "tl")
    return World(blocked=world.blocked, name=spec)


def _read_text(spec: str, kind: str) -> str:
    if len(spec) > 4096 or "\x00" in spec:
        raise ShapeformError(f"{spec[:40]!r}...: not a built-in {kind} and not a file name")
    path = Path(spec)
    try:
        exists = path.is_file()
    except OSError:  # a name too long for the file system
        exists = False
    if not exists:
        raise ShapeformError(
            f"{spec}: not a built-in {kind} and no such file (see 'shapeform {kind}s')"
        )
    return read_text(path, f"{kind} file", MAX_ART_BYTES)


def load_world(spec: str) -> World:
    """A world from a built-in name, ``WxH`` (W columns by H rows) or a path to ASCII art."""
    if not isinstance(spec, str):
        raise ShapeformError(f"world {spec!r}: must be a World, a built-in name, WxH or a "
                             "file name")
    world = builtin_world(spec)
    if world is not None:
        return world
    return parse_world(_read_text(spec, "world"), source=spec)


def load_shape(spec: str) -> Shape:
    """A shape from a built-in name or a path to ASCII art."""
    if not isinstance(spec, str):
        raise ShapeformError(f"shape {spec!r}: must be a Shape, a built-in name or a file "
                             "name")
    if spec in SHAPES:
        return parse_shape(SHAPES[spec], source=spec)
    return parse_shape(_read_text(spec, "shape"), source=spec)


def placements(world: World, shape: Shape, symmetric: bool = False) -> list[tuple[tuple[int, int], ...]]:
    """Every goal cell set: each variant of ``shape`` translated to lie on free cells."""
    found = []
    for cells in shape.variants(symmetric):
        h = 1 + max(r for r, _ in cells)
        w = 1 + max(c for _, c in cells)
        for dr in range(world.height - h + 1):
            for dc in range(world.width - w + 1):
                moved = tuple((r + dr, c + dc) for r, c in cells)
                if all(not world.blocked[r, c] for r, c in moved):
                    found.append(moved)
    return found


def check_task(world: World, shape: Shape, symmetric: bool = False) -> None:
    """Refuse a task that cannot be played: more agents than free cells, or a shape that
    fits nowhere on the free cells."""
    if shape.n > world.n_free:
        raise ShapeformError(
            f"{shape.name}: {shape.n} agents do not fit in the {world.n_free} free cells "
            f"of {world.name}"
        )
    if shape.n < 1:
        raise ShapeformError(f"{shape.name}: the shape has no cell")
    if not placements(world, shape, symmetric):
        raise ShapeformError(f"{shape.name}: the shape does not fit anywhere in {world.name}")
