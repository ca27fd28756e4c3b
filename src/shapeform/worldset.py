"""World sets: the distributions of worlds a group trains over, and the worlds held out.

A world set is named by a *spec*, as ``shapeform train --worlds SPEC`` takes it:

- ``random:KEY=VALUE,...`` draws ``count`` worlds from the generator below, seeded;
- a folder: every ``*.txt`` world file in it, sorted by name;
- a comma-separated list of worlds, each a built-in name, ``WxH`` or a file.

The generator (``RandomWorlds``) draws each world independently: a width and a height
uniform in ``size`` (``5-9``); ``k`` obstacle blocks, ``k`` uniform in ``0..blocks`` (3), each a
rectangle of sides uniform in ``1..block`` (3) at a uniform position inside the grid; then
``j`` walls, ``j`` uniform in ``0..walls`` (1), each a full row or column (either with
probability 1/2; uniform among the rows or columns that are not on the border) with
``g`` gaps, ``g`` uniform in ``gaps`` (``1-2``), at uniform positions along it. A draw is
refused and drawn again if its free cells are not one 4-connected region, if the shape
fits nowhere on them, if fewer than ``2 n`` cells are free (``n`` agents), or if it is a
held-out world. Nothing in it refers to the layouts of Fig. 6.

Held out, always: the five worlds of the paper's Fig. 6 (``world.OBSTACLE_WORLDS``) in
each of their rotations and reflections, so also every corner variant; and any world the
user names with ``--held-out`` (a spec as above). A random set skips them; a listed set
that holds one is refused. ``held_out_random`` draws evaluation worlds that are also not
in a given training set.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from shapeform import schema
from shapeform.errors import ShapeformError
from shapeform.world import (
    OBSTACLE_WORLDS,
    Shape,
    World,
    load_world,
    parse_world,
    placements,
    validate_world,
)

RANDOM_PREFIX = "random"
MAX_WORLDS = 20_000
"""The most worlds a set may hold (they share one canvas in the kernels)."""
MAX_SPEC = 10_000
"""The longest spec read (characters)."""
MAX_SET_CELLS = 20_000_000
"""The most cells all the worlds of a listed set may hold together (their grids)."""
RANDOM_LIMITS = {"count": (1, MAX_WORLDS), "seed": (0, 2**63 - 1), "blocks": (0, 20),
                 "block": (1, 100), "walls": (0, 20), "size": (2, 100), "gaps": (0, 100)}
"""Each generator parameter's least and most value."""
MAX_TRIES = 1000
"""Draws allowed per accepted world before the generator gives up (a spec that is too
dense or too small); past ``10 * MAX_TRIES`` draws it also gives up if fewer than one in
20 was usable, and after ``MAX_DRAWS`` draws in all."""
MAX_DRAWS = 200_000
"""The most draws of one set (a draw takes at most about 0.5 ms at the largest
parameters)."""


@dataclass(frozen=True)
class RandomWorlds:
    """The generator's parameters (see the module docstring); ``(lo, hi)`` pairs are
    inclusive ranges."""

    size: tuple[int, int] = (5, 9)
    count: int = 500
    seed: int = 0
    blocks: int = 3
    block: int = 3
    walls: int = 1
    gaps: tuple[int, int] = (1, 2)

    def spec(self) -> str:
        """The spec that parses back to these parameters."""
        parts = []
        for f in fields(self):
            v = getattr(self, f.name)
            parts.append(f"{f.name}={v[0]}-{v[1]}" if isinstance(v, tuple) else f"{f.name}={v}")
        return f"{RANDOM_PREFIX}:" + ",".join(parts)


