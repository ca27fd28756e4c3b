"""The checks of a ``learn.config.TrainConfig``: the choices its string fields allow and
``check``, which refuses an inconsistent configuration in one line (``TrainConfig`` runs it
on every value it makes)."""

from __future__ import annotations

from typing import Any

from shapeform.errors import ShapeformError
from shapeform.kernels.rules import REWARDS
from shapeform.learn.snapshots import parse_marks
from shapeform.parallel.executors import BACKENDS
from shapeform.taskset import WEIGHTINGS, home_index, parse_shares, parse_task_spec

SCHEDULES = ("per-agent", "joint")
METHODS = ("gpomdp", "hql")
METHOD_ALIASES = {"magradascent": "gpomdp"}
"""Other names a method is given by (``--method magradascent``: the learner's name, where
``gpomdp`` names its estimator); a configuration stores the method's name in ``METHODS``,
so run folders read the same whichever was given."""
HQL_TIES = ("random", "lowest")
SELECT_BY = ("eval", "train", "final")
PRESET_NAMES = ("defaults", "paper", "v0.1", "one-chain", "continuation", "wide-polish",
                "projected", "projected-finals")
"""The named presets (``learn.config.PRESETS``): ``shapeform train --preset NAME``."""
STEP_UNITS = ("largest", "raw")
CG_RULES = ("pr", "pr+", "steepest")
REFRESH = ("own", "all")
TIME_CLOCKS = ("wall", "cpu")
"""What ``time_limit`` counts (``Run.spent``): training's wall seconds, or this process's
CPU seconds in training (every thread's; evaluations excluded from both)."""


def check_clock(time_clock: str, backend: str, where: str = "") -> None:
    """Refuse the cpu ``time_clock`` on any backend but serial (a config's ``backend``, or
    the backend of the executor a run is given): it counts this process's CPU time, not its
    workers'. ``where`` prefixes the message (a run folder)."""
    if time_clock == "cpu" and backend != "serial":
        raise ShapeformError(f"{where}time_clock cpu counts this process's CPU time only, "
                             f"not its workers': it needs backend serial, not {backend}")


def _choose(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ShapeformError(f"unknown {name} {value!r} (use {'|'.join(allowed)})")


def check(c: Any) -> None:
    """Refuse an inconsistent configuration (a ``learn.config.TrainConfig``) in one line
    (``ShapeformError``)."""
    g, h, e = c.gpomdp, c.hql, c.eval
    _choose("backend", c.backend, BACKENDS)
    _choose("method", c.method, METHODS)
    _choose("hql_ties", h.ties, HQL_TIES)
    _choose("reward", c.reward, REWARDS)
    _choose("schedule", g.schedule, SCHEDULES)
    _choose("select_by", e.select_by, SELECT_BY)
    _choose("step_unit", g.step_unit, STEP_UNITS)
    _choose("cg_rule", g.cg_rule, CG_RULES)
    _choose("refresh", g.refresh, REFRESH)
    _choose("time_clock", c.time_clock, TIME_CLOCKS)
    parse_marks(e.snapshot_at)
    check_clock(c.time_clock, c.backend)
    if c.preset and c.preset not in PRESET_NAMES:
        raise ShapeformError(f"unknown preset {c.preset!r} (use {'|'.join(PRESET_NAMES)})")
    if c.workers < 0:
        raise ShapeformError("workers must not be negative")
    if not 0.0 <= g.beta < 1.0:
        raise ShapeformError(f"beta must be in [0, 1), got {g.beta}")
    if not 0.0 < g.step_min <= g.step0 <= g.step_max:
        raise ShapeformError("need 0 < step_min <= step0 <= step_max")
    if not 0 < g.t_min <= g.t_max:
        raise ShapeformError("need 0 < t_min <= t_max")
    for key, value in c.flat().items():
        if key != "seed" and isinstance(value, (int, float)) and not isinstance(value, bool) \
                and value < 0:
            raise ShapeformError(f"{key} must not be negative")
    if e.final_episodes < 1 or e.max_steps < 1 or g.chains < 1 or g.chain_min < 1:
        raise ShapeformError("final_eval_episodes, eval_max_steps, chains and chain_min must "
                             "be >= 1")
    if g.anneal_slow_from and not (g.anneal_start and g.anneal_rate > 0
                                   and g.anneal_slow_from < g.anneal_slow_to
                                   and g.anneal_slow_rate > 0):
        raise ShapeformError("anneal_slow_from needs anneal_start and anneal_rate > 0, "
                             "anneal_slow_from < anneal_slow_to and anneal_slow_rate > 0")
    if g.finalists and not (g.polish_range > 0 and g.restart_patience > 0
                            and g.final_trial >= 1 and g.final_steps >= 1
                            and g.final_growth >= 1):
        raise ShapeformError("finalists needs polish_range > 0, restart_patience > 0, "
                             "final_trial >= 1, final_steps >= 1 and final_growth >= 1")
    if e.select_by == "final" and not (g.finalists and c.method == "gpomdp"):
        raise ShapeformError("select_by final needs finalists > 0 (method gpomdp)")
    if g.goals_per_estimate <= 0:
        raise ShapeformError("goals_per_estimate must be positive")
    if g.goals_growth < 1 or g.polish_t < 1:
        raise ShapeformError("goals_growth and polish_t must be at least 1")
    if c.method == "hql":
        check_hql(h, g.init_policy)
        if c.near_goal or c.goal_slack:
            raise ShapeformError("near_goal and goal_slack are options of policy-gradient "
                                 "training only (not hql)")
    if c.reward == "per-step" and c.reset_after == 0:
        raise ShapeformError("reward per-step needs reset_after > 0 (every start's length)")
    if c.goal_slack and c.worlds:
        raise ShapeformError("goal_slack trains in one world (not with worlds)")
    _choose("task_weighting", c.task_weighting, WEIGHTINGS)
    if c.tasks:
        check_tasks(c)
    elif c.task_shares:
        raise ShapeformError("task_shares needs tasks")


def check_tasks(c: Any) -> None:
    """Refuse a task set the run cannot train (its files are read when the run starts)."""
    names = parse_task_spec(c.tasks)
    parse_shares(c.task_shares, len(names))
    home_index(names, (c.shape, c.world), c.tasks)
    if c.method != "gpomdp" or not c.gpomdp.shared_policy:
        raise ShapeformError("tasks trains one shared table by gradient ascent (method gpomdp, "
                             "shared_policy)")
    if c.worlds:
        raise ShapeformError("tasks and worlds are two kinds of training set: give one")


def check_hql(h: Any, init_policy: str) -> None:
    """Refuse HQL settings the update or the action choice cannot use."""
    if not 0.0 <= h.epsilon <= 1.0:
        raise ShapeformError(f"epsilon must be in [0, 1], got {h.epsilon}")
    if not 0.0 <= h.gamma <= 1.0:
        raise ShapeformError(f"gamma must be in [0, 1], got {h.gamma}")
    if not (0.0 < h.alpha <= 1.0 and 0.0 <= h.beta <= 1.0):
        raise ShapeformError(f"need 0 < alpha <= 1 and 0 <= beta_h <= 1, got {h.alpha}, {h.beta}")
    if h.chunk < 1:
        raise ShapeformError("hql_steps must be >= 0 and hql_chunk >= 1")
    if init_policy:
        raise ShapeformError("init_policy starts policy-gradient runs only (HQL starts at Q = 0)")
