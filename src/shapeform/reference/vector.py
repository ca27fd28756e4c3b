"""Plain-Python twin of ``shapeform.kernels.vector``: instances stepped one after another.

An instance is its agents' cells, its list of free cells (row-major at a seeded reset, then
shuffled in place by its random starts), its SplitMix64 stream, whether its start is
already a goal, its step count and how many goal starts it drew again (a start that is a
goal is drawn again, up to ``GOAL_REDRAWS`` times in a row, as in the kernel). It observes, steps and tests for the goal with the
contract's own ``observe``, ``step`` and ``is_goal`` (``reference.simulator``), and draws
its starts exactly as the kernel does (a partial Fisher-Yates shuffle of the free list, one
draw per agent), so a seeded run gives the same numbers in both.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from shapeform.kernels.vector import GOAL_REDRAWS  # the one bound both sides keep
from shapeform.perturbations import OFF, Perturbations
from shapeform.reference.simulator import SplitMix64, executed, is_goal, read, step
from shapeform.world import Shape, World

Cell = tuple[int, int]


@dataclass
class Instance:
    """One instance of the vector environment (see the module docstring)."""

    rng: SplitMix64
    free: list[Cell]
    cells: list[Cell] = field(default_factory=list)
    start_goal: bool = False
    cycles: int = 0
    goal_starts: int = 0
    noise: Perturbations = OFF
    frozen: list[int] = field(default_factory=list)

    def observe(self, world: World) -> list[int]:
        """Every agent's reading, agent after agent (``reference.simulator.read``)."""
        return [read(world, self.cells, i, self.noise, self.rng) for i in range(len(self.cells))]


@dataclass(frozen=True)
class InstanceStep:
    """What one step of one instance gives: as ``kernels.vector.step_instances`` writes it."""

    obs: list[int]
    reward: float
    terminated: bool
    truncated: bool
    final_obs: list[int] | None


def seeded_instance(world: World, state: int,
                    noise: Perturbations = OFF) -> Instance:
    """An instance at a seeded reset: the stream at ``state``, the free cells row-major,
    under ``noise``."""
    return Instance(rng=SplitMix64(state), free=world.free_cells(), noise=noise)


def start(world: World, shape: Shape, symmetric: bool, instance: Instance) -> list[int]:
    """A fresh random start for ``instance``, drawn again while it is a goal (at most
    ``GOAL_REDRAWS`` times); returns its observations."""
    free, m = instance.free, len(instance.free)
    for redraw in range(GOAL_REDRAWS + 1):
        for i in range(shape.n):
            j = i + int(instance.rng.uniform01() * (m - i))
            free[i], free[j] = free[j], free[i]
        instance.cells = free[: shape.n]
        instance.start_goal = is_goal(world, shape, instance.cells, symmetric)
        if not instance.start_goal:
            break
        if redraw < GOAL_REDRAWS:
            instance.goal_starts += 1
    instance.frozen = [0] * shape.n
    instance.cycles = 0
    return instance.observe(world)


def step_instance(world: World, shape: Shape, symmetric: bool, max_cycles: int,
                  instance: Instance, actions: list[int]) -> InstanceStep:
    """One step of ``instance``, restarting it at once if it ends (the same-step autoreset)."""
    done_actions = executed(actions, instance.frozen, instance.noise, instance.rng)
    instance.cells = step(world, instance.cells, done_actions)
    instance.cycles += 1
    formed = is_goal(world, shape, instance.cells, symmetric)
    done = instance.start_goal or formed
    reward = 1.0 if formed and not instance.start_goal else 0.0
    truncated = not done and instance.cycles >= max_cycles
    obs = instance.observe(world)
    if not (done or truncated):
        return InstanceStep(obs, reward, done, truncated, None)
    return InstanceStep(start(world, shape, symmetric, instance), reward, done, truncated, obs)


def step_instances(world: World, shape: Shape, symmetric: bool, max_cycles: int,
                   instances: list[Instance], actions: list[list[int]]) -> list[InstanceStep]:
    """Twin of ``kernels.vector.step_instances``: every instance's step, in instance order."""
    return [step_instance(world, shape, symmetric, max_cycles, g, a)
            for g, a in zip(instances, actions)]