def parse_random(spec: str) -> RandomWorlds:
    """``random:KEY=VALUE,...`` (any subset of the keys of ``RandomWorlds``)."""
    _check_spec(spec)
    _, _, body = spec.partition(":")
    known = {f.name: f for f in fields(RandomWorlds)}
    values: dict[str, object] = {}
    for item in filter(None, (x.strip() for x in body.split(","))):
        key, eq, text = item.partition("=")
        if not eq or key not in known:
            raise ShapeformError(f"{spec[:60]}: expected KEY=VALUE with KEY one of "
                                 f"{', '.join(known)}, got {item[:40]!r}")
        if key in values:
            raise ShapeformError(f"{spec[:60]}: {key} is given twice")
        lo_limit, hi_limit = RANDOM_LIMITS[key]
        if isinstance(getattr(RandomWorlds, key), tuple):
            lo, _, hi = text.partition("-")
            values[key] = (schema.whole(lo, spec[:60], key, lo_limit, hi_limit),
                           schema.whole(hi or lo, spec[:60], key, lo_limit, hi_limit))
        else:
            values[key] = schema.whole(text, spec[:60], key, lo_limit, hi_limit)
    params = RandomWorlds(**values)
    lo, hi = params.size
    if not 2 <= lo <= hi <= 100:
        raise ShapeformError(f"{spec}: size must be a range within 2-100, got {lo}-{hi}")
    if not 1 <= params.count <= MAX_WORLDS:
        raise ShapeformError(f"{spec}: count must be in 1..{MAX_WORLDS:,}")
    if min(params.blocks, params.block, params.walls, params.seed) < 0:
        raise ShapeformError(f"{spec}: blocks, block, walls and seed must be >= 0")
    if not 0 <= params.gaps[0] <= params.gaps[1]:
        raise ShapeformError(f"{spec}: gaps must be a range LO-HI with 0 <= LO <= HI")
    return params


def _draw(params: RandomWorlds, rng: np.random.Generator) -> np.ndarray:
    """One grid of the generator (unchecked): True where blocked."""
    lo, hi = params.size
    width, height = (int(x) for x in rng.integers(lo, hi + 1, size=2))
    blocked = np.zeros((height, width), dtype=bool)
    for _ in range(int(rng.integers(0, params.blocks + 1))):
        bh = int(rng.integers(1, min(params.block, height) + 1))
        bw = int(rng.integers(1, min(params.block, width) + 1))
        r = int(rng.integers(0, height - bh + 1))
        c = int(rng.integers(0, width - bw + 1))
        blocked[r:r + bh, c:c + bw] = True
    for _ in range(int(rng.integers(0, params.walls + 1))):
        vertical = bool(rng.integers(0, 2))
        length, across = (height, width) if vertical else (width, height)
        if across < 3:
            continue
        at = int(rng.integers(1, across - 1))
        line = np.ones(length, dtype=bool)
        n_gaps = int(rng.integers(params.gaps[0], params.gaps[1] + 1))
        line[rng.choice(length, size=min(n_gaps, length), replace=False)] = False
        if vertical:
            blocked[:, at] |= line
        else:
            blocked[at, :] |= line
    return blocked


def symmetries(world: World) -> list[World]:
    """The world's images under the 8 rotations and reflections of the square."""
    out, b = [], np.array(world.blocked)
    for k in range(4):
        rotated = np.rot90(b, k)
        out.append(World(np.ascontiguousarray(rotated), world.name))
        out.append(World(np.ascontiguousarray(rotated[:, ::-1]), world.name))
    return out


def fig6_worlds() -> list[World]:
    """The five Fig. 6 worlds (as drawn, top-left corner)."""
    return [parse_world(art, source=name) for name, art in OBSTACLE_WORLDS.items()]


def held_out_set(spec: str = "") -> set[World]:
    """The worlds no training set may hold: Fig. 6's in every orientation, and ``spec``'s."""
    held = {image for world in fig6_worlds() for image in symmetries(world)}
    if spec:
        held.update(load_listed(spec))
    return held


