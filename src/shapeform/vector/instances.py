"""``VectorEnv``: many independent instances, stepped together in one numba call.

Each of the ``num_envs`` instances is one ``shapeform.env.ShapeFormationEnv`` episode after
another: the same task, rules, rewards, termination and truncation, the agents of an instance
acting in agent order. All instances are stepped by one call of
``kernels.vector.step_instances`` (its plain-Python twin: ``reference.vector``).

| | |
|---|---|
| Import | ``from shapeform.vector import VectorEnv`` |
| Actions | ``int64[num_envs, n]`` (any integer dtype), each in ``0..4`` |
| Observations | ``int64[num_envs, n]`` codes (``observation="code"``, the default), ``int8[num_envs, n, 3, 3]`` views (``"view"``) or ``float32[num_envs, n, 24]`` one-hot cells (``"onehot"``, the form for deep-RL libraries; ``shapeform.env.observation``) |
| Rewards | ``float64[num_envs]``: the instance's reward (every agent of the instance receives it) |
| Terminated, truncated | ``bool[num_envs]`` |
| Autoreset | same-step (``gymnasium.vector.AutoresetMode.SAME_STEP``) |

Autoreset: an instance that terminates (forms the shape) or is truncated (``max_cycles``
steps) is put at a fresh random start in the same ``step`` call. A start is never already
formed: as in ``ShapeFormationEnv``, such a start is drawn again, and ``goal_starts``
(``int64[num_envs]``) counts, per instance, the goal starts drawn again since its last
seeded reset: 0-step episodes, for a client that measures steps to goal over episodes. The
observation returned for it is its new start's; as in Gymnasium's same-step mode,
``infos["final_obs"]`` (an object array, ``None`` for instances that go on) holds the last
observation of each instance that ended, ``infos["_final_obs"]`` marks them, and
``infos["final_info"]``/``infos["_final_info"]`` are their (empty) infos and the same mask.
``infos`` is ``{}`` on a step where no instance ended.

Seeding: instance ``i`` of ``VectorEnv(..., seed=s)`` (or ``reset(seed=s)``) is, bit for bit,
a ``ShapeFormationEnv`` reset with ``seed=s + i`` and then reset without a seed after each
of its episodes, given the same actions (Gymnasium's vector convention of seeding
sub-environment ``i`` with ``s + i``). ``reset()`` without a seed goes on with every
instance's stream, as ``ShapeFormationEnv.reset()`` does; the constructor's ``seed`` serves
the first ``reset()``; with no seed at all the streams come from the operating system.

Perturbations: ``VectorEnv(..., perturbations=...)`` as ``ShapeFormationEnv``'s (each
instance draws them from its own stream, so instance ``i`` is still that environment).

Actions are checked in one vectorised pass before anything moves: a shape other than
``(num_envs, n)`` (an agent missing or unknown), a non-integer dtype or a value outside
``0..4`` raises ``ShapeformError`` (a ``ValueError``) naming the instance, the agent and the
value, and the state is left as it was.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.spaces import Box, Discrete, MultiDiscrete, Space
from gymnasium.vector import AutoresetMode

from shapeform.env.observation import (
    ONEHOT_SIZE,
    VIEW_SIDE,
    check_observation,
    observation_space,
    observation_table,
)
from shapeform.env.parallel import build_task, fresh_state, seed_state
from shapeform.errors import ShapeformError
from shapeform.kernels.vector import InstanceArrays, plain_task, reset_instances, step_instances
from shapeform.limits import check_memory
from shapeform.perturbations import Perturbations
from shapeform.task import N_ACTIONS, N_OBS
from shapeform.world import Shape, World


def check_actions(actions: Any, num_envs: int, n_agents: int) -> np.ndarray:
    """``actions`` as a C-contiguous ``int64[num_envs, n_agents]`` if every one is an
    action, else a ``ShapeformError`` naming the first bad one."""
    array = np.asarray(actions)
    if array.shape != (num_envs, n_agents):
        raise ShapeformError(f"actions of shape {array.shape}: give one action for each of "
                             f"the {n_agents} agents of each of the {num_envs} instances, "
                             f"shape ({num_envs}, {n_agents})")
    if array.dtype.kind not in "iu":  # floats (even 2.0), bools, objects: name the first
        flat = array.ravel().tolist()
        odd = [k for k, u in enumerate(flat) if type(u) is not int]
        k = next((k for k in odd if not (type(flat[k]) is float and flat[k].is_integer())),
                 odd[0] if odd else None)  # a fraction first, then a whole float or other
        if k is not None:
            raise ShapeformError(f"instance {k // n_agents}, agent_{k % n_agents}: action "
                                 f"{flat[k]!r} is not an integer in 0..{N_ACTIONS - 1} "
                                 f"(actions of dtype {array.dtype})")
    array = np.ascontiguousarray(array, dtype=np.int64)
    wrapped = array.view(np.uint64)  # negative actions become huge: one pass finds both
    if wrapped.max() >= N_ACTIONS:
        g, i = np.argwhere(wrapped >= N_ACTIONS)[0]
        raise ShapeformError(f"instance {g}, agent_{i}: action {array[g, i].item()!r} is not "
                             f"one of 0..{N_ACTIONS - 1}")
    return array


class VectorEnv:
    """``num_envs`` independent shape-formation instances (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.SAME_STEP,
                                          "render_modes": []}
    render_mode = None
    """No rendering here (``ShapeFormationEnv`` renders one instance)."""

    def __init__(self, shape: str | Shape = "line2", world: str | World = "5x5",
                 num_envs: int = 1, seed: int | None = None, observation: str = "code",
                 max_cycles: int = 1000, symmetric: bool = False,
                 perturbations: Perturbations | dict | str | None = None) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ShapeformError(f"num_envs {num_envs!r}: must be a whole number >= 1")
        self.task, self.max_cycles = build_task(shape, world, symmetric, max_cycles,
                                                perturbations)
        self.perturbations = self.task.perturbations
        self.observation = check_observation(observation)
        self._table = observation_table(observation)
        per_instance = 8 * (2 * self.task.grid0.size + 13 * self.task.n_agents + 4)
        check_memory(float(num_envs) * per_instance,
                     f"num_envs {num_envs:,} instances of {self.task.shape.name} in "
                     f"{self.task.world.name}")
        self.num_envs, self.n_agents = int(num_envs), self.task.n_agents
        if seed is not None:
            seed_state(seed)  # refuses a bad seed now rather than at the first reset
        self.seed = seed
        self.possible_agents = [f"agent_{i}" for i in range(self.n_agents)]
        self.single_observation_space: Space = observation_space(observation)
        self.single_action_space = Discrete(N_ACTIONS)
        self.observation_space = self._batched_observation_space()
        self.action_space = MultiDiscrete(np.full((self.num_envs, self.n_agents), N_ACTIONS))
        t, g = self.task, self.num_envs
        self._kernel_task = plain_task(t.kernel())  # kernels.vector takes plain tuples
        self._perturb = tuple(t.perturbations.kernel())
        self._instances = InstanceArrays(
            np.tile(t.grid0, (g, 1)), np.full((g, self.n_agents), -1, dtype=np.int64),
            np.tile(t.free_idx, (g, 1)), np.zeros(g, dtype=np.uint64),
            np.zeros(g, dtype=np.bool_), np.zeros(g, dtype=np.int64),
            np.zeros(g, dtype=np.int64), np.zeros((g, self.n_agents), dtype=np.int64))
        self._seeded = False
        self._pos = self._instances.pos
        self._inst_tuple = tuple(self._instances)
        self._final = np.zeros((g, self.n_agents), dtype=np.int64)

    def _batched_observation_space(self) -> Space:
        if self.observation == "code":
            return MultiDiscrete(np.full((self.num_envs, self.n_agents), N_OBS))
        if self.observation == "onehot":
            return Box(0.0, 1.0, (self.num_envs, self.n_agents, ONEHOT_SIZE), dtype=np.float32)
        side = (VIEW_SIDE, VIEW_SIDE)
        return MultiDiscrete(np.full((self.num_envs, self.n_agents, *side), 3), dtype=np.int8)

    def _form(self, codes: np.ndarray) -> np.ndarray:
        return codes if self._table is None else self._table[codes]

    @property
    def goal_starts(self) -> np.ndarray:
        """``int64[num_envs]``: each instance's goal starts drawn again since its last seeded
        reset (see the module docstring)."""
        return self._instances.goal_starts.copy()

    def reset(self, seed: int | None = None,
              options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Every instance at a fresh random start: ``(observations, {})``."""
        instances = self._instances
        if seed is None and not self._seeded:
            seed = self.seed
        if seed is not None:
            seed_state(seed)  # a bad seed is refused before anything changes
            instances.states[:] = [seed_state(int(seed) + i)[0] for i in range(self.num_envs)]
        elif not self._seeded:
            instances.states[:] = [fresh_state()[0] for _ in range(self.num_envs)]
        self._seeded = True
        if seed is not None:
            instances.grids[:] = self.task.grid0
            instances.free[:] = self.task.free_idx
            instances.pos[:] = -1
            instances.goal_starts[:] = 0
        codes = np.empty((self.num_envs, self.n_agents), dtype=np.int64)
        reset_instances(self._kernel_task, self._inst_tuple, codes, self._perturb)
        return self._form(codes), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict]:
        """One step of every instance: ``(observations, rewards, terminated, truncated,
        infos)``, the instances that ended already restarted (see the module docstring)."""
        if not self._seeded:
            raise ShapeformError("step() before reset(): reset the vector environment first")
        joint = check_actions(actions, self.num_envs, self.n_agents)
        g = self.num_envs
        codes = np.empty((g, self.n_agents), dtype=np.int64)
        rewards = np.empty(g, dtype=np.float64)
        terminated = np.empty(g, dtype=np.bool_)
        truncated = np.empty(g, dtype=np.bool_)
        out = (codes, rewards, terminated, truncated, self._final)  # a StepOut's fields
        ended = step_instances(self._kernel_task, self._inst_tuple, joint, self.max_cycles, out,
                               self._perturb)
        infos = self._final_infos(terminated | truncated) if ended else {}
        return self._form(codes), rewards, terminated, truncated, infos

    def _final_infos(self, ended: np.ndarray) -> dict[str, Any]:
        final = np.full(self.num_envs, None, dtype=object)
        last = self._form(self._final[ended])
        for k, g in enumerate(np.flatnonzero(ended)):
            final[g] = last[k].copy()
        return {"final_obs": final, "_final_obs": ended, "final_info": {},
                "_final_info": ended.copy()}

    def state(self) -> np.ndarray:
        """Every instance's agents' ``(row, col)``: ``int64[num_envs, n, 2]``."""
        wp = self.task.padded_width
        return np.stack((self._pos // wp - 1, self._pos % wp - 1), axis=-1)

    def close(self) -> None:
        pass
