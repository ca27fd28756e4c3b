"""The tabular policies and their files.

Softmax policy (paper section IV-B): agent ``i`` holds ``theta[i, y, u]`` over the 6561
observation codes ``y`` and 5 actions ``u`` and takes ``u`` with probability
``exp(theta[i,y,u]) / sum_u' exp(theta[i,y,u'])``. ``theta`` starts at all ones, which is
the uniform random policy. An HQL policy holds Q-values instead and acts epsilon-greedily.

Policy files are compressed ``.npz`` archives of plain arrays, read with
``allow_pickle=False``: ``theta`` (float64, tables x 6561 x 5), and metadata strings
``format`` (``shapeform-policy``), ``version``, ``method`` (``gpomdp``, ``hql``, ``random``),
``kind`` (``softmax`` or ``q``), ``shape`` and ``world`` (names and ASCII art), ``epsilon``
(for ``q``), ``symmetric``, ``perturbations`` (what the policy was trained under,
``shapeform.perturbations.Perturbations.spec``'s text; a file without it was trained
without any). Version 2 adds ``agents`` and ``shared``: a group whose agents
all hold the same table (the learner's shared table) stores it once (``shared`` true,
``theta`` 1 x 6561 x 5) and it is repeated for the ``agents`` on load, so a ring8 file is
an eighth of its version-1 size before compression. Version 1 files (one table per agent,
uncompressed) still load. ``reward`` (a string of ``kernels.rules.REWARDS``) names the
training reward the policy was trained with; a file without it reads as ``goal``.
``off_goal_mix`` and ``goal_mix`` (floats in [0, 1]) record a table softened after
training (``shapeform.soften``: the uniform policy's share mixed into the rows that are not
views of the formed shape, and into those that are); a file without them reads as 0, none.

In memory a shared table stays one table too: ``Policy.theta`` holds one table per agent or
a single one that every one of its ``agents`` follows, as the learner keeps it, the file
stores it and the kernels sample from it (``cumulative``). Only a caller that needs a row
per agent asks for one (``per_agent``, ``probabilities``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from shapeform import schema
from shapeform.atomic import write_atomic
from shapeform.errors import ShapeformError
from shapeform.kernels.rules import REWARDS
from shapeform.perturbations import OFF, Perturbations
from shapeform.task import N_ACTIONS, N_OBS, Task, make_task
from shapeform.world import MAX_AGENTS as MAX_SHAPE_AGENTS
from shapeform.world import World, load_world, parse_shape, parse_world

FORMAT = "shapeform-policy"
VERSION = 2
READABLE_VERSIONS = (1, 2)
"""Version 1: one table per agent, uncompressed; version 2 adds the shared-table flag."""
KINDS = ("softmax", "q")


@dataclass(frozen=True, eq=False)
class Policy:
    """A group's policy, and what made it: ``theta`` holds one table per agent, or one
    table all ``agents`` share (``agents`` 0: as many agents as tables)."""

    theta: np.ndarray
    method: str = "random"
    kind: str = "softmax"
    shape_name: str = ""
    shape_ascii: str = ""
    world_name: str = ""
    world_ascii: str = ""
    epsilon: float = 0.0
    symmetric: bool = False
    agents: int = 0
    reward: str = "goal"
    perturbations: Perturbations = OFF
    """what the policy was trained under (off for an untrained or pre-perturbation one)"""
    off_goal_mix: float = 0.0
    """the uniform policy's share mixed into the rows off the shape's views after training
    (``shapeform.soften``; 0: none)"""
    goal_mix: float = 0.0
    """the same for the rows of the shape's views (0: none)"""

    def __post_init__(self) -> None:
        tables = int(self.theta.shape[0])
        if self.agents == 0:
            object.__setattr__(self, "agents", tables)
        elif tables not in (1, self.agents):
            raise ShapeformError(f"a policy of {self.agents} agents holds {tables} tables "
                                 "(one, shared, or one per agent)")

    @property
    def n_agents(self) -> int:
        return int(self.agents)

    @property
    def shared(self) -> bool:
        """One table for several agents."""
        return self.theta.shape[0] == 1 and self.agents > 1

    def per_agent(self) -> np.ndarray:
        """``theta`` with a row per agent (a shared table as a read-only view, not copied)."""
        return np.broadcast_to(self.theta, (self.agents, *self.theta.shape[1:]))

    def _probabilities(self, greedy: bool) -> np.ndarray:
        """Action probabilities of each table of ``theta``. A ``q`` policy is
        epsilon-greedy (ties split evenly), or greedy with ``greedy``."""
        if self.kind == "softmax":
            return softmax(self.theta)
        best = self.theta == self.theta.max(axis=-1, keepdims=True)
        greedy_p = best / best.sum(axis=-1, keepdims=True)
        eps = 0.0 if greedy else self.epsilon
        return (1.0 - eps) * greedy_p + eps / N_ACTIONS

    def probabilities(self, greedy: bool = False) -> np.ndarray:
        """Action probabilities, agents x 6561 x 5 (a shared table's rows repeated: for
        the callers that index them by agent, the explicit model's and the studies')."""
        probs = self._probabilities(greedy)
        return np.repeat(probs, self.agents, axis=0) if self.shared else probs

    def cumulative(self, greedy: bool = False) -> np.ndarray:
        """The cumulative rows the kernels sample from (last column exactly 1), one table
        per table of ``theta``: a shared table once (the kernels' shared form)."""
        return cumulative(self._probabilities(greedy))


