"""MAGRADASCENT, the paper's learner (ALGORITHMS.md section 4; paper Algorithm 1), over
CONJPOMDP iterations with ``shapeform.learn.gsearch``'s line search and GPOMDP estimates.

``MaGradAscent`` is the learner (``--method gpomdp``): all tables start at ones (or at
the tables of ``--init-policy FILE``, for a curriculum); with the
``per-agent`` schedule each agent in turn does one CONJPOMDP iteration along its own
``h_i`` while every estimate simulates the whole group (the paper exactly); with ``joint``
all agents move together along the concatenated direction with one line search. A shared
table (``--shared-policy``, the default) is a single "agent" whose gradient is the sum of
the agents', so with it the two schedules are the same algorithm (one line search).

Step sizes are measured as the largest change of any parameter (``s * max|d|``), so that
``step0``, ``step_min`` and ``step_max`` mean the same at every scale of the gradient
(which grows by orders of magnitude as the goal rate does). Each line search starts from
the step length its agent (or the group) used last.

Restarts (``restart_patience``): an ascent that stops improving is restarted from the
initial tables; after ``polish_after`` restarts, the best stalled ascent is polished
(``polish_range``, ``polish_t``) once.

Random streams: estimate ``e`` of line search ``k`` in iteration ``it`` draws from the
chains of key ``(it, k, e)``; ``e = 0`` is the estimate at the point the search chose and
the probes are ``e = 1`` (all of them, with common random numbers) or ``e = 1, 2, ...``.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.learn.config import TrainConfig
from shapeform.learn.gpomdp import Estimate, GpomdpEstimator, dot
from shapeform.learn.gsearch import Probe, SearchResult, gsearch, polak_ribiere
from shapeform.parallel import Executor
from shapeform.policy import Policy, load_policy, task_metadata
from shapeform.task import N_ACTIONS, N_OBS, Task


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
    if np.all(theta == theta[:1]):
        return np.repeat(theta[:1], tables, axis=0)
    if theta.shape[0] == tables:
        return theta.copy()
    group = "one shared table" if tables == 1 else f"{tables} agents"
    raise ShapeformError(
        f"{source}: its {theta.shape[0]} different agent tables cannot start {group}")


class MaGradAscent:
    """The paper's learner: MAGRADASCENT over CONJPOMDP/GSEARCH with GPOMDP estimates."""

    def __init__(self, task: Task, config: TrainConfig,
                 executor: Executor | None = None) -> None:
        self.task = task
        self.config = config
        self.tables = 1 if config.gpomdp.shared_policy else task.n_agents
        g = config.gpomdp
        self.estimator = GpomdpEstimator(task, g.beta, config.seed, shared=g.shared_policy,
                                         chains=g.chains, chain_min=g.chain_min,
                                         executor=executor,
                                         reset_after=config.reset_after,
                                         near_goal=config.near_goal,
                                         slack=config.goal_slack)
        shape = (self.tables, N_OBS, N_ACTIONS)
        self.theta = initial_theta(config, self.tables)
        self._init_digest = (hashlib.sha256(Path(g.init_policy).read_bytes()).hexdigest()
                             if g.init_policy else "")
        self.g = np.zeros(shape)
        self.h = np.zeros(shape)
        self.step_len = np.full(self.tables, float(config.gpomdp.step0))
        self.steps_per_goal = math.nan
        self.iteration = 0
        self.simulated_steps = 0
        self.started = False
        self.last_gg = np.full(self.tables, math.inf)
        self.events: list[str] = []
        # restarts (restart_patience): the iteration before the current ascent's first,
        # the best training steps per goal of this ascent and the iteration that set it
        self.epoch_start = 0
        self.epoch_best = math.inf
        self.epoch_best_iteration = 0
        self.restarts = 0
        self.polishing = False
        self.t_scale = 1.0
        """while polishing, the factor of t_min under T (1 to polish_t: ``_rescale_t``)"""
        self.best_stall = math.inf
        """the lowest training steps per goal at which an ascent (polished or not) stalled"""
        self.saved: dict[str, np.ndarray] | None = None
        """the ascent that stalled at ``best_stall`` while polishing had to wait
        (polish_after), to be polished later; None once polished"""

    def _goals(self) -> float:
        """Goals aimed for per estimate: goals_per_estimate, or (goals_start > 0) from
        goals_start growing by goals_growth per iteration of the current ascent."""
        c = self.config.gpomdp
        if c.goals_start <= 0:
            return c.goals_per_estimate
        n = max(self.iteration - self.epoch_start - 1, 0)
        return min(c.goals_per_estimate, c.goals_start * c.goals_growth ** min(n, 200))

    # --- estimates --------------------------------------------------------------------

    def _t(self) -> int:
        """T for the next line search: fixed, or enough goals for the current policy."""
        c = self.config.gpomdp
        if c.estimate_steps > 0:
            return int(c.estimate_steps)
        if not math.isfinite(self.steps_per_goal):
            return int(c.t_max)
        wanted = math.ceil(self._goals() * self.steps_per_goal)
        return int(min(max(wanted, self._t_floor()), c.t_max))

    def _t_floor(self) -> int:
        """The least adaptive T: t_min, times ``t_scale`` while polishing (at most t_max)."""
        c = self.config.gpomdp
        return int(min(c.t_min * (self.t_scale if self.polishing else 1.0), c.t_max))

    def _rescale_t(self, result: SearchResult) -> None:
        """While polishing: double ``t_scale`` (up to polish_t) when the search's first
        probe could not tell the sign of ``p`` (``|p|`` under 2 standard errors), halve it
        (down to 1) when it could by far (over 4): near an optimum the gradient shrinks
        against its noise, and only the tasks that need longer estimates pay for them."""
        first = result.probes[0] if result.probes else None
        if not self.polishing or first is None or not first.eps > 0:
            return
        t = abs(first.p) / first.eps
        if t < 2.0:
            self.t_scale = min(2.0 * self.t_scale, self.config.gpomdp.polish_t)
        elif t > 4.0:
            self.t_scale = max(self.t_scale / 2.0, 1.0)

    def _estimate(self, theta: np.ndarray, n_steps: int, key: tuple[int, ...],
                  direction: np.ndarray | None = None) -> Estimate:
        est = self.estimator.estimate(theta, n_steps, key, direction)
        self.simulated_steps += est.steps
        self._count_estimates += 1
        self._count_goals += est.goals
        return est

    def _start(self) -> None:
        """The first estimate at the initial tables, growing T until it sees enough goals."""
        c = self.config.gpomdp
        if c.init_policy:
            self.events.append(
                f"iteration 0: tables from {c.init_policy} (sha256 {self._init_digest})")
        n_steps = int(c.estimate_steps or c.t_min)
        attempt = 0
        goals = self._goals()
        first = self.epoch_start  # 0 for the run's first ascent: its keys are unchanged
        while True:
            est = self._estimate(self.theta, n_steps, (first, 0, attempt))
            if c.estimate_steps or est.goals >= goals or n_steps >= c.t_max:
                break
            factor = 4.0 if est.goals == 0 else goals / est.goals * 1.2
            n_steps = int(min(c.t_max, max(2 * n_steps, n_steps * factor)))
            attempt += 1
        self.g = est.grad.copy()
        self.h = est.grad.copy()
        self.steps_per_goal = est.steps_per_goal
        self.last_gg = np.array([dot(g, g) for g in self.g])
        self.started = True

    # --- one iteration ----------------------------------------------------------------

    def iterate(self) -> dict[str, float]:
        """One cycle of MAGRADASCENT: a CONJPOMDP iteration per agent (``per-agent``) or
        one for the whole group (``joint``)."""
        c = self.config.gpomdp
        self._count_estimates = 0
        self._count_goals = 0
        if (c.restart_patience and self.started
                and self.iteration - self.epoch_best_iteration >= c.restart_patience):
            self._stalled()
        self.iteration += 1
        if not self.started:
            self._start()
        # the schedule's blocks: the tables one line search moves together
        blocks = ([[i] for i in range(self.tables)] if c.schedule == "per-agent"
                  else [list(range(self.tables))])
        counts = {"probes": 0, "resets": 0, "cap_bracket": 0, "cap_s_min": 0, "cap_s_max": 0,
                  "backtracks": 0, "stays": 0}
        lengths, t_used, steps_s = [], [], []
        for k, block in enumerate(blocks, start=1):
            n_steps = self._t()
            t_used.append(n_steps)
            result, est = self._line_search(k, block, n_steps, counts)
            lengths.append(result.step * float(np.abs(self.h[block]).max(initial=0.0)))
            steps_s.append(result.step)
            # refresh own: this search's block only; all: every table, one at a time
            for j in ([block] if c.refresh == "own" else [[j] for j in range(self.tables)]):
                delta = est.grad[j]
                h_new, _, reset = polak_ribiere(self.g[j], self.h[j], delta, c.cg_rule)
                counts["resets"] += int(reset)
                self.g[j] = delta
                self.h[j] = h_new
            if est.goals:
                self.steps_per_goal = est.steps_per_goal
            self.last_gg = np.array([dot(g, g) for g in est.grad])
        if self.steps_per_goal < self.epoch_best * (1.0 - c.restart_tol):
            self.epoch_best, self.epoch_best_iteration = self.steps_per_goal, self.iteration
        return {
            "simulated_steps": float(self.simulated_steps),
            "estimates": float(self._count_estimates),
            "goals": float(self._count_goals),
            "estimate_steps": float(np.mean(t_used)),
            "train_steps_per_goal": float(self.steps_per_goal),
            "line_search_probes": float(counts["probes"]),
            "step_size": float(np.mean(steps_s)),
            "step_length": float(np.mean(lengths)),
            "grad_norm": float(np.sqrt(np.sum(self.g * self.g))),
            "dir_norm": float(np.sqrt(np.sum(self.h * self.h))),
            "cg_resets": float(counts["resets"]),
            "cap_bracket": float(counts["cap_bracket"]),
            "cap_s_min": float(counts["cap_s_min"]),
            "cap_s_max": float(counts["cap_s_max"]),
            "backtracks": float(counts["backtracks"]),
            "stays": float(counts["stays"]),
            "restarts": float(self.restarts),
            "polishing": float(self.polishing),
        }

    # --- restarts ---------------------------------------------------------------------

    def _stalled(self) -> None:
        """The current ascent has not improved for restart_patience iterations: polish it
        (polish_range) if it is within restart_tol of the best any ascent, polished or not,
        stalled at, not yet polished, and at least polish_after ascents have been restarted
        before it; else restart."""
        c = self.config.gpomdp
        best = self.best_stall
        self.best_stall = min(best, self.epoch_best)    # a polished stall sets the bar too
        if self.polishing or not c.polish_range:
            self._restart()
            return
        if self.restarts < c.polish_after:      # still exploring: keep the best, restart
            if self.epoch_best <= best:
                self.saved = self._ascent()
            self._restart()
            return
        if self.epoch_best > best * (1.0 + c.restart_tol):
            if self.saved is None:
                self._restart()
                return
            self.events.append(f"iteration {self.iteration}: back to the best stalled "
                               f"ascent (steps per goal "
                               f"{float(self.saved['steps_per_goal']):.4g})")
            self._load_ascent(self.saved)
        self.saved = None
        self.events.append(f"iteration {self.iteration}: polish with theta_range "
                           f"{c.polish_range:g} (steps per goal {self.steps_per_goal:.4g}, "
                           f"best {self.best_stall:.4g})")
        self.polishing = True
        self.t_scale = 1.0
        self.epoch_best = math.inf  # the polished ascent's own progress from here
        self.epoch_best_iteration = self.iteration

    def _ascent(self) -> dict[str, np.ndarray]:
        """The current ascent's search state (its point, CG vectors, step lengths), as
        copies: what ``saved`` keeps and the checkpoint holds."""
        return {"theta": self.theta.copy(), "g": self.g.copy(), "h": self.h.copy(),
                "step_len": self.step_len.copy(), "last_gg": self.last_gg.copy(),
                "steps_per_goal": np.array(self.steps_per_goal)}

    def _load_ascent(self, state: dict[str, np.ndarray]) -> None:
        """Back to an ascent's search state (``_ascent``'s keys), copied as float64."""
        self.theta, self.g, self.h, self.step_len, self.last_gg = (
            np.asarray(state[k], dtype=np.float64).copy()
            for k in ("theta", "g", "h", "step_len", "last_gg"))
        self.steps_per_goal = float(state["steps_per_goal"])

    def _restart(self) -> None:
        """Back to the initial tables (restart_patience): this ascent has stalled. The run
        keeps the best policy it has seen; the new ascent's estimates draw fresh streams
        (their keys carry the iteration)."""
        self.events.append(
            f"iteration {self.iteration}: restart (steps per goal {self.steps_per_goal:.4g}, "
            f"best {self.epoch_best:.4g} at iteration {self.epoch_best_iteration})")
        shape = self.theta.shape
        self.theta = initial_theta(self.config, self.tables)
        self.g = np.zeros(shape)
        self.h = np.zeros(shape)
        self.step_len = np.full(self.tables, float(self.config.gpomdp.step0))
        self.steps_per_goal = math.nan
        self.last_gg = np.full(self.tables, math.inf)
        self.started = False
        self.epoch_start = self.iteration
        self.epoch_best = math.inf
        self.epoch_best_iteration = self.iteration
        self.restarts += 1
        self.polishing = False

    def _line_search(self, k: int, block: list[int], n_steps: int,
                     counts: dict[str, int]) -> tuple[SearchResult, Estimate]:
        """GSEARCH along ``h`` restricted to the tables of ``block`` (a block of the
        schedule: one agent's table, or all of them), then the estimate at
        the chosen point (backtracking to the last live point if it saw no goal)."""
        c = self.config.gpomdp
        direction = np.zeros_like(self.theta)
        direction[block] = self.h[block]
        scale = float(np.abs(direction).max(initial=0.0))
        theta0 = self.theta
        at = self._point
        if scale == 0.0:
            counts["stays"] += 1
            return SearchResult(0.0, None, None), self._estimate(theta0, n_steps, (self.iteration, k, 0))
        probe_index = [0]
        rate0 = 1.0 / self.steps_per_goal
        t_now = [n_steps]
        goals = self._goals()

        def probe(s: float) -> Probe:
            probe_index[0] += 1
            e = 1 if c.crn else probe_index[0]
            est = self._estimate(at(theta0, s, direction), t_now[0], (self.iteration, k, e),
                                 direction)
            ok = est.goals > 0 and est.goals / est.steps >= c.rate_guard * rate0
            if c.shrink_probes and c.estimate_steps == 0 and est.goals > 4 * goals:
                wanted = math.ceil(goals * est.steps_per_goal)
                t_now[0] = max(min(t_now[0], wanted), min(self._t_floor(), t_now[0]))
            return Probe(s, est.p, c.sign_z * est.p_se + c.sign_eps, ok)

        unit = scale if c.step_unit == "largest" else 1.0
        length = float(self.step_len[block[0]]) if c.step_reuse else float(c.step0)
        result = gsearch(probe, length / unit, c.step_min / unit, c.step_max / unit,
                         c.max_brackets)
        counts["probes"] += len(result.probes)
        self._rescale_t(result)
        for cap in result.fired:
            counts[f"cap_{cap}"] += 1
            self.events.append(f"iteration {self.iteration}, search {k}: the {cap} cap fired "
                               f"(step length {result.step * scale:.4g})")
        n_steps = t_now[0]
        est = self._estimate(at(theta0, result.step, direction), n_steps, (self.iteration, k, 0))
        if est.goals == 0 and result.step > 0:
            back = result.minus.step if result.minus is not None and result.minus.step < result.step else 0.0
            self.events.append(f"iteration {self.iteration}, search {k}: no goal at step length "
                               f"{result.step * scale:.4g}; back to {back * scale:.4g}")
            counts["backtracks"] += 1
            result.step = back
            est = self._estimate(at(theta0, back, direction), n_steps, (self.iteration, k, 0))
        if result.step > 0:
            self.theta = at(theta0, result.step, direction)
            new_len = min(max(result.step * unit, c.step_min), c.step_max)
        else:
            counts["stays"] += 1
            new_len = max(length / 4, c.step_min)
        self.step_len[block] = new_len
        return result, est

    def _point(self, theta0: np.ndarray, s: float, direction: np.ndarray) -> np.ndarray:
        """``theta0 + s d``, with ``theta_range``: every row lifted to within ``theta_range``
        of its largest entry (so no action's probability falls below about
        ``exp(-theta_range) / 5``: a group cannot freeze for long in a configuration
        where every agent's policy says wait)."""
        theta = theta0 + s * direction
        c = self.config.gpomdp
        limit = c.polish_range if self.polishing else c.theta_range
        if limit > 0:
            theta = np.maximum(theta, theta.max(axis=-1, keepdims=True) - limit)
        return theta

    # --- the Learner protocol -----------------------------------------------------------

    def policy(self) -> Policy:
        theta = self.theta
        if self.tables == 1 and self.task.n_agents > 1:
            theta = np.repeat(theta, self.task.n_agents, axis=0)
        return Policy(theta=theta.copy(), method="gpomdp", **task_metadata(self.task))

    def converged(self) -> bool:
        """Every agent's ``g . g`` below ``grad_tol`` at the current point (Algorithm 1,
        line 11); never with ``grad_tol = 0``."""
        tol = self.config.gpomdp.grad_tol
        return tol > 0 and bool(np.all(self.last_gg < tol))

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {
            **self._ascent(),
            "iteration": np.array(self.iteration, dtype=np.int64),
            "simulated_steps": np.array(self.simulated_steps, dtype=np.int64),
            "started": np.array(self.started),
            "epoch": np.array([self.epoch_start, self.epoch_best_iteration, self.restarts],
                              dtype=np.int64),
            "epoch_best": np.array([self.epoch_best, self.best_stall]),
            "polishing": np.array(self.polishing),
            "t_scale": np.array(self.t_scale),
            **({f"saved_{k}": v.copy() for k, v in self.saved.items()} if self.saved else {}),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        theta = np.asarray(arrays["theta"], dtype=np.float64)
        if theta.shape != self.theta.shape:
            raise ShapeformError(
                f"checkpoint holds tables of shape {theta.shape}, expected {self.theta.shape}")
        self._load_ascent(arrays)
        self.iteration = int(arrays["iteration"])
        self.simulated_steps = int(arrays["simulated_steps"])
        self.started = bool(arrays["started"])
        if "epoch" in arrays:  # version 0.1 checkpoints have no restarts
            self.epoch_start, self.epoch_best_iteration, self.restarts = (
                int(v) for v in arrays["epoch"])
            self.epoch_best, self.best_stall = (float(v) for v in arrays["epoch_best"])
            self.polishing = bool(arrays["polishing"])
        self.t_scale = float(arrays["t_scale"]) if "t_scale" in arrays else 1.0
        keys = [k for k in arrays if k.startswith("saved_")]
        self.saved = ({k[len("saved_"):]: np.asarray(arrays[k]).copy() for k in keys}
                      if keys else None)
