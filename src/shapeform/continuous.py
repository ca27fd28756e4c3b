"""Continuous execution: a trained grid policy run by robots in the plane (the paper's
Problem 3.1, of which the grid, Problem 3.2, is the abstraction).

The world
    The workspace is the grid's box ``[0, W] x [0, H]``; cell ``(row, col)`` is the unit
    square ``[col, col+1] x [row, row+1]`` (``x`` along the columns, ``y`` down the rows),
    and an obstacle cell is a solid square. A robot is a disc of radius ``radius`` (0.3:
    diameter 0.6, below one cell) with its centre ``x_i`` in R²; discs never overlap each
    other, a blocked square or the box's edge (touching is allowed).

The lattice controller (one control period, ``period`` time units, is one grid step)
    At the start of each period every robot, from the same state:

    1. snaps to its *lattice cell*, the cell holding its centre (the nearest cell
       centre);
    2. builds the grid's 8-cell view of that cell (SEMANTICS.md's order and code): a
       neighbouring cell reads *blocked* if it is outside the box or an obstacle (the
       walls are known), *occupied* if some other robot within the sensing radius ``r``
       (``|x_j - x_i|_2 < r``, paper eq. 2 with rho = 2) has its centre in that cell, else
       *empty*. A robot in the robot's own cell is not seen (the view has no centre
       cell), nor is one beyond ``r`` or outside the 8 cells;
    3. draws an action from the trained grid policy (its table for that view);
    4. takes as target the centre of the neighbouring cell the action names, or of its
       own lattice cell for ``wait`` or a move into a blocked cell (the grid's failed
       move).

    During the period (``substeps`` integration steps of ``dt = period / substeps``),
    robot after robot in index order, each step: the commanded displacement goes straight to the
    target at speed 1 (at most ``dt``, less so as to stop on it); Gaussian actuation noise
    of standard deviation ``sigma * sqrt(dt)`` per axis is added (``sigma``: the position
    noise per unit time, a Brownian motion of diffusion ``sigma²``); the sum is saturated
    at length ``dt``, so no robot ever moves faster than 1. A step that would make a disc
    overlap a wall or another robot is *cut short*: the robot stops at the last clear
    point of it (bisection, 2**-20 of the step). A robot that finds another robot in its
    way while moving to a neighbouring cell *turns back*: for the rest of the period it
    heads for its own lattice cell's centre (the grid's "an agent that cannot move stays
    where it is"; head-on, both turn back, where the grid's fixed order would let the
    first one in). A robot moving into a cell that another is leaving at the same time
    follows it (they keep one cell apart), as in the grid's order.

The goal
    The group has formed the shape when some placement ``S + d`` of it (on free cells of
    the grid, as the grid's goal set) has a robot within ``eps`` of each of its cell
    centres (an assignment of robots to centres). With ``eps < 0.5`` a robot is within
    ``eps`` of at most one centre, its lattice cell's, so the assignment is unique when it
    exists: every robot within ``eps`` of its own cell's centre, no two in one cell, and
    those cells a grid goal. It is tested after every integration step; the time to goal
    is in time units (with ``period = 1``, the default, a control period: the grid's
    steps; at speed 1 a move across one cell takes the whole period, so a longer period
    gives the controller slack, at that cost in time). An episode starts from the
    grid's random start (robots on the centres of distinct random free cells) and is
    censored at ``max_periods`` periods (the grid run's step cap): the success rate is the
    share formed by then.

Diagnostics per noise level (``Outcome``): of the *clear moves* (a move into a cell the
robot's view reads empty: what the grid carries out unless another agent takes the cell
first), the share *completed* (the robot's lattice cell at the period's end is its
target); and *drifts*, periods in which a robot that did not try to move ended in another
cell, per robot and period.

Randomness: one SplitMix64 stream per block of ``BLOCK`` episodes, ``(CONTINUOUS, block)``
of the seed (``shapeform.seeding``), the same for every noise level; the draws' order is
``kernels.continuous``'s docstring. The kernel is ``kernels.continuous``, its twin
``reference.continuous``. docs/continuous.md has the study and its figures.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from shapeform import schema
from shapeform.errors import ShapeformError
from shapeform.evaluate import episode_steps, policy_arrays
from shapeform.kernels.continuous import continuous_episodes, motion
from shapeform.limits import check_memory
from shapeform.policy import Policy
from shapeform.seeding import CONTINUOUS, stream_state
from shapeform.task import Task

BLOCK = 50
"""Episodes per random stream (a block)."""
NOISE_LEVELS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)
"""The default actuation noise levels ``sigma``."""
WORKS_SUCCESS = 0.95
WORKS_SLOWDOWN = 2.0
"""A grid policy *works* at a noise level if at least ``WORKS_SUCCESS`` of its episodes
form the shape within the cap and their mean time is at most ``WORKS_SLOWDOWN`` times the
grid's mean steps to goal (the same policy, starts drawn alike, the same cap)."""


