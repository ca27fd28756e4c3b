"""Shape formation as a PettingZoo ``ParallelEnv``.

A group of ``n`` anonymous agents on a grid must gather into a prescribed shape anywhere in
the world (``../shared/spec/SEMANTICS.md``). This environment is the simulator contract
itself: it observes, steps and tests for the goal with ``shapeform.reference``'s
``observe``, ``step`` and ``is_goal``, the functions the numba kernels are held equal to.

Arguments: ``shape`` (a built-in name, an ASCII file or a ``Shape``), ``world`` (``WxH``,
a built-in name, an ASCII file or a ``World``), ``max_cycles`` (at least 1),
``symmetric`` (rotations and reflections of the shape also count as the goal) and
``render_mode``. Bad arguments raise ``shapeform.errors.ShapeformError``, a
``ValueError``, in one line.

Agents: ``agent_0 .. agent_{n-1}``, ``n`` the number of cells of the shape. Agent ``i``'s
actions are carried out ``i``-th in every step.

Action space: ``Discrete(5)``: 0 up, 1 right, 2 down, 3 left, 4 wait. A live agent missing
from the action dict waits; an action outside ``0..4`` raises ``ShapeformError``.

Observation space: ``Discrete(6561)``: the code ``sum_k c_k 3**k`` of the 8 cells around the
agent (NW, N, NE, E, SE, S, SW, W), each ``0`` empty, ``1`` another agent, ``2`` blocked.

Reward: every agent receives 1 on the step that forms the shape, else 0. The episode then
terminates for all agents; it is truncated after ``max_cycles`` steps.

Starting state: ``n`` distinct free cells chosen uniformly, in random order. An episode
whose start is already a goal terminates on its first step with reward 0.

State: ``state()`` is ``int64[n, 2]``, the agents' ``(row, col)`` in agent order.

Seeding: all randomness flows through one ``numpy`` generator seeded by
``reset(seed=...)``; the same seed and actions give the same episode.

Rendering: ``render_mode="ansi"`` returns the grid as text (agents as digits/letters, ``#``
blocked, ``.`` free); ``"rgb_array"`` returns an ``uint8`` image, ``CELL`` pixels a cell
(``shapeform.env.render``).

Version history: v0, first release.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.spaces import Discrete
from pettingzoo import ParallelEnv

from shapeform import reference
from shapeform.env.render import draw_frame, draw_image
from shapeform.errors import ShapeformError
from shapeform.task import N_ACTIONS, N_OBS
from shapeform.world import Shape, World, check_task, load_shape, load_world, validate_world

RENDER_MODES = ("ansi", "rgb_array")
WAIT = 4


class ShapeFormationEnv(ParallelEnv):
    """Parallel shape-formation environment (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "shapeform_v0",
                                          "render_modes": list(RENDER_MODES),
                                          "is_parallelizable": True}

    def __init__(self, shape: str | Shape = "line2", world: str | World = "5x5",
                 max_cycles: int = 1000, symmetric: bool = False,
                 render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ShapeformError(f"render_mode {render_mode!r}: use one of {RENDER_MODES}")
        if isinstance(max_cycles, bool) or not isinstance(max_cycles, (int, np.integer)) \
                or max_cycles < 1:
            raise ShapeformError(f"max_cycles {max_cycles!r}: must be a whole number >= 1")
        self.world = validate_world(world) if isinstance(world, World) else load_world(world)
        self.shape = shape if isinstance(shape, Shape) else load_shape(shape)
        check_task(self.world, self.shape, symmetric)
        self.symmetric = bool(symmetric)
        self.max_cycles = int(max_cycles)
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

    def is_goal(self) -> bool:
        """True if the agents now form the shape (``reference.is_goal``, the contract's)."""
        return reference.is_goal(self.world, self.shape, self.positions, self.symmetric)

    def _observations(self) -> dict[str, int]:
        codes = reference.observe(self.world, self.positions)
        return {a: int(codes[i]) for i, a in enumerate(self.possible_agents) if a in self.agents}

    def _joint_action(self, actions: dict[str, Any]) -> list[int]:
        joint = []
        for agent in self.possible_agents:
            u = actions.get(agent, WAIT)
            if not 0 <= int(u) < N_ACTIONS:
                raise ShapeformError(f"{agent}: action {u!r} is not one of 0..{N_ACTIONS - 1}")
            joint.append(int(u))
        return joint

    def reset(self, seed: int | None = None,
              options: dict | None = None) -> tuple[dict[str, int], dict[str, dict]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        free = self.world.free_cells()
        chosen = self._rng.choice(len(free), size=self.shape.n, replace=False)
        self.positions = [free[int(k)] for k in chosen]
        self.agents = list(self.possible_agents)
        self.cycles = 0
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            return {}, {}, {}, {}, {}
        joint = self._joint_action(actions)
        start_goal = self.is_goal()
        self.positions = reference.step(self.world, self.positions, joint)
        self.cycles += 1
        formed = self.is_goal()
        done = start_goal or formed
        reward = 1.0 if formed and not start_goal else 0.0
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

    def render(self) -> str | np.ndarray | None:
        if self.render_mode is None:
            return None
        if self.render_mode == "ansi":
            return draw_frame(self.world, self.positions)
        return draw_image(self.world, self.positions, formed=self.is_goal())

    def close(self) -> None:
        pass


def parallel_env(**kwargs: Any) -> ShapeFormationEnv:
    """PettingZoo's conventional constructor name."""
    return ShapeFormationEnv(**kwargs)
