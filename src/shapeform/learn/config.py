"""``TrainConfig``: everything a training run needs, saved beside it as ``config.json``.

One frozen dataclass, CleanRL style: each field has a default and a one-line help string
under it; ``shapeform train`` generates its flags from the fields (``help_strings`` reads
those strings from this file's source), so the command line and the saved configuration
never drift apart. A run is re-run from its folder with ``TrainConfig.from_json``.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import json
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import Any

from shapeform.errors import ShapeformError
from shapeform.parallel.executors import BACKENDS

SCHEDULES = ("per-agent", "joint")
METHODS = ("gpomdp", "hql")
HQL_TIES = ("random", "lowest")
EXECUTION_FIELDS = ("backend", "workers")
"""Where and on how many workers a run executes: recorded, never part of its results."""


@dataclass(frozen=True)
class TrainConfig:
    # --- the task and the run -----------------------------------------------------------
    shape: str = "line2"
    """goal shape: a built-in name (line2, square4, line4, plus5, ring8) or an ASCII file"""
    world: str = "5x5"
    """world: WxH, an obstacle world's name, or an ASCII file"""
    symmetric: bool = False
    """also accept the shape's rotations and reflections as goals"""
    method: str = "gpomdp"
    """learner: gpomdp (the paper's MAGRADASCENT) or hql (hysteretic Q-learning)"""
    seed: int = 0
    """the run's one seed; every random stream is derived from it"""

    # --- budget (the run stops at the first that is reached; 0 means no limit) ----------
    iterations: int = 0
    """stop after this many iterations (0: no limit)"""
    time_limit: float = 0.0
    """stop after this many wall-clock seconds of training (0: no limit)"""
    target_steps: float = 0.0
    """stop once the evaluated steps-to-goal mean is at most this (0: never)"""

    # --- evaluation ---------------------------------------------------------------------
    eval_episodes: int = 200
    """random starts evaluated after every iteration (for the curve and the best policy)"""
    eval_budget: int = 2_000_000
    """cap on the simulated steps of one per-iteration evaluation (fewer episodes if needed, at least 20)"""
    final_eval_episodes: int = 1000
    """random starts evaluated for the returned (best) policy at the end"""
    eval_max_steps: int = 1_000_000
    """step cap of an evaluation episode (longer ones are censored and counted at the cap)"""

    # --- MAGRADASCENT / CONJPOMDP / GSEARCH ---------------------------------------------
    schedule: str = "joint"
    """per-agent: the paper's Algorithm 1 (agents in turn); joint: all agents along one direction (the same with a shared table)"""
    shared_policy: bool = True
    """one table for all agents, its gradient the sum of the agents' (--no-shared-policy: one table per agent)"""
    beta: float = 0.9
    """GPOMDP discount beta in [0, 1) (paper eq. 6)"""
    step0: float = 1.0
    """first line-search step, as the largest change of any parameter"""
    step_min: float = 1e-3
    """s_min: smallest line-search step (largest parameter change); the halving stops there"""
    step_max: float = 8.0
    """s_max: largest line-search step (largest parameter change); the doubling stops there"""
    max_brackets: int = 8
    """cap on the halvings or doublings of one line search"""
    sign_z: float = 1.0
    """GSEARCH eps as a multiple of the standard error of p = grad . d (0: pure signs)"""
    rate_guard: float = 0.8
    """a line-search point with a goal rate below this times the start's counts as overshot (0: off)"""
    crn: bool = True
    """common random numbers: one simulator seed for every estimate inside a line search"""
    theta_range: float = 5.0
    """keep every row's parameters within this of the row's largest (a floor under every action's probability; 0: off)"""
    init_policy: str = ""
    """start from this policy file's softmax tables instead of all ones (a curriculum; '': ones)"""
    grad_tol: float = 0.0
    """converged when every agent's g.g is below this (0: never; the budget stops the run)"""

    # --- choosing T, the length of one gradient estimate --------------------------------
    estimate_steps: int = 0
    """fixed T for every estimate (0: adapt T to the current policy)"""
    goals_per_estimate: float = 1000.0
    """adaptive T: aim for this many goal completions per estimate"""
    t_min: int = 100_000
    """adaptive T: floor (steps)"""
    t_max: int = 30_000_000
    """adaptive T: cap (steps)"""
    chains: int = 1
    """independent chains per estimate (combined weighted by length)"""

    # --- hysteretic Q-learning (--method hql) -------------------------------------------
    alpha: float = 0.1
    """HQL learning rate for positive delta"""
    beta_h: float = 0.01
    """HQL learning rate for negative delta"""
    epsilon: float = 0.1
    """HQL epsilon-greedy exploration (training and evaluation)"""
    gamma: float = 0.9
    """HQL discount (the paper gives none)"""
    hql_steps: int = 5_000_000
    """HQL training steps"""
    hql_chunk: int = 250_000
    """HQL steps per iteration"""
    hql_terminal: bool = True
    """HQL: a rewarded step is terminal (no bootstrap from the fresh start)"""
    hql_ties: str = "random"
    """HQL greedy ties: random (uniform among the tied best) or lowest (the lowest action number)"""

    # --- execution (changes no number: not compared, may change on --resume) -----------
    backend: str = field(default="serial", compare=False)
    """where estimates and evaluations run: serial, processes (local workers) or ray"""
    workers: int = field(default=0, compare=False)
    """worker processes or Ray CPUs for --backend (0: one per core, or all of Ray's)"""

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ShapeformError(f"unknown backend {self.backend!r} (use {'|'.join(BACKENDS)})")
        if self.workers < 0:
            raise ShapeformError("workers must not be negative")
        if self.method not in METHODS:
            raise ShapeformError(f"unknown method {self.method!r} (use {'|'.join(METHODS)})")
        if self.hql_ties not in HQL_TIES:
            raise ShapeformError(
                f"unknown hql_ties {self.hql_ties!r} (use {'|'.join(HQL_TIES)})")
        if self.schedule not in SCHEDULES:
            raise ShapeformError(
                f"unknown schedule {self.schedule!r} (use {'|'.join(SCHEDULES)})")
        if not 0.0 <= self.beta < 1.0:
            raise ShapeformError(f"beta must be in [0, 1), got {self.beta}")
        if not 0.0 < self.step_min <= self.step0 <= self.step_max:
            raise ShapeformError("need 0 < step_min <= step0 <= step_max")
        if not 0 < self.t_min <= self.t_max:
            raise ShapeformError("need 0 < t_min <= t_max")
        for name in ("iterations", "time_limit", "target_steps", "estimate_steps",
                     "max_brackets", "sign_z", "rate_guard", "theta_range", "grad_tol", "eval_episodes", "eval_budget"):
            if getattr(self, name) < 0:
                raise ShapeformError(f"{name} must not be negative")
        if self.final_eval_episodes < 1 or self.eval_max_steps < 1 or self.chains < 1:
            raise ShapeformError("final_eval_episodes, eval_max_steps and chains must be >= 1")
        if self.goals_per_estimate <= 0:
            raise ShapeformError("goals_per_estimate must be positive")

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any], source: str = "config.json") -> TrainConfig:
        """A configuration from its saved form; unknown fields are refused."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ShapeformError(f"{source}: unknown configuration fields {unknown}")
        try:
            return cls(**{k: _coerce(cls, k, v) for k, v in data.items()})
        except (TypeError, ValueError) as exc:
            raise ShapeformError(f"{source}: bad configuration ({exc})") from None

    def replace(self, **changes: Any) -> TrainConfig:
        return dataclasses.replace(self, **changes)


def _coerce(cls: type, name: str, value: Any) -> Any:
    kind = field_types()[name]
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false")
        return value
    return kind(value)


@lru_cache(maxsize=1)
def field_types() -> dict[str, type]:
    """Each field's Python type (the annotations are strings under postponed evaluation)."""
    names = {"int": int, "float": float, "str": str, "bool": bool}
    return {f.name: names[str(f.type)] for f in fields(TrainConfig)}


@lru_cache(maxsize=1)
def help_strings() -> dict[str, str]:
    """The one-line help string written under each field of ``TrainConfig``."""
    tree = ast.parse(inspect.getsource(TrainConfig))
    body = tree.body[0].body  # type: ignore[attr-defined]
    found = {}
    for node, after in itertools.pairwise(body):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)):
            found[node.target.id] = str(after.value.value)
    return found


def load_config(path: str) -> TrainConfig:
    try:
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
    except (OSError, json.JSONDecodeError) as exc:
        raise ShapeformError(f"{path}: cannot read the run configuration ({exc})") from None
    if not isinstance(data, dict):
        raise ShapeformError(f"{path}: not a run configuration")
    return TrainConfig.from_json(data, source=path)
