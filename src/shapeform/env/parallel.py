"""Shape formation as a PettingZoo ``ParallelEnv``.

A group of ``n`` anonymous agents on a grid must gather into a prescribed shape anywhere in
the world (``../shared/spec/SEMANTICS.md``): the simulator contract, stepped by the numba
kernels of ``shapeform.kernels.vector`` (``start_instance``, ``step_instance``: the goal test and
the reward and termination of ``shapeform.kernels.rules``), which the tests hold equal to
the contract's plain-Python reading (``shapeform.reference``).

| | |
|---|---|
| Import | ``from shapeform.env import parallel_env`` |
| Agents | ``n`` = the shape's cells: ``agent_0 .. agent_{n-1}`` |
| Action space | ``Discrete(5)`` |
| Observation space | ``Discrete(6561)`` (``observation="code"``, the default); ``MultiDiscrete(full((3, 3), 3), int8)`` (``observation="view"``); ``Box(0, 1, (24,), float32)`` (``observation="onehot"``, the form for deep-RL libraries) |
| Reward | 1.0 to every agent on the step that forms the shape, else 0.0 |
| State | ``int64[n, 2]``: the agents' ``(row, col)`` |
| Render modes | ``"ansi"``, ``"rgb_array"``, ``"human"`` |

Arguments: ``shape`` (a built-in name, an ASCII file or a ``Shape``), ``world`` (``WxH``,
a built-in name, an ASCII file or a ``World``), ``max_cycles`` (at least 1),
``symmetric`` (rotations and reflections of the shape also count as the goal),
``observation`` (``"code"``, ``"view"`` or ``"onehot"``), ``render_mode``, ``seed`` (see
Seeding) and ``perturbations`` (slips, sensor errors, asynchrony, stalls: a
``shapeform.perturbations.Perturbations``, a dict of its fields such as ``{"slip": 0.1}``,
or its ``spec`` text; off by default). Bad arguments raise
``shapeform.errors.ShapeformError``, a ``ValueError``, in one line.

Actions: 0 up, 1 right, 2 down, 3 left, 4 wait, carried out one agent at a time in agent
order (agent ``i`` ``i``-th). ``step`` takes a dict holding exactly the live agents, each
with a whole number in ``0..4``; anything else (out of range, not an integer, an unknown
or a missing agent) raises ``ShapeformError`` naming the agent and the value, and nothing
moves (``shapeform.env.actions``).

Observations (``shapeform.env.observation``): ``"code"``, an ``np.int64``, the code
``sum_k c_k 3**k`` of the 8 cells around the agent (NW, N, NE, E, SE, S, SW, W), each ``0``
empty, ``1`` another agent, ``2`` blocked; ``"view"``, the same cells as the ``int8[3, 3]``
window around the agent (its centre, the agent itself, ``1``); ``"onehot"``, the 8 cells
one-hot over their 3 states, a flat ``float32[24]`` (entry ``3 k + c_k`` is 1), which
Stable-Baselines3, SuperSuit's wrappers, PufferLib and RLlib take as it is.

Episode end: it terminates for all agents on the step that forms the shape (reward 1.0);
otherwise it is truncated for all agents after ``max_cycles`` steps, and each agent's info
then says so to libraries that read the older convention too:
``infos[agent]["TimeLimit.truncated"]`` is ``True`` (``False`` on a termination), as
Stable-Baselines3 reads it through SuperSuit's vector environments to bootstrap a
truncated episode. Then ``agents`` is empty; ``step({})`` returns empty dicts until the
next ``reset``.

Starting state: ``n`` distinct free cells chosen uniformly, in random order, drawn again
while they already form the shape. SEMANTICS.md counts such a start as an episode of 0
steps, which an environment cannot hand over (``reset`` returns no ``terminated``): a
client that counted the step it needed to end it would count 1. So the environment never
starts formed; it counts the goal starts it drew again, and ``reset``'s
``infos[agent]["goal_starts"]`` says how many came just before this start, to be counted
as 0-step episodes (steps to goal over the environment's episodes, with those zeros, is
then the metric ``shapeform.evaluate`` measures). Only a task in which (nearly) every
start is a goal (one agent, say) starts formed after ``kernels.vector.GOAL_REDRAWS``
draws; that episode ends after one step, without reward.

Perturbations: a chosen move may fail, an agent may wait or freeze, and every observation
returned is a sensor's reading (each cell misread independently); the stream below draws
them, in the order ``kernels.vector``'s module docstring lists.

Seeding: the one source of randomness, the random start, draws from a SplitMix64 stream.
``reset(seed=s)`` (``s`` a whole number >= 0) starts it at ``shapeform.seeding.
stream_state(s)`` and puts the free-cell list back in row-major order; ``reset()`` goes on
with the stream (so episodes after a seeded reset are reproducible too). The first reset
without a seed uses the constructor's ``seed`` (``ShapeFormationEnv(seed=s).reset()`` is
``reset(seed=s)``), or with none, the operating system's entropy. Wrappers that never pass
a seed to ``reset`` (SuperSuit's) are seeded so. A copy taken before the first reset
(pickled: SuperSuit's ``concat_vec_envs_v1`` makes its copies so) gets a stream of its own:
the ``k``-th copy (``k = 0, 1, ...``) of an environment whose stream key is ``K`` (``()``
for one built by the constructor) has key ``K + (seeding.COPY, k)`` and its first unseeded
reset starts at ``stream_state(s, *key)``; so the copies are distinct, and reproducible
for ``seed=s``. Instance ``i`` of ``shapeform.vector.VectorEnv(seed=s)`` is this
environment reset with seed ``s + i``, then reset without a seed after each episode.

Rendering: ``"ansi"`` returns the grid as text (agents as digits/letters, ``#`` blocked,
``.`` free); ``"rgb_array"`` an ``uint8`` image, ``CELL`` pixels a cell, the agents gold
once formed (``shapeform.env.render``); ``"human"`` shows that image in a matplotlib
window at ``metadata["render_fps"]`` frames a second (``shapeform.env.window``).

Version history: v1, revised: the ``"onehot"`` observation, the ``seed`` argument and
distinct copies, goal starts drawn again, ``TimeLimit.truncated`` in the infos. v1,
observations are ``np.int64`` (or views), actions are checked and a
missing agent is refused (v0 let it wait), human rendering, the kernels step it. v0, first
release.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.spaces import Discrete, Space
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils import parallel_to_aec

from shapeform.env.actions import joint_action
from shapeform.env.observation import check_observation, observation_space, observation_table
from shapeform.env.render import draw_frame, draw_image
from shapeform.env.window import Window
from shapeform.errors import ShapeformError
from shapeform.kernels.rules import goal_of
from shapeform.kernels.vector import (
    InstanceArrays,
    compiled,
    plain_task,
    start_instance,
    step_instance,
)
from shapeform.perturbations import Perturbations, as_perturbations
from shapeform.seeding import COPY, stream_state
from shapeform.task import N_ACTIONS, make_task
from shapeform.world import Shape, World, load_shape, load_world, validate_world

RENDER_MODES = ("ansi", "rgb_array", "human")
RENDER_FPS = 4


def seed_state(seed: Any) -> np.ndarray:
    """The ``uint64[1]`` start state of the environment's stream for ``seed``."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ShapeformError(f"seed {seed!r}: must be a whole number >= 0")
    return stream_state(int(seed))