def generate(params: RandomWorlds, shape: Shape, exclude: Iterable[World] = (),
             name: str = "") -> list[World]:
    """``params.count`` worlds of the generator for ``shape``, none of them in
    ``exclude``; the same parameters give the same worlds."""
    excluded = set(exclude)
    rng = np.random.default_rng(params.seed)
    worlds: list[World] = []
    tries = 0
    while len(worlds) < params.count:
        tries += 1
        if tries > min(MAX_TRIES * params.count, MAX_DRAWS) or (
                tries > 10 * MAX_TRIES and 20 * len(worlds) < tries):
            raise ShapeformError(f"{name or params.spec()}: the generator found only "
                                 f"{len(worlds)} usable worlds in {tries - 1:,} draws")
        world = World(_draw(params, rng), f"{RANDOM_PREFIX}-{len(worlds)}")
        if world.n_free < 2 * shape.n or world in excluded:
            continue
        try:
            validate_world(world)
        except ShapeformError:
            continue
        if placements(world, shape):
            worlds.append(world)
    return worlds


def _check_spec(spec: str) -> None:
    if not isinstance(spec, str):
        raise ShapeformError(f"world set {spec!r}: must be a string")
    if len(spec) > MAX_SPEC:
        raise ShapeformError(f"{spec[:40]}...: the world set spec is {len(spec):,} "
                             f"characters long, more than the {MAX_SPEC:,} allowed")


def load_listed(spec: str) -> list[World]:
    """The worlds of a folder (its ``*.txt``, sorted) or of a comma-separated list, at
    most ``MAX_WORLDS`` of them and ``MAX_SET_CELLS`` cells in all."""
    _check_spec(spec)
    path = Path(spec)
    try:
        folder = path.is_dir()
    except OSError:  # a name too long for the file system: a list
        folder = False
    if folder:
        files = sorted(path.glob("*.txt"))
        if not files:
            raise ShapeformError(f"{spec}: the folder holds no *.txt world file")
        items = [str(f) for f in files]
    else:
        items = [x.strip() for x in spec.split(",") if x.strip()]
    if not items:
        raise ShapeformError(f"{spec!r}: names no world")
    if len(items) > MAX_WORLDS:
        raise ShapeformError(f"{spec[:60]}: {len(items):,} worlds, at most {MAX_WORLDS:,}")
    worlds, cells = [], 0
    for item in items:
        worlds.append(load_world(item))
        cells += worlds[-1].height * worlds[-1].width
        if cells > MAX_SET_CELLS:
            raise ShapeformError(f"{spec[:60]}: the worlds hold more than "
                                 f"{MAX_SET_CELLS:,} cells together")
    return worlds


def load_world_set(spec: str, shape: Shape, held_out: str = "",
                   training: bool = True) -> list[World]:
    """The worlds ``spec`` names, for ``shape``. For ``training``, the held-out worlds
    (Fig. 6's and ``held_out``'s) are left out of a random set and refused in a listed
    one; an evaluation set keeps whatever it names."""
    _check_spec(spec)
    held = held_out_set(held_out) if training else set()
    if spec == RANDOM_PREFIX or spec.startswith(RANDOM_PREFIX + ":"):
        return generate(parse_random(spec), shape, held, spec)
    worlds = load_listed(spec)
    if len(worlds) > MAX_WORLDS:
        raise ShapeformError(f"{spec}: {len(worlds):,} worlds, at most {MAX_WORLDS:,}")
    for world in worlds:
        if world in held:
            raise ShapeformError(f"{spec}: {world.name} is a held-out world (Fig. 6's, or "
                                 "one named by --held-out) and may not be trained on")
    return worlds


def held_out_random(params: RandomWorlds, shape: Shape, training: Sequence[World]
                    ) -> list[World]:
    """Evaluation worlds from the generator that are in neither the training set nor the
    held-out Fig. 6 worlds."""
    return generate(params, shape, set(training) | held_out_set())


def nearest_distance(world: World, others: Iterable[World]) -> int:
    """The fewest cells in which ``world`` differs from one of ``others`` of its size
    (a large number if none has its size)."""
    best = world.height * world.width + 1
    for other in others:
        if other.blocked.shape == world.blocked.shape:
            best = min(best, int((other.blocked != world.blocked).sum()))
    return best