@dataclass(frozen=True)
class Model:
    """The continuous model's numbers but the noise (see the module docstring)."""

    radius: float = 0.3
    """a robot's disc radius, in cells (0 < radius < 0.5)"""
    sensing: float = 2.0
    """the sensing radius r of paper eq. 2 (Euclidean), in cells"""
    eps: float = 0.25
    """the goal tolerance: a robot within eps of each cell centre (0 < eps < 0.5)"""
    period: float = 1.0
    """a control period (one grid step) in time units: at speed 1 a robot crosses one cell
    in one time unit, so 1 leaves no slack"""
    substeps: int = 20
    """integration steps per control period (dt = period / substeps)"""
    max_periods: int = 500
    """the cap, in control periods (time units); an episode not formed by then fails"""

    def __post_init__(self) -> None:
        source = "continuous model"
        schema.real(self.radius, source, "radius", 1e-6, 0.499999)
        schema.real(self.sensing, source, "sensing", 0.0, 1e6)
        schema.real(self.eps, source, "eps", 1e-6, 0.499999)
        schema.real(self.period, source, "period", 0.1, 100.0)
        schema.whole(self.substeps, source, "substeps", 1, 10_000)
        schema.whole(self.max_periods, source, "max_periods", 1, 10_000_000)

    def kernel(self, sigma: float):
        """The kernel's ``Motion`` at noise ``sigma``."""
        return motion(self.radius, self.sensing, self.eps, sigma, self.substeps,
                      self.max_periods, self.period)


def check_noise(levels: Sequence[float], source: str = "--noise") -> tuple[float, ...]:
    """Noise levels as floats in ``[0, 100]``, at least one (``ShapeformError`` else)."""
    if not levels:
        raise ShapeformError(f"{source}: give at least one noise level")
    return tuple(schema.real(v, source, "", 0.0, 100.0) for v in levels)


def plain(values: dict) -> dict:
    """``values`` with nan as None (JSON has no nan)."""
    return {k: (None if isinstance(v, float) and np.isnan(v) else v)
            for k, v in values.items()}


@dataclass(frozen=True)
class Outcome:
    """A policy's continuous run at one noise level (times in time units)."""

    sigma: float
    episodes: int
    formed: int
    success: float
    mean_time: float
    """mean time to goal of the episodes that formed (nan if none)"""
    sem_time: float
    median_time: float
    completed_moves: float
    """share of clear moves completed"""
    drifts: float
    """drifts per robot and period"""
    seconds: float

    def as_dict(self) -> dict:
        return plain(asdict(self))


def raw_episodes(task: Task, policy: Policy | None, model: Model, sigma: float,
                 episodes: int, seed: int, greedy: bool = False,
                 on_block: Callable[[int], None] | None = None) -> np.ndarray:
    """The kernel's rows (int64[episodes, 4], ``kernels.continuous_episodes``) for
    ``episodes`` episodes at noise ``sigma``, block ``b`` on stream ``(CONTINUOUS, b)``."""
    if task.n_worlds > 1:
        raise ShapeformError("continuous execution runs in one world, not a world set")
    check_memory(32.0 * episodes, f"the raw results of {episodes:,} continuous episodes")
    cum, uniform = policy_arrays(policy, greedy)
    parts = []
    trace = np.zeros((0, task.n_agents, 2))
    for b, start in enumerate(range(0, episodes, BLOCK)):
        k = min(BLOCK, episodes - start)
        out = np.zeros((k, 4), dtype=np.int64)
        continuous_episodes(task.kernel(), cum, uniform, model.kernel(sigma), k,
                            stream_state(seed, CONTINUOUS, b), out, trace)
        parts.append(out)
        if on_block is not None:
            on_block(k)
    return np.concatenate(parts) if parts else np.zeros((0, 4), dtype=np.int64)


def summarise(raw: np.ndarray, model: Model, sigma: float, n_agents: int,
              seconds: float) -> Outcome:
    """The ``Outcome`` of the kernel's rows ``raw``."""
    done = raw[:, 0] >= 0
    times = raw[done, 0] * (model.period / model.substeps)
    k = int(done.sum())
    steps = np.where(done, raw[:, 0], -1 - raw[:, 0])
    periods = int(np.ceil(steps / model.substeps).sum())
    clear = int(raw[:, 1].sum())
    return Outcome(
        sigma=float(sigma), episodes=len(raw), formed=k,
        success=k / len(raw) if len(raw) else float("nan"),
        mean_time=float(times.mean()) if k else float("nan"),
        sem_time=float(times.std(ddof=1) / np.sqrt(k)) if k > 1 else float("nan"),
        median_time=float(np.median(times)) if k else float("nan"),
        completed_moves=raw[:, 2].sum() / clear if clear else float("nan"),
        drifts=raw[:, 3].sum() / (periods * n_agents) if periods else 0.0,
        seconds=seconds)