def check_seed(seed: Any) -> int | None:
    """``seed`` as an ``int`` (or ``None``) if it is a seed, else a ``ShapeformError``."""
    if seed is not None:
        seed_state(seed)
    return None if seed is None else int(seed)


def fresh_state() -> np.ndarray:
    """A ``uint64[1]`` start state from the operating system's entropy (no seed given)."""
    return np.random.SeedSequence().generate_state(1, dtype=np.uint64)


def build_task(shape: str | Shape, world: str | World, symmetric: bool, max_cycles: Any,
               perturbations: Any = None):
    """The checked task of an environment's arguments (under ``perturbations``: see
    ``perturbations.as_perturbations``), and ``max_cycles`` as an int."""
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, (int, np.integer)) \
            or max_cycles < 1:
        raise ShapeformError(f"max_cycles {max_cycles!r}: must be a whole number >= 1")
    world = validate_world(world) if isinstance(world, World) else load_world(world)
    shape = shape if isinstance(shape, Shape) else load_shape(shape)
    noise = as_perturbations(perturbations, "perturbations")
    return make_task(world, shape, bool(symmetric)).perturbed(noise), int(max_cycles)


class ShapeFormationEnv(ParallelEnv):
    """Parallel shape-formation environment (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"name": "shapeform_v1",
                                          "render_modes": list(RENDER_MODES),
                                          "render_fps": RENDER_FPS,
                                          "is_parallelizable": True}

    def __init__(self, shape: str | Shape = "line2", world: str | World = "5x5",
                 max_cycles: int = 1000, symmetric: bool = False, observation: str = "code",
                 render_mode: str | None = None, seed: int | None = None,
                 perturbations: Perturbations | dict | str | None = None) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ShapeformError(f"render_mode {render_mode!r}: use one of {RENDER_MODES}")
        self.task, self.max_cycles = build_task(shape, world, symmetric, max_cycles,
                                                perturbations)
        self.perturbations = self.task.perturbations
        self.world, self.shape, self.symmetric = self.task.world, self.task.shape, bool(symmetric)
        self.observation = check_observation(observation)
        self._form = observation_table(observation)
        self.render_mode = render_mode
        self.seed = check_seed(seed)
        self._key: tuple[int, ...] = ()  # the stream key of an unseeded first reset
        self._copies = 0
        self.possible_agents = [f"agent_{i}" for i in range(self.shape.n)]
        self._observation_spaces = {a: observation_space(observation)
                                    for a in self.possible_agents}
        self._action_spaces = {a: Discrete(N_ACTIONS) for a in self.possible_agents}
        self.agents: list[str] = []
        self.cycles = 0
        t = self.task
        self._kernel_task = t.kernel()
        self._task_tuple = plain_task(self._kernel_task)  # kernels.vector: plain tuples
        self._perturb = tuple(t.perturbations.kernel())
        # the environment as the vector kernels' one instance: [1, ...] arrays
        n = self.shape.n
        self._instance = InstanceArrays(
            t.grid0.copy()[None, :], np.full((1, n), -1, dtype=np.int64),
            t.free_idx.copy()[None, :], np.zeros(1, dtype=np.uint64),
            np.zeros(1, dtype=np.bool_), np.zeros(1, dtype=np.int64),
            np.zeros(1, dtype=np.int64), np.zeros((1, n), dtype=np.int64))
        self._pos = self._instance.pos
        self._obs = np.zeros((1, n), dtype=np.int64)
        self._joint = np.zeros((1, n), dtype=np.int64)
        self._inst_tuple = tuple(self._instance)
        self._seeded = False
        self._bind()

    def _bind(self) -> None:
        """The compiled step and the window: what a copy builds again (they do not pickle)."""
        self._step = compiled(step_instance, self._task_tuple, self._inst_tuple, self._joint, 0,
                              self.max_cycles, self._obs, self._perturb)
        self._window = Window(RENDER_FPS, "shapeform") if self.render_mode == "human" else None

    def __getstate__(self) -> dict[str, Any]:
        """A copy (pickled, as SuperSuit's vector environments copy it): taken before the
        first reset, the ``k``-th copy gets a stream of its own (see Seeding)."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("_step", "_window")}
        if not self._seeded:
            state["_key"] = (*self._key, COPY, self._copies)
            state["_copies"] = 0
            self._copies += 1
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._inst_tuple = tuple(self._instance)  # the copy's own arrays
        self._bind()

    def observation_space(self, agent: str) -> Space:
        """The same space object every call (PettingZoo's API test requires it)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> Discrete:
        return self._action_spaces[agent]

    @property
    def positions(self) -> list[tuple[int, int]]:
        """The agents' cells ``(row, col)``, in agent order (empty before the first reset)."""
        return [self.task.to_cell(p) for p in self._pos[0]] if self._pos[0, 0] >= 0 else []

    def is_goal(self) -> bool:
        """True if the agents now form the shape (``kernels.rules.is_goal``)."""
        return bool(self._pos[0, 0] >= 0) and goal_of(self._kernel_task,
                                                      self._instance.grids[0], self._pos[0])

    def _observations(self) -> dict[str, Any]:
        if self._form is None:
            return dict(zip(self.possible_agents, self._obs[0]))  # np.int64 values
        return dict(zip(self.possible_agents, self._form[self._obs[0]]))

    def reset(self, seed: int | None = None,
              options: dict | None = None) -> tuple[dict[str, Any], dict[str, dict]]:
        instance = self._instance
        if seed is not None or not self._seeded:
            if seed is not None:
                instance.states[:] = seed_state(seed)
            elif self.seed is not None:
                instance.states[:] = stream_state(self.seed, *self._key)
            else:
                instance.states[:] = fresh_state()
            instance.grids[:] = self.task.grid0
            instance.free[:] = self.task.free_idx
            instance.pos[:] = -1
            self._seeded = True
        before = int(instance.goal_starts[0])
        start_instance(self._task_tuple, self._inst_tuple, 0, self._obs, self._perturb)
        self.agents = list(self.possible_agents)
        self.cycles = 0
        goal_starts = int(instance.goal_starts[0]) - before
        return self._observations(), {a: {"goal_starts": goal_starts} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents and not actions:
            return {}, {}, {}, {}, {}
        self._joint[0] = joint_action(actions, self.agents)
        reward, done, truncated = self._step(self._task_tuple, self._inst_tuple, self._joint, 0,
                                             self.max_cycles, self._obs, self._perturb)
        self.cycles += 1
        live = self.agents
        if done or truncated:
            self.agents = []
            infos = {a: {"TimeLimit.truncated": bool(truncated)} for a in live}
        else:
            infos = {a: {} for a in live}
        return (self._observations(), dict.fromkeys(live, reward), dict.fromkeys(live, done),
                dict.fromkeys(live, truncated), infos)

    def state(self) -> np.ndarray:
        """The global state: the agents' ``(row, col)``, in agent order (int64, n x 2)."""
        return np.array(self.positions, dtype=np.int64).reshape(-1, 2)

    def render(self) -> str | np.ndarray | None:
        if self.render_mode is None:
            return None
        if self.render_mode == "ansi":
            return draw_frame(self.world, self.positions)
        image = draw_image(self.world, self.positions, formed=self.is_goal())
        if self._window is None:
            return image
        self._window.show(image)
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()


def parallel_env(**kwargs: Any) -> ShapeFormationEnv:
    """PettingZoo's conventional constructor name."""
    return ShapeFormationEnv(**kwargs)


def env(**kwargs: Any) -> AECEnv:
    """The same environment through PettingZoo's AEC API (``parallel_to_aec``): agents act
    one after another and the moves are carried out once all have chosen."""
    return parallel_to_aec(ShapeFormationEnv(**kwargs))
