"""MAGRADASCENT, the paper's learner (ALGORITHMS.md section 4; paper Algorithm 1), over
CONJPOMDP iterations with ``shapeform.learn.gsearch``'s line search and GPOMDP estimates.

``MaGradAscent`` is the learner (``--method magradascent``, stored as ``gpomdp``): all
tables start at ones (or at the tables of ``--init-policy FILE``, for a curriculum); with
the ``per-agent`` schedule each agent in turn does one CONJPOMDP iteration along its own
``h_i`` while every estimate simulates the whole group (the paper exactly); with ``joint``
all agents move together along the concatenated direction with one line search. A shared
table (``--shared-policy``, the default) is a single "agent" whose gradient is the sum of
the agents', so with it the two schedules are the same algorithm (one line search).

It is three parts and a loop over the schedule's blocks:

- ``conjpomdp``: the ascent's state (``AscentState``) and ``conjpomdp_step``, one
  CONJPOMDP iteration (GSEARCH, the estimate at the chosen point, Polak-Ribiere);
- ``tschedule``: ``TSchedule``, how many steps each estimate simulates;
- ``restarts``: ``RestartController``, when an ascent that stopped improving restarts
  from the initial tables or is polished.

Each part writes and reads its own checkpoint arrays; the learner adds the iteration,
the simulated steps and whether the ascent has made its first estimate.

Step sizes are measured as the largest change of any parameter (``s * max|d|``), so that
``step0``, ``step_min`` and ``step_max`` mean the same at every scale of the gradient
(which grows by orders of magnitude as the goal rate does). Each line search starts from
the step length its agent (or the group) used last.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections import Counter
from pathlib import Path

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.learn.config import TrainConfig
from shapeform.learn.conjpomdp import AscentState, Search, conjpomdp_step, start
from shapeform.learn.finals import EXPLORING, Finals
from shapeform.learn.gpomdp import Estimate, GpomdpEstimator
from shapeform.learn.mixture import TaskSetEstimator
from shapeform.learn.restarts import RestartController
from shapeform.learn.tied import tie
from shapeform.learn.tschedule import TSchedule
from shapeform.parallel import Executor
from shapeform.policy import Policy, load_policy, task_metadata
from shapeform.task import N_ACTIONS, N_OBS, Task
from shapeform.taskset import TaskSet

TALLY = ("probes", "resets", "cap_bracket", "cap_s_min", "cap_s_max", "backtracks", "stays")
"""What an iteration counts (its history row's columns, some renamed)."""


def initial_theta(config: TrainConfig, tables: int) -> np.ndarray:
    """The tables at iteration 0: all ones, or those of the policy file
    ``config.gpomdp.init_policy``.

    A file whose agents all have the same table (a shared-table run's) can start any group,
    shared or not, of any size: the table is indexed by observation, not by agent. A file
    with different tables starts only independent tables, one per agent, of as many agents.
    """
    if not config.gpomdp.init_policy:
        return np.ones((tables, N_OBS, N_ACTIONS))
    source = config.gpomdp.init_policy
    policy = load_policy(source)
    if policy.kind != "softmax":
        raise ShapeformError(
            f"{source}: an initial policy must be a softmax table, not a {policy.kind!r} one")
    theta = policy.theta
    if policy.shared or np.all(theta == theta[:1]):
        return np.repeat(theta[:1], tables, axis=0)
    if theta.shape[0] == tables:
        return theta.copy()
    group = "one shared table" if tables == 1 else f"{tables} agents"
    raise ShapeformError(
        f"{source}: its {theta.shape[0]} different agent tables cannot start {group}")


def widened(first: float, done: int, rate: float, slow_from: float, slow_to: float,
            slow_rate: float) -> float:
    """A range ``done`` iterations after ``first``: ``rate`` wider an iteration, but
    ``slow_rate`` wider while it is between ``slow_from`` and ``slow_to``."""
    now, left = first, float(done)
    for end, pace in ((slow_from, rate), (slow_to, slow_rate)):
        if now < end:
            need = (end - now) / pace
            if left <= need:
                return now + pace * left
            now, left = end, left - need
    return now + rate * left


class MaGradAscent:
    """The paper's learner: MAGRADASCENT over CONJPOMDP/GSEARCH with GPOMDP estimates."""

    def __init__(self, task: Task | TaskSet, config: TrainConfig,
                 executor: Executor | None = None) -> None:
        """``task``: the task trained on, or a task set (``shapeform.taskset``: one
        shared table, ``learn.mixture``'s estimates; the policy is its home task's)."""
        self.task = task.home if isinstance(task, TaskSet) else task
        self.config = config
        self.tables = 1 if config.gpomdp.shared_policy else task.n_agents
        g = config.gpomdp
        options = {"chains": g.chains, "chain_min": g.chain_min,
                   "reset_after": config.reset_after, "near_goal": config.near_goal,
                   "slack": config.goal_slack, "reward": config.reward}
        self.estimator: GpomdpEstimator | TaskSetEstimator = (
            TaskSetEstimator(task, g.beta, config.seed, executor, **options)
            if isinstance(task, TaskSet) else
            GpomdpEstimator(task, g.beta, config.seed, shared=g.shared_policy,
                            executor=executor, **options))
        self._columns: dict[str, float] = {}
        """the last estimate at a chosen point's own history columns (a task set's)"""
        self._initial = initial_theta(config, self.tables)
        """the tables every ascent starts from (read once: a restart does not reread them)"""
        self._initial_width = float(np.max(self._initial.max(axis=-1)
                                           - self._initial.min(axis=-1)))
        """the widest row of the initial tables: an annealed floor never starts under it"""
        self.snapshot: tuple[dict[str, np.ndarray], int] | None = None
        """restart_range: the first ascent's search state at the end of the first
        iteration whose range reached it, and that iteration's index in the ascent"""
        self.ascent = AscentState.fresh(self._initial.copy(), g.step0)
        self._init_digest = (hashlib.sha256(Path(g.init_policy).read_bytes()).hexdigest()
                             if g.init_policy else "")
        self.schedule = TSchedule(g)
        self.restarts = RestartController(g)
        self.finals = Finals(g)
        self.iteration = 0
        self.simulated_steps = 0
        self.events: list[str] = []
        self._tally: Counter = Counter()

    def _fresh(self) -> AscentState:
        """A new ascent at the initial tables; with a ``snapshot`` (``restart_range``), the
        snapshot's search state, its range schedule going on from the iteration after the
        snapshot's (its estimates draw fresh streams: their keys carry the iteration)."""
        if self.snapshot is not None:
            arrays, n = self.snapshot
            self.restarts.offset = n + 1
            self.events.append(f"iteration {self.iteration}: from the ascent's point at "
                               f"range {self.theta_range(n):g} (restart_range)")
            return AscentState.from_arrays(arrays)
        self.restarts.offset = 0
        return AscentState.fresh(self._initial.copy(), self.config.gpomdp.step0)

    @property
    def theta(self) -> np.ndarray:
        """The current point: float64[tables, N_OBS, 5]."""
        return self.ascent.theta

    def _estimate(self, theta: np.ndarray, n_steps: int, key: tuple[int, ...],
                  direction: np.ndarray | None = None) -> Estimate:
        est = self.estimator.estimate(theta, n_steps, key, direction)
        if self._tied():
            est = dataclasses.replace(est, grad=tie(est.grad))
        self.simulated_steps += est.steps
        self._tally["estimates"] += 1
        self._tally["goals"] += est.goals
        return est

    def _tied(self) -> bool:
        """Whether this iteration's estimates give the tied gradient (``tie_iterations``:
        an unpolished, exploring ascent's first iterations; ``learn.tied``)."""
        return bool(self.config.gpomdp.tie_iterations and not self.restarts.polishing
                    and self.finals.stage == EXPLORING
                    and self.restarts.into_ascent(self.iteration)
                    < self.config.gpomdp.tie_iterations)

    def _search(self, k: int, block: list[int]) -> Search:
        """What the ``k``-th CONJPOMDP iteration of this cycle takes besides the ascent."""
        c = self.config.gpomdp
        n = self.restarts.into_ascent(self.iteration)
        polishing = self.restarts.polishing
        refresh = [block] if c.refresh == "own" else [[j] for j in range(self.tables)]
        if self.finals.stage != EXPLORING:  # every estimate finals' T: none shortened
            return Search(c, self._estimate, (self.iteration, k), self.schedule.goals(n),
                          self.finals.steps(), c.polish_range, refresh)
        return Search(c, self._estimate, (self.iteration, k), self.schedule.goals(n),
                      self.schedule.floor(polishing),
                      self.polish_range() if polishing else self.theta_range(n), refresh)

    def polish_range(self) -> float:
        """The polished ascent's floor range: ``polish_range``; annealed, from
        ``theta_range`` ``anneal_rate`` wider each polished iteration up to it."""
        c = self.config.gpomdp
        return self._annealed(c.theta_range, self.iteration - self.restarts.polish_start - 1,
                              c.polish_range)

    def theta_range(self, n: int) -> float:
        """The floor's range in the ``n``-th iteration (from 0) of an unpolished ascent:
        ``theta_range``, or annealed (``anneal_start``): from ``anneal_start``,
        ``anneal_rate`` wider each iteration, up to ``theta_range``. Annealing is a
        continuation: the floor's optimum moves smoothly as the floor widens, and the
        ascent follows it from the uniform policy, where ascending at the full range from
        the start follows the gradient into whatever basin it points at first."""
        c = self.config.gpomdp
        return self._annealed(c.anneal_start, n, c.theta_range)

    def _annealed(self, begin: float, done: int, top: float) -> float:
        """``top``, or with ``anneal_start`` set: ``begin`` (at least the initial tables'
        widest row) plus ``anneal_rate`` per iteration ``done``, up to ``top``; with
        ``anneal_slow_from`` set, by ``anneal_slow_rate`` instead between it and
        ``anneal_slow_to``."""
        c = self.config.gpomdp
        if not c.anneal_start or not c.theta_range:
            return top
        first = max(begin, self._initial_width)
        if not c.anneal_slow_from:
            return min(top, first + c.anneal_rate * max(done, 0))
        return min(top, widened(first, max(done, 0), c.anneal_rate, c.anneal_slow_from,
                                c.anneal_slow_to, c.anneal_slow_rate))

    def _widened(self) -> bool:
        """Whether the current ascent may stall: always, but with ``restart_range`` set
        only once its (unpolished) range has widened to ``theta_range`` (so that every
        try from the snapshot crosses the ranges where the basins part)."""
        c = self.config.gpomdp
        if not c.restart_range or self.restarts.polishing:
            return True
        return self.theta_range(self.restarts.into_ascent(self.iteration)) >= c.theta_range

    def _stalled_exploring(self) -> AscentState:
        """With finalists: a stalled ascent's tables offered to the finals' pool, then a
        restart, or once ``polish_after`` ascents have stalled, the first trial."""
        self.finals.offer(self.restarts.epoch_best, self.ascent.theta)
        if self.restarts.restarts + 1 < self.config.gpomdp.polish_after:
            return self.restarts.restart(self.iteration, self.ascent, self._fresh, self.events)
        self.events.append(f"iteration {self.iteration}: the finals: "
                           f"{len(self.finals.pool)} finalists (stalls "
                           f"{', '.join(f'{v:.4g}' for v in self.finals.stalls)})")
        self.restarts.new_ascent(self.iteration)
        self.restarts.offset = 0
        return self.finals.begin()

    # --- one iteration ----------------------------------------------------------------

    def iterate(self) -> dict[str, float]:
        """One cycle of MAGRADASCENT: a CONJPOMDP iteration per agent (``per-agent``) or
        one for the whole group (``joint``)."""
        c = self.config.gpomdp
        self._tally = Counter({k: 0 for k in (*TALLY, "estimates", "goals")})
        if self.finals.due():
            self.ascent = self.finals.switch(self.ascent, self._estimate, self.events,
                                             self.iteration)
            self.restarts.new_ascent(self.iteration)
        elif (self.finals.stage == EXPLORING and self.finals.on
              and self.restarts.due(self.iteration, self.ascent.started)):
            self.ascent = self._stalled_exploring()
        elif (not self.finals.on and self.restarts.due(self.iteration, self.ascent.started)
              and self._widened()):
            polishing = self.restarts.polishing
            self.ascent = self.restarts.stalled(self.iteration, self.ascent, self._fresh,
                                                self.events)
            if self.restarts.polishing and not polishing:
                self.schedule.t_scale = 1.0
        self.iteration += 1
        n = self.restarts.into_ascent(self.iteration)
        if not self.ascent.started:
            if c.init_policy:
                self.events.append(f"iteration 0: tables from {c.init_policy} "
                                   f"(sha256 {self._init_digest})")
            first = (c if self.finals.stage == EXPLORING
                     else dataclasses.replace(c, estimate_steps=self.finals.steps()))
            start(self.ascent, first, self._estimate, self.restarts.epoch_start,
                  self.schedule.goals(n))
        # the schedule's blocks: the tables one line search moves together
        blocks = ([[i] for i in range(self.tables)] if c.schedule == "per-agent"
                  else [list(range(self.tables))])
        lengths, t_used, steps_s = [], [], []
        for k, block in enumerate(blocks, start=1):
            n_steps = (self.finals.steps() if self.finals.stage != EXPLORING else
                       self.schedule.t(self.ascent.steps_per_goal, n, self.restarts.polishing))
            t_used.append(n_steps)
            step = conjpomdp_step(self.ascent, block, n_steps, self._search(k, block),
                                  self._tally, self.events)
            self._columns = step.estimate.columns()
            self.schedule.rescale(step.result, self.restarts.polishing)
            lengths.append(step.length)
            steps_s.append(step.result.step)
        self.restarts.progress(self.iteration, self.ascent.steps_per_goal)
        if self.finals.stage != EXPLORING:
            self.finals.after()
        if (c.restart_range and self.snapshot is None and not self.restarts.polishing
                and self.theta_range(n) >= c.restart_range):
            self.snapshot = (self.ascent.arrays(), n)
        a, tally = self.ascent, self._tally
        return {
            "simulated_steps": float(self.simulated_steps),
            "estimates": float(tally["estimates"]),
            "goals": float(tally["goals"]),
            "estimate_steps": float(np.mean(t_used)),
            "train_steps_per_goal": float(a.steps_per_goal),
            "line_search_probes": float(tally["probes"]),
            "step_size": float(np.mean(steps_s)),
            "step_length": float(np.mean(lengths)),
            "grad_norm": float(np.sqrt(np.sum(a.g * a.g))),
            "dir_norm": float(np.sqrt(np.sum(a.h * a.h))),
            "cg_resets": float(tally["resets"]),
            "cap_bracket": float(tally["cap_bracket"]),
            "cap_s_min": float(tally["cap_s_min"]),
            "cap_s_max": float(tally["cap_s_max"]),
            "backtracks": float(tally["backtracks"]),
            "stays": float(tally["stays"]),
            "restarts": float(self.restarts.restarts),
            "polishing": float(self.restarts.polishing),
            **({"finals": float(self.finals.stage)} if self.finals.on else {}),
            **self._columns,
        }

    # --- the Learner protocol -----------------------------------------------------------

    def warm_up(self) -> None:
        """Compile the estimates' kernels (``GpomdpEstimator.warm_up``) at the current
        point; the ascent, its counts and its streams are untouched."""
        self.estimator.warm_up(self.theta)

    def policy(self) -> Policy:
        """The current point as a policy (a shared table once, for all the agents)."""
        return Policy(theta=self.theta.copy(), method="gpomdp", agents=self.task.n_agents,
                      reward=self.config.reward, **task_metadata(self.task))

    def converged(self) -> bool:
        """Every agent's ``g . g`` below ``grad_tol`` at the current point (Algorithm 1,
        line 11); never with ``grad_tol = 0``."""
        tol = self.config.gpomdp.grad_tol
        return tol > 0 and bool(np.all(self.ascent.last_gg < tol))

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The checkpoint: each part's arrays, and the learner's own (iteration, simulated
        steps, whether the ascent has started)."""
        return {
            **self.ascent.arrays(),
            "iteration": np.array(self.iteration, dtype=np.int64),
            "simulated_steps": np.array(self.simulated_steps, dtype=np.int64),
            "started": np.array(self.ascent.started),
            **self.restarts.arrays(),
            **self.schedule.arrays(),
            **self.finals.arrays(),
            **({f"snapshot_{k}": v for k, v in self.snapshot[0].items()}
               | {"snapshot_n": np.array(self.snapshot[1], dtype=np.int64)}
               if self.snapshot is not None else {}),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        theta = np.asarray(arrays["theta"], dtype=np.float64)
        if theta.shape != self.theta.shape:
            raise ShapeformError(
                f"checkpoint holds tables of shape {theta.shape}, expected {self.theta.shape}")
        self.ascent = AscentState.from_arrays(arrays, started=bool(arrays["started"]))
        self.iteration = int(arrays["iteration"])
        self.simulated_steps = int(arrays["simulated_steps"])
        self.restarts.load(arrays)
        self.schedule.load(arrays)
        self.finals.load(arrays)
        self.snapshot = None
        if "snapshot_n" in arrays:
            state = AscentState.from_arrays(arrays, prefix="snapshot_")
            self.snapshot = (state.arrays(), int(arrays["snapshot_n"]))