def softmax(theta: np.ndarray) -> np.ndarray:
    """Softmax over the last axis, computed stably (the row maximum subtracted first)."""
    z = np.exp(theta - theta.max(axis=-1, keepdims=True))
    return z / z.sum(axis=-1, keepdims=True)


def cumulative(probs: np.ndarray) -> np.ndarray:
    cum = np.cumsum(probs, axis=-1)
    cum[..., -1] = 1.0
    return np.ascontiguousarray(cum)


UNIFORM_CUM = cumulative(softmax(np.ones((1, 1, N_ACTIONS))))
"""The uniform policy's cumulative row, as the kernels take it with ``uniform=True``."""


def uniform_policy(task: Task) -> Policy:
    """The untrained group: every agent's ``theta`` all ones."""
    return Policy(theta=np.ones((task.n_agents, N_OBS, N_ACTIONS)), method="random",
                  **{**task_metadata(task), "perturbations": OFF})


def task_metadata(task: Task) -> dict:
    return {"shape_name": task.shape.name, "shape_ascii": task.shape.to_ascii(),
            "world_name": task.world.name, "world_ascii": task.world.to_ascii(),
            "symmetric": task.symmetric, "perturbations": task.perturbations}


def is_shared(theta: np.ndarray) -> bool:
    """True if every agent's table equals the first (a shared table, stored once)."""
    return theta.shape[0] > 1 and all(np.array_equal(theta[0], t) for t in theta[1:])


def save_policy(path: str | Path, policy: Policy) -> None:
    """Write ``policy`` to ``path`` atomically, compressed; a shared table once (and so
    identical tables: the same file either way)."""
    shared = policy.shared or is_shared(policy.theta)
    arrays = {
        "format": np.array(FORMAT), "version": np.array(VERSION),
        "theta": policy.theta[:1] if shared else policy.theta,
        "agents": np.array(policy.n_agents), "shared": np.array(shared),
        "method": np.array(policy.method), "kind": np.array(policy.kind),
        "shape_name": np.array(policy.shape_name), "shape_ascii": np.array(policy.shape_ascii),
        "world_name": np.array(policy.world_name), "world_ascii": np.array(policy.world_ascii),
        "epsilon": np.array(policy.epsilon), "symmetric": np.array(policy.symmetric),
        "reward": np.array(policy.reward),
        "perturbations": np.array(policy.perturbations.spec()),
        "off_goal_mix": np.array(float(policy.off_goal_mix)),
        "goal_mix": np.array(float(policy.goal_mix)),
    }
    write_atomic(path, lambda handle: np.savez_compressed(handle, **arrays))


MAX_AGENTS = 64
"""The most agents a policy file may hold tables for (64 x 6561 x 5 floats: 16 MiB). A
shared table, one table whatever the group, may run up to ``world.MAX_AGENTS`` agents
(the most a shape holds)."""
MAX_ART = 1_100_000
"""The most characters of a policy file's shape or world art (a 1000 x 1000 world)."""


