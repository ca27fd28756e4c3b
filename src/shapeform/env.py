"""Shape formation as a PettingZoo ``ParallelEnv``.

A group of ``n`` anonymous agents on a grid must gather into a prescribed shape anywhere in
the world (``../shared/spec/SEMANTICS.md``). This environment is the same simulator as the
kernels (it steps through ``shapeform.reference``, the contract's plain-Python reading),
packaged for other libraries.

Agents: ``agent_0 .. agent_{n-1}``, ``n`` the number of cells of the shape. Agent ``i``'s
actions are carried out ``i``-th in every step.

Action space: ``Discrete(5)``: 0 up, 1 right, 2 down, 3 left, 4 wait.

Observation space: ``Discrete(6561)``: the code ``sum_k c_k 3**k`` of the 8 cells around the
agent (NW, N, NE, E, SE, S, SW, W), each ``0`` empty, ``1`` another agent, ``2`` blocked.

Reward: every agent receives 1 on the step that forms the shape, else 0. The episode then
terminates for all agents; it is truncated after ``max_cycles`` steps.

Starting state: ``n`` distinct free cells chosen uniformly, in random order. An episode
whose start is already a goal terminates on its first step with reward 0.

Seeding: all randomness flows through one ``numpy`` generator seeded by
``reset(seed=...)``.

Rendering: ``render_mode="ansi"`` returns the grid as text (agents as digits/letters, ``#``
blocked, ``.`` free); ``"rgb_array"`` returns an ``uint8`` image, ``CELL`` pixels a cell.

Registered as ``shapeform/ShapeFormation-v0`` with PettingZoo's parallel registry
(``pettingzoo.make("parallel", "shapeform/ShapeFormation-v0", shape="square4",
world="7x7")``).

Version history: v0, first release.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.spaces import Discrete
from pettingzoo import ParallelEnv

from shapeform import reference
from shapeform.task import N_ACTIONS, N_OBS
from shapeform.world import load_shape, load_world, placements

CELL = 16
ENV_ID = "shapeform/ShapeFormation-v0"
_COLOURS = {"free": (235, 235, 235), "blocked": (40, 40, 40), "goal": (250, 215, 120)}


def agent_label(i: int) -> str:
    """One character for agent ``i`` in ASCII frames."""
    alphabet = "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
    return alphabet[i] if i < len(alphabet) else "*"


def draw_frame(world, positions) -> str:
    """The world as text with agents drawn at ``positions``."""
    rows = [["#" if b else "." for b in row] for row in world.blocked]
    for i, (r, c) in enumerate(positions):
        rows[r][c] = agent_label(i)
    return "\n".join("".join(row) for row in rows)


class ShapeFormationEnv(ParallelEnv):
    """Parallel shape-formation environment (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "shapeform_v0", "render_modes": ["ansi", "rgb_array"],
                "is_parallelizable": True}

    def __init__(self, shape: str = "line2", world: str = "5x5", max_cycles: int = 1000,
                 symmetric: bool = False, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.world = load_world(world)
        self.shape = load_shape(shape)
        self.symmetric = symmetric
        self.goals = frozenset(frozenset(p) for p in placements(self.world, self.shape,
                                                                 symmetric))
        if self.shape.n > self.world.n_free or not self.goals:
            raise ValueError(f"shape {shape} does not fit in world {world}")
        self.max_cycles = max_cycles
        self.render_mode = render_mode
        self.possible_agents = [f"agent_{i}" for i in range(self.shape.n)]
        self._observation_spaces = {a: Discrete(N_OBS) for a in self.possible_agents}
        self._action_spaces = {a: Discrete(N_ACTIONS) for a in self.possible_agents}
        self.agents: list[str] = []
        self.positions: list[tuple[int, int]] = []
        self.cycles = 0
        self._rng = np.random.default_rng()

    def observation_space(self, agent: str) -> Discrete:
        """The same space object every call (PettingZoo's API test requires it)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> Discrete:
        return self._action_spaces[agent]

    def _observations(self) -> dict[str, int]:
        codes = reference.observe(self.world, self.positions)
        return {a: int(codes[i]) for i, a in enumerate(self.possible_agents) if a in self.agents}

    def is_goal(self) -> bool:
        return frozenset(self.positions) in self.goals

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        free = self.world.free_cells()
        chosen = self._rng.choice(len(free), size=self.shape.n, replace=False)
        self.positions = [free[int(k)] for k in chosen]
        self.agents = list(self.possible_agents)
        self.cycles = 0
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            return {}, {}, {}, {}, {}
        joint = [int(actions.get(a, 4)) for a in self.possible_agents]
        start_goal = self.is_goal()
        self.positions = reference.step(self.world, self.positions, joint)
        self.cycles += 1
        done = start_goal or self.is_goal()
        reward = 1.0 if self.is_goal() and not start_goal else 0.0
        truncated = not done and self.cycles >= self.max_cycles
        observations = self._observations()
        live = list(self.agents)
        rewards = {a: reward for a in live}
        terminations = {a: done for a in live}
        truncations = {a: truncated for a in live}
        infos: dict[str, dict] = {a: {} for a in live}
        if done or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The global state: the agents' ``(row, col)``, in agent order (int64, n x 2)."""
        return np.array(self.positions, dtype=np.int64).reshape(-1, 2)

    def render(self):
        if self.render_mode is None:
            return None
        if self.render_mode == "ansi":
            return draw_frame(self.world, self.positions)
        image = np.zeros((self.world.height * CELL, self.world.width * CELL, 3), np.uint8)
        image[:] = _COLOURS["free"]
        for r in range(self.world.height):
            for c in range(self.world.width):
                if self.world.blocked[r, c]:
                    image[r * CELL:(r + 1) * CELL, c * CELL:(c + 1) * CELL] = _COLOURS["blocked"]
        colour = _COLOURS["goal"] if self.is_goal() else None
        for i, (r, c) in enumerate(self.positions):
            hue = colour or tuple(int(v) for v in (60 + (97 * i) % 180, 90, 200 - (53 * i) % 150))
            image[r * CELL + 2:(r + 1) * CELL - 2, c * CELL + 2:(c + 1) * CELL - 2] = hue
        return image

    def close(self) -> None:
        pass


def parallel_env(**kwargs: Any) -> ShapeFormationEnv:
    """PettingZoo's conventional constructor name."""
    return ShapeFormationEnv(**kwargs)


def register_env() -> None:
    """Register ``ENV_ID`` with PettingZoo's parallel registry (idempotent)."""
    from pettingzoo import parallel_registry, register

    if ENV_ID not in parallel_registry:
        register("parallel", ENV_ID, entry_point="shapeform.env:parallel_env", max_cycles=1000)


register_env()
