"""Plain-Python twin of ``shapeform.kernels.vector``: groups stepped one after another.

A group is its agents' cells, its list of free cells (row-major at a seeded reset, then
shuffled in place by its random starts), its SplitMix64 stream, whether its start is
already a goal, and its step count. It observes, steps and tests for the goal with the
contract's own ``observe``, ``step`` and ``is_goal`` (``reference.simulator``), and draws
its starts exactly as the kernel does (a partial Fisher-Yates shuffle of the free list, one
draw per agent), so a seeded run gives the same numbers in both.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from shapeform.reference.simulator import SplitMix64, is_goal, observe, step
from shapeform.world import Shape, World

Cell = tuple[int, int]


@dataclass
class Group:
    """One group of the vector environment (see the module docstring)."""

    rng: SplitMix64
    free: list[Cell]
    cells: list[Cell] = field(default_factory=list)
    start_goal: bool = False
    cycles: int = 0


@dataclass(frozen=True)
class GroupStep:
    """What one step of one group gives: as ``kernels.vector.step_groups`` writes it."""

    obs: list[int]
    reward: float
    terminated: bool
    truncated: bool
    final_obs: list[int] | None


def seeded_group(world: World, state: int) -> Group:
    """A group at a seeded reset: the stream at ``state``, the free cells row-major."""
    return Group(rng=SplitMix64(state), free=world.free_cells())


def start(world: World, shape: Shape, symmetric: bool, group: Group) -> list[int]:
    """A fresh random start for ``group``; returns its observations."""
    free, m = group.free, len(group.free)
    for i in range(shape.n):
        j = i + int(group.rng.uniform01() * (m - i))
        free[i], free[j] = free[j], free[i]
    group.cells = free[: shape.n]
    group.start_goal = is_goal(world, shape, group.cells, symmetric)
    group.cycles = 0
    return observe(world, group.cells)


def step_group(world: World, shape: Shape, symmetric: bool, max_cycles: int, group: Group,
               actions: list[int]) -> GroupStep:
    """One step of ``group``, restarting it at once if it ends (the same-step autoreset)."""
    group.cells = step(world, group.cells, actions)
    group.cycles += 1
    formed = is_goal(world, shape, group.cells, symmetric)
    done = group.start_goal or formed
    reward = 1.0 if formed and not group.start_goal else 0.0
    truncated = not done and group.cycles >= max_cycles
    obs = observe(world, group.cells)
    if not (done or truncated):
        return GroupStep(obs, reward, done, truncated, None)
    return GroupStep(start(world, shape, symmetric, group), reward, done, truncated, obs)


def step_groups(world: World, shape: Shape, symmetric: bool, max_cycles: int,
                groups: list[Group], actions: list[list[int]]) -> list[GroupStep]:
    """Twin of ``kernels.vector.step_groups``: every group's step, in group order."""
    return [step_group(world, shape, symmetric, max_cycles, g, a)
            for g, a in zip(groups, actions)]
