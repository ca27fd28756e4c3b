"""A task (a world and a goal shape) compiled to the flat arrays the kernels take.

The kernels work on a *padded* grid: the world with a one-cell border of blocked cells
around it, flattened row-major, so that a neighbour or a move is a constant offset and
needs no bounds test. A padded cell holds ``0`` empty, ``1`` an agent, ``2`` blocked:
exactly the observation alphabet of SEMANTICS.md, so an agent's observation code is
``sum_k grid[p + NBR[k]] * 3**k``.

Goal test: a configuration equals ``S + d`` for a variant ``S`` of the shape iff the agent
that comes first in row-major order sits on the first cell of ``S + d`` (its *anchor*), the
whole of ``S + d`` lies inside the grid, and every cell of ``S + d`` is occupied (there are
exactly ``n`` agents, so all occupied means equal).

A *world set* (``make_world_set_task``) is compiled the same way, onto one canvas: its
worlds stacked top to bottom, each followed by a row of obstacles, all as wide as the
widest (narrower ones filled out with obstacles). An agent can never cross from one world
into another, and a goal placement that reaches into another world or a filler cell is
refused by the occupancy test, so the one-world kernels run on the canvas unchanged; only a
random start first draws the world (``kernels.simulator.random_start_in``). ``bounds``
says which free cells belong to which world.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.kernels.rules import KernelTask
from shapeform.perturbations import OFF, Perturbations
from shapeform.world import Shape, World, check_task, placements

N_OBS = 3**8
"""Number of observation codes (paper: 6561 for 8 neighbours of 3 states each)."""
N_ACTIONS = 5
"""Actions: 0 up, 1 right, 2 down, 3 left, 4 wait."""
ACTION_NAMES = ("up", "right", "down", "left", "wait")
NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))
"""Observation order: NW, N, NE, E, SE, S, SW, W."""
MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1), (0, 0))
EMPTY, AGENT, BLOCKED = 0, 1, 2


@dataclass(frozen=True, eq=False)
class Task:
    """The arrays that describe one world and shape to the kernels.

    grid0:        int8[(H+2)*(W+2)], padded grid without agents (0 free, 2 blocked).
    free_idx:     int64[n_free], padded flat indices of the free cells, row-major.
    nbr:          int64[8], flat offsets of the 8 observed neighbours.
    moves:        int64[5], flat offsets of the 5 actions.
    goal_offsets: int64[V, n], for each goal variant the flat offsets of its cells from its
                  anchor (row 0 first, so ``goal_offsets[v, 0] == 0``).
    goal_info:    int64[V, 3], for each variant: anchor column, width, height.
    bounds:       int64[K+1], world ``w``'s free cells are ``free_idx[bounds[w]:bounds[w+1]]``
                  (``[0, n_free]`` for one world).
    placements:   int64[P, n], the padded cells of every placement of every goal variant
                  inside the world(s), grouped by world (for near-goal training starts).
    pbounds:      int64[K+1], world ``w``'s placements are ``placements[pbounds[w]:
                  pbounds[w+1]]``.
    worlds:       the ``K`` worlds of a world set (empty for one world, the task's
                  ``world``; for a set, ``world`` is the canvas).
    perturbations: the run's transition and observation noise (``shapeform.perturbations``;
                  off by default); the kernels take it as its own argument,
                  ``perturbations.kernel()``.
    """

    world: World
    shape: Shape
    symmetric: bool
    grid0: np.ndarray
    free_idx: np.ndarray
    nbr: np.ndarray
    moves: np.ndarray
    goal_offsets: np.ndarray
    goal_info: np.ndarray
    bounds: np.ndarray
    placements: np.ndarray
    pbounds: np.ndarray
    worlds: tuple[World, ...] = ()
    perturbations: Perturbations = OFF

    def perturbed(self, perturbations: Perturbations) -> Task:
        """The same task under ``perturbations``."""
        return dataclasses.replace(self, perturbations=perturbations)

    @property
    def n_worlds(self) -> int:
        return max(1, len(self.worlds))

    @property
    def n_agents(self) -> int:
        return self.shape.n

    @property
    def padded_width(self) -> int:
        return self.world.width + 2

    def kernel(self, free_idx: np.ndarray | None = None) -> KernelTask:
        """The task as the kernels take it: one ``kernels.rules.KernelTask`` value, so that a
        caller writes ``kernels.steps_to_goal(task.kernel(), cum, ...)``.

        ``free_idx`` is a fresh copy of the task's on every call (the kernels' random
        starts shuffle it in place, and the task's own array must stay in row-major
        order), unless the caller passes its own array to carry a run's shuffle across
        calls (HQL's chunks). The kernels copy ``grid0`` themselves.
        """
        return KernelTask(self.grid0, self.free_idx.copy() if free_idx is None else free_idx,
                          self.bounds, self.nbr, self.moves, self.goal_offsets,
                          self.goal_info, self.placements, self.pbounds,
                          int(self.padded_width), int(self.world.width),
                          int(self.world.height))

    def to_flat(self, cell: tuple[int, int]) -> int:
        """Padded flat index of the world cell ``(row, col)``."""
        return (cell[0] + 1) * self.padded_width + cell[1] + 1

    def to_cell(self, flat: int) -> tuple[int, int]:
        """World cell ``(row, col)`` of a padded flat index."""
        r, c = divmod(int(flat), self.padded_width)
        return (r - 1, c - 1)


def make_task(world: World, shape: Shape, symmetric: bool = False) -> Task:
    """Compile ``world`` and ``shape`` (validated: the shape must fit) to kernel arrays.

    ``symmetric`` also accepts the shape's rotations and reflections as goals.
    """
    check_task(world, shape, symmetric)
    wp = world.width + 2
    padded = np.full((world.height + 2, wp), BLOCKED, dtype=np.int8)
    padded[1:-1, 1:-1] = np.where(world.blocked, BLOCKED, EMPTY)
    grid0 = padded.ravel().copy()
    free_idx = np.array([(r + 1) * wp + c + 1 for r, c in world.free_cells()], dtype=np.int64)
    nbr = np.array([dr * wp + dc for dr, dc in NEIGHBOURS], dtype=np.int64)
    moves = np.array([dr * wp + dc for dr, dc in MOVES], dtype=np.int64)
    variants = shape.variants(symmetric)
    goal_offsets = np.zeros((len(variants), shape.n), dtype=np.int64)
    goal_info = np.zeros((len(variants), 3), dtype=np.int64)
    for v, cells in enumerate(variants):
        ar, ac = cells[0]
        goal_offsets[v] = [(r - ar) * wp + (c - ac) for r, c in cells]
        goal_info[v] = (ac, 1 + max(c for _, c in cells), 1 + max(r for r, _ in cells))
    bounds = np.array([0, len(free_idx)], dtype=np.int64)
    goal_cells = goal_placements(world, shape, symmetric)
    return Task(world, shape, symmetric, grid0, free_idx, nbr, moves, goal_offsets, goal_info,
                bounds, goal_cells, np.array([0, len(goal_cells)], dtype=np.int64))


def goal_placements(world: World, shape: Shape, symmetric: bool) -> np.ndarray:
    """int64[P, n]: the padded cells of every goal placement (``world.placements``: every
    translate of every variant on free cells inside the world), ordered by anchor cell,
    then variant (so by world on a canvas)."""
    wp = world.width + 2
    cells = placements(world, shape, symmetric)
    flat = np.array([[(r + 1) * wp + c + 1 for r, c in p] for p in cells],
                    dtype=np.int64).reshape(-1, shape.n)
    return flat[np.argsort(flat[:, 0], kind="stable")]


def make_world_set_task(worlds: Sequence[World], shape: Shape, symmetric: bool = False,
                        name: str = "world set") -> Task:
    """Compile a set of worlds (each validated against ``shape``) onto one canvas (see the
    module docstring): a random start draws one of them uniformly. One world gives
    ``make_task``'s task."""
    if not worlds:
        raise ShapeformError(f"{name}: the world set is empty")
    if len(worlds) == 1:
        return make_task(worlds[0], shape, symmetric)
    for world in worlds:
        check_task(world, shape, symmetric)
    width = max(w.width for w in worlds)
    rows = []
    for world in worlds:
        block = np.ones((world.height + 1, width), dtype=bool)
        block[:world.height, :world.width] = world.blocked
        rows.append(block)
    canvas = World(np.concatenate(rows)[:-1], name=name)
    task = make_task(canvas, shape, symmetric)
    bounds = np.cumsum([0] + [w.n_free for w in worlds]).astype(np.int64)
    # a placement belongs to the world of its cells; a shape with a gap can also fit the
    # canvas across a separator row (its gap on the row), in no world: such placements are
    # dropped (no start puts agents in two worlds, so no episode reaches them)
    cell_world = np.searchsorted(bounds, np.searchsorted(task.free_idx, task.placements),
                                 side="right") - 1
    inside = np.all(cell_world == cell_world[:, :1], axis=1)
    world_of = cell_world[inside, 0]
    pbounds = np.searchsorted(world_of, np.arange(len(worlds) + 1)).astype(np.int64)
    return dataclasses.replace(task, bounds=bounds, placements=task.placements[inside],
                               pbounds=pbounds, worlds=tuple(worlds))