def run_continuous(task: Task, policy: Policy | None, model: Model, sigma: float,
                   episodes: int, seed: int, greedy: bool = False,
                   on_block: Callable[[int], None] | None = None) -> Outcome:
    """``policy`` (None: uniform random) run continuously at noise ``sigma``."""
    start = time.perf_counter()
    raw = raw_episodes(task, policy, model, sigma, episodes, seed, greedy, on_block)
    return summarise(raw, model, sigma, task.n_agents, time.perf_counter() - start)


@dataclass(frozen=True)
class GridOutcome:
    """The same policy on the grid (``evaluate``), with the continuous run's cap."""

    episodes: int
    success: float
    mean_steps: float
    """mean steps to goal of the episodes that formed"""

    def as_dict(self) -> dict:
        return plain(asdict(self))


def run_grid(task: Task, policy: Policy | None, model: Model, episodes: int, seed: int,
             greedy: bool = False) -> GridOutcome:
    """Steps to goal on the grid, capped at ``max_periods`` steps."""
    raw = episode_steps(task, policy, episodes, seed, model.max_periods, greedy)
    done = raw >= 0
    return GridOutcome(episodes=len(raw), success=float(done.mean()),
                       mean_steps=float(raw[done].mean()) if done.any() else float("nan"))


def works(outcome: Outcome, grid: GridOutcome) -> bool:
    """Whether the grid policy works at ``outcome``'s noise (``WORKS_SUCCESS``,
    ``WORKS_SLOWDOWN``; never if the grid run formed no shape)."""
    return bool(outcome.success >= WORKS_SUCCESS and grid.success > 0
                and outcome.mean_time <= WORKS_SLOWDOWN * grid.mean_steps)


@dataclass(frozen=True)
class PolicyStudy:
    """One policy's continuous runs over the noise levels, and its grid run."""

    label: str
    shape: str
    world: str
    grid: GridOutcome
    levels: tuple[Outcome, ...]

    def works_at(self) -> list[float]:
        """The noise levels at which the policy works (``works``)."""
        return [o.sigma for o in sorted(self.levels, key=lambda o: o.sigma)
                if works(o, self.grid)]

    def stops_at(self) -> float | None:
        """Where the grid policy stops working: the least measured level from which on
        (it and every larger level) the policy does not work; None if it works at the
        largest (or at no level)."""
        found = None
        for outcome in sorted(self.levels, key=lambda o: -o.sigma):
            if works(outcome, self.grid):
                return found
            found = outcome.sigma
        return None

    def verdict(self) -> str:
        """One line: where the policy works and where it stops."""
        at = self.works_at()
        if not at:
            return f"{self.label}: works at no measured noise level"
        stop = self.stops_at()
        return (f"{self.label}: works at sigma {', '.join(f'{s:g}' for s in at)}; "
                + (f"stops working from sigma {stop:g} on" if stop is not None
                   else "works at the largest level measured"))

    def as_dict(self) -> dict:
        return {"label": self.label, "shape": self.shape, "world": self.world,
                "grid": self.grid.as_dict(), "levels": [o.as_dict() for o in self.levels],
                "works_at": self.works_at(), "stops_at": self.stops_at()}


def study_policy(label: str, task: Task, policy: Policy | None, model: Model,
                 levels: Sequence[float], episodes: int, seed: int, greedy: bool = False,
                 on_block: Callable[[int], None] | None = None) -> PolicyStudy:
    """``policy``'s continuous runs at each noise level and its grid run (the same seed)."""
    outcomes = tuple(run_continuous(task, policy, model, sigma, episodes, seed, greedy,
                                    on_block) for sigma in check_noise(levels))
    return PolicyStudy(label=label, shape=task.shape.name, world=task.world.name,
                       grid=run_grid(task, policy, model, episodes, seed, greedy),
                       levels=outcomes)


COLUMNS = ("policy", "sigma", "success", "mean time", "median", "clear moves done",
           "drifts", "grid success", "grid steps", "works")


def table_rows(studies: Sequence[PolicyStudy]) -> list[list[str]]:
    """The study's table, a row per policy and noise level (``COLUMNS``)."""
    def num(value: float, digits: int = 2) -> str:
        return "-" if value is None or np.isnan(value) else f"{value:.{digits}f}"

    rows = []
    for s in studies:
        for o in s.levels:
            rows.append([s.label, f"{o.sigma:g}", f"{100 * o.success:.1f} %",
                         num(o.mean_time) + ("" if np.isnan(o.sem_time)
                                             else f" +- {o.sem_time:.2f}"),
                         num(o.median_time, 1), f"{100 * o.completed_moves:.1f} %"
                         if not np.isnan(o.completed_moves) else "-",
                         num(o.drifts, 4), f"{100 * s.grid.success:.1f} %",
                         num(s.grid.mean_steps), "yes" if works(o, s.grid) else "no"])
    return rows
