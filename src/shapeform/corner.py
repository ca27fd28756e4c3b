"""Where a group forms its shape: the corner report (``shapeform corner``'s library).

The paper (section V-A, Fig. 3) found that trained groups meet in one corner of the grid,
a different one per group, and mirrored its corner obstacle worlds (Fig. 6 a, b) to the
corner each group preferred. This module runs a policy from many random starts and
classifies where each final formation lies, by the bounding box of the agents' cells
against the grid's outer walls (obstacles are not walls here):

- a corner ``tl``, ``tr``, ``bl``, ``br``: the box touches both walls of that corner;
- along a wall ``top``, ``bottom``, ``left``, ``right``: it touches that wall and no
  corner's pair (a box touching two opposite walls only is named by the first of
  top, bottom, left, right);
- ``elsewhere``: it touches no wall;
- ``unfinished``: the episode reached the step cap before forming the shape (censored).

A box touching several corners (a shape as wide or as tall as the grid) counts for the
first of tl, tr, bl, br. The *preferred corner* is the corner with the most formations
(ties: the first in that order); a group that never forms in a corner (the paper saw HQL
groups converge on a wall) gets the corner whose two walls hold the most formations
(``basis: walls``), and one that never touches a wall gets ``tl`` (``basis: none``).

Episodes use the evaluation streams (``shapeform.evaluate``): for the same policy, seed
and episode count, the step counts are exactly those of ``shapeform evaluate``. A ``q``
(HQL) policy acts epsilon-greedily unless ``greedy``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.evaluate import episode_steps, iter_episode_steps
from shapeform.policy import Policy
from shapeform.task import Task
from shapeform.world import CORNERS, World

WALLS = ("top", "bottom", "left", "right")
REGIONS = CORNERS + WALLS + ("elsewhere", "unfinished")
CORNER_WALLS = {"tl": ("top", "left"), "tr": ("top", "right"),
                "bl": ("bottom", "left"), "br": ("bottom", "right")}
DEFAULT_EPISODES = 1000
CORNER_MAX_STEPS = 1_000_000
"""The corner report's step cap: where formations end is read from episodes that end, so a
lower cap than ``evaluate.DEFAULT_MAX_STEPS`` (a censored episode counts as unfinished)."""


def classify(cells: list[tuple[int, int]], world: World) -> str:
    """The region (see the module docstring) of a formation on ``cells``."""
    rows = [r for r, _ in cells]
    cols = [c for _, c in cells]
    touches = {"top": min(rows) == 0, "bottom": max(rows) == world.height - 1,
               "left": min(cols) == 0, "right": max(cols) == world.width - 1}
    for corner in CORNERS:
        a, b = CORNER_WALLS[corner]
        if touches[a] and touches[b]:
            return corner
    for wall in WALLS:
        if touches[wall]:
            return wall
    return "elsewhere"


@dataclass(frozen=True)
class CornerReport:
    """Counts of final formations per region, and the preferred corner."""

    counts: dict[str, int]
    episodes: int
    preferred: str
    basis: str
    world: str
    seed: int
    greedy: bool
    max_steps: int

    def as_dict(self) -> dict:
        return asdict(self)

    def to_text(self) -> str:
        mode = ", greedy" if self.greedy else ""
        head = f"where {self.episodes} episodes ended (world {self.world}, seed {self.seed}"
        lines = [f"{head}{mode}):"]
        for region in REGIONS:
            k = self.counts[region]
            lines.append(f"  {region:<10} {k:>7}  {100.0 * k / max(self.episodes, 1):5.1f} %")
        lines.append(f"preferred corner: {self.preferred} (basis: {self.basis})")
        return "\n".join(lines)


def formation_episodes(task: Task, policy: Policy | None, episodes: int, seed: int,
                       max_steps: int = CORNER_MAX_STEPS, greedy: bool = False
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``(raw steps, final cells)``: raw steps as ``evaluate.episode_steps`` (censored
    ``-1 - max_steps``; the same episodes, through its block loop), final cells
    int64[episodes, n, 2] as (row, col)."""
    return _cells(task, episode_steps(task, policy, episodes, seed, max_steps, greedy,
                                      finals=True))


def _cells(task: Task, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(raw steps, final cells as (row, col))`` of ``run_block``'s rows with finals."""
    pos = rows[:, 1:]
    wp = task.padded_width
    return rows[:, 0].copy(), np.stack([pos // wp - 1, pos % wp - 1], axis=-1)


def regions_of(task: Task, raw: np.ndarray, cells: np.ndarray) -> list[str]:
    """The region of each episode's end (``unfinished`` for a censored one)."""
    return ["unfinished" if s < 0 else classify([tuple(x) for x in c], task.world)
            for s, c in zip(raw, cells)]


def preferred_corner(counts: dict[str, int]) -> tuple[str, str]:
    """``(corner, basis)`` from region counts (see the module docstring)."""
    best = max(CORNERS, key=lambda c: (counts[c], -CORNERS.index(c)))
    if counts[best] > 0:
        return best, "corner"
    wall_score = {c: counts[CORNER_WALLS[c][0]] + counts[CORNER_WALLS[c][1]] for c in CORNERS}
    best = max(CORNERS, key=lambda c: (wall_score[c], -CORNERS.index(c)))
    if wall_score[best] > 0:
        return best, "walls"
    return "tl", "none"


def corner_report(task: Task, policy: Policy | None, episodes: int = DEFAULT_EPISODES,
                  seed: int = 0, max_steps: int = CORNER_MAX_STEPS,
                  greedy: bool = False,
                  on_block: Callable[[int], None] | None = None) -> CornerReport:
    """Run ``episodes`` random starts of ``policy`` in ``task`` and count where they end,
    block by block in constant memory (``on_block(k)`` after each block of ``k``)."""
    if episodes < 1:
        raise ShapeformError(f"--episodes must be at least 1 (got {episodes})")
    if max_steps < 1:
        raise ShapeformError(f"--max-steps must be at least 1 (got {max_steps})")
    counts = {region: 0 for region in REGIONS}
    for rows in iter_episode_steps(task, policy, episodes, seed, max_steps, greedy, on_block,
                                   finals=True):
        for region in regions_of(task, *_cells(task, rows)):
            counts[region] += 1
    preferred, basis = preferred_corner(counts)
    return CornerReport(counts=counts, episodes=episodes, preferred=preferred, basis=basis,
                        world=task.world.name, seed=seed, greedy=greedy, max_steps=max_steps)