def load_policy(path: str | Path) -> Policy:
    """Read a policy file; refuse, in one line naming the file and the field, anything
    that is not ours (the schema: ``format``, ``version``, ``kind`` and the names are text,
    ``agents`` a count in ``1..MAX_AGENTS`` checked before the table is expanded (for a
    shared table ``1..world.MAX_AGENTS``: its one table does not grow with the group),
    ``theta`` finite floats agents x 6561 x 5, ``epsilon`` in [0, 1], ``symmetric`` and
    ``shared`` booleans)."""
    path = Path(path)
    if not path.is_file():
        raise ShapeformError(f"{path}: no such policy file")
    try:
        fields = schema.read_npz(path, "policy file")
    except ShapeformError as exc:
        raise ShapeformError(str(exc).replace("not a readable policy file",
                                              "not a shapeform policy file")) from None
    source = str(path)
    if "format" not in fields or str(fields["format"]) != FORMAT:
        raise ShapeformError(f"{path}: not a shapeform policy file (no '{FORMAT}' marker)")
    version = fields.get("version")
    if version is None or np.asarray(version).dtype.kind not in "iu" \
            or np.asarray(version).shape != () or int(version) not in READABLE_VERSIONS:
        raise ShapeformError(
            f"{path}: policy format version {version} is not supported "
            f"(this shapeform reads versions {READABLE_VERSIONS[0]}-{READABLE_VERSIONS[-1]})")
    names = {key: schema.text(fields.get(key, np.array("")), source, key,
                              max_len=MAX_ART if key.endswith("_ascii") else 1024)
             for key in ("method", "shape_name", "shape_ascii", "world_name", "world_ascii")}
    kind = schema.text(fields.get("kind", np.array("")), source, "kind", choices=KINDS)
    epsilon = schema.real(fields.get("epsilon", np.array(0.0)), source, "epsilon", 0.0, 1.0)
    symmetric = schema.flag(fields.get("symmetric", np.array(False)), source, "symmetric")
    reward = schema.text(fields.get("reward", np.array("goal")), source, "reward",
                         choices=REWARDS)
    spec = schema.text(fields.get("perturbations", np.array("")), source, "perturbations")
    perturbations = Perturbations.from_spec(spec, f"{source}: perturbations")
    mixes = {key: schema.real(fields.get(key, np.array(0.0)), source, key, 0.0, 1.0)
             for key in ("off_goal_mix", "goal_mix")}
    theta, agents = _table(path, fields)
    return Policy(theta=theta.astype(np.float64), kind=kind, epsilon=epsilon,
                  symmetric=symmetric, agents=agents, reward=reward,
                  perturbations=perturbations, **mixes, **names)


def _table(path: Path, fields: dict[str, np.ndarray]) -> tuple[np.ndarray, int]:
    """The file's tables (one per agent, or the one shared table) of finite floats, and
    the number of agents."""
    source = str(path)
    theta = schema.array(fields, "theta", source, "f")
    if theta.ndim != 3 or theta.shape[1:] != (N_OBS, N_ACTIONS) \
            or not 1 <= theta.shape[0] <= MAX_AGENTS:
        raise ShapeformError(
            f"{path}: theta: policy table has shape {theta.shape}, expected agents x "
            f"{N_OBS} x {N_ACTIONS} floats (1 to {MAX_AGENTS} agents)")
    if not np.all(np.isfinite(theta)):
        raise ShapeformError(f"{path}: theta: policy table holds non-finite values")
    if "shared" in fields and schema.flag(fields["shared"], source, "shared"):
        agents = schema.whole(fields.get("agents", np.array(0)), source, "agents", lo=1,
                              hi=MAX_SHAPE_AGENTS)
        if theta.shape[0] != 1:
            raise ShapeformError(f"{path}: theta: a shared table needs one table, got "
                                 f"{theta.shape[0]} tables for {agents} agents")
        return theta, agents
    return theta, int(theta.shape[0])


def check_policy_fits(policy: Policy, task: Task, source: str) -> None:
    """Refuse a policy whose table does not match the group of ``task``.

    A policy may be used in another world than the one it was trained in (the obstacle
    studies do just that); it must have one table per agent of the shape.
    """
    if policy.n_agents != task.n_agents:
        raise ShapeformError(
            f"{source}: policy has {policy.n_agents} agents but shape {task.shape.name} "
            f"needs {task.n_agents}")


def for_group(policy: Policy, task: Task, source: str = "policy") -> Policy:
    """``policy`` for ``task``'s group: itself when the sizes match; a single table (shared,
    indexed by the view alone) for a group of any size, as the curricula carry a table from
    one group to the next; tables of their own only for their own group (else refused as
    ``check_policy_fits`` does)."""
    if policy.n_agents == task.n_agents or policy.theta.shape[0] != 1:
        check_policy_fits(policy, task, source)
        return policy
    return replace(policy, agents=task.n_agents)


def policy_world(policy: Policy, source: str = "policy") -> World:
    """The world a policy file records (not compiled to a task)."""
    if not policy.world_ascii:
        raise ShapeformError(f"{source}: the policy file records no world (give --world)")
    return parse_world(policy.world_ascii, source=policy.world_name or source)


def policy_task(policy: Policy, world_spec: str | None = None, source: str = "policy") -> Task:
    """The task a policy plays: its own shape, in ``world_spec`` or else its own world."""
    if not policy.shape_ascii:
        raise ShapeformError(f"{source}: the policy file records no shape")
    shape = parse_shape(policy.shape_ascii, source=policy.shape_name or source)
    world = policy_world(policy, source) if world_spec is None else load_world(world_spec)
    task = make_task(world, shape, policy.symmetric)
    check_policy_fits(policy, task, source)
    return task
