"""The hysteretic Q-learning baseline as a learner (``shapeform train --method hql``).

Paper section V-B: every agent learns its own Q table with the hysteretic update
(ALGORITHMS.md section 5; the kernel is ``shapeform.kernels.hql.hysteretic_q``), acting
epsilon-greedily in one continuing training run. One ``iterate`` is ``hql_chunk`` steps of
that run; the learner has converged when ``hql_steps`` steps are done (paper: 5,000,000).

Configuration (fields of ``TrainConfig``, recorded in the run's ``config.json``):
``alpha`` (0.1) and ``beta_h`` (0.01), the learning rates for positive and negative
``delta``; ``epsilon`` (0.1), the exploration rate in training and in the saved policy;
``gamma`` (0.9; the paper gives none), the discount; ``hql_terminal`` (True), whether a
rewarded step ends an episode (no bootstrap) or bootstraps from the fresh start's
observation; ``hql_steps``, ``hql_chunk``; ``hql_ties`` (``random``), how greedy ties
are broken: ``random`` (uniform among the tied best, drawn from the stream; the saved
table then evaluates exactly as trained, ``Policy`` splitting ties evenly) or ``lowest``
(the lowest action number, so an unseen observation always means "up"; an experiment
about the paper's wall-bound HQL groups: its saved table has ties broken by subtracting
``TIE_BIAS * u`` from ``Q[y, u]``, so that evaluation breaks them the same way).

Randomness: one SplitMix64 stream ``stream_state(seed, HQL)``, carried across chunks. The
run's whole state (Q tables, random state, the agents' cells, the random-start shuffle
order, steps and goals so far) is in ``state_arrays``, so a resumed run takes exactly the
steps an uninterrupted one would.
"""

from __future__ import annotations

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.kernels.hql import HqlParams, hysteretic_q
from shapeform.kernels.rules import reward_code
from shapeform.learn.config import TrainConfig
from shapeform.policy import Policy, task_metadata
from shapeform.seeding import HQL, WARMUP, stream_state
from shapeform.task import AGENT, N_ACTIONS, N_OBS, Task

TIE_BIAS = 1e-12
"""Subtracted per action number from a ``lowest``-ties policy's table: far below any
difference between learned Q-values, far above the float resolution of values near 1."""


class HQLLearner:
    """Independent hysteretic Q-learners, one table ``q[i, y, u]`` per agent (start 0)."""

    method = "hql"

    def __init__(self, task: Task, config: TrainConfig, executor: object = None) -> None:
        # executor: accepted for the Learner protocol and unused (one sequential chain);
        # the settings were checked by TrainConfig (learn.checks.check)
        self.task = task
        self.config = config
        n = task.n_agents
        self.q = np.zeros((n, N_OBS, N_ACTIONS), dtype=np.float64)
        self.rng = stream_state(config.seed, HQL)
        self.grid = task.grid0.copy()
        self.pos = np.full(n, -1, dtype=np.int64)
        self.free_idx = task.free_idx.copy()
        self.since = np.zeros(1, dtype=np.int64)
        self.frozen = np.zeros(n, dtype=np.int64)
        self.steps_done = 0
        self.goals = 0
        self._obs = np.zeros(n, dtype=np.int64)
        self._actions = np.zeros(n, dtype=np.int64)

    def iterate(self) -> dict[str, float]:
        """Run the next ``hql_chunk`` steps (fewer if ``hql_steps`` is reached first).

        Returns ``simulated_steps`` (total so far), ``goals`` (rewarded steps in this
        chunk), ``train_steps_per_goal`` (steps of this chunk per goal reached in it: the
        training run's own steps-to-goal, exploration included) and ``visited_codes``
        (observation rows touched by any agent).
        """
        c = self.config
        n_steps = min(int(c.hql.chunk), int(c.hql.steps) - self.steps_done)
        if n_steps <= 0:
            return self._row(0, 0)
        goals = self._run(n_steps, self.q, self.free_idx,
                          (self.grid, self.pos, self.since, self.rng, self.frozen),
                          (self._obs, self._actions))
        self.steps_done += n_steps
        self.goals += int(goals)
        return self._row(n_steps, int(goals))

    def _run(self, n_steps: int, q: np.ndarray, free_idx: np.ndarray, run: tuple,
             scratch: tuple[np.ndarray, np.ndarray]) -> int:
        """``n_steps`` steps of ``hysteretic_q`` on ``q``, ``free_idx`` and the run's state
        ``run`` (the kernel's), all updated in place; the rewarded steps."""
        c = self.config
        h = c.hql
        params = HqlParams(float(h.alpha), float(h.beta), float(h.gamma), float(h.epsilon),
                           bool(h.terminal), h.ties == "lowest")
        return int(hysteretic_q(self.task.kernel(free_idx), q, int(n_steps),
                                int(c.reset_after), reward_code(c.reward), params, run,
                                scratch, self.task.perturbations.kernel()))

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) ``hysteretic_q`` for this run's argument
        types: one step on copies of the run's arrays, from a fresh start drawn from the
        throwaway stream ``stream_state(seed, WARMUP)``; the learner is untouched."""
        pos = np.full_like(self.pos, -1)
        self._run(1, self.q.copy(), self.task.free_idx.copy(),
                  (self.task.grid0.copy(), pos, np.zeros_like(self.since),
                   stream_state(self.config.seed, WARMUP), np.zeros_like(self.frozen)),
                  (np.zeros_like(self._obs), np.zeros_like(self._actions)))

    def _row(self, n_steps: int, goals: int) -> dict[str, float]:
        return {
            "simulated_steps": float(self.steps_done),
            "goals": float(goals),
            "train_steps_per_goal": float(n_steps / goals) if goals else float("nan"),
            "visited_codes": float(np.count_nonzero(np.any(self.q != 0.0, axis=(0, 2)))),
        }

    def policy(self) -> Policy:
        """The Q tables as an epsilon-greedy ``q`` policy (ties split evenly; with
        ``lowest`` ties, broken toward the lowest action number)."""
        theta = self.q.copy()
        if self.config.hql.ties == "lowest":
            theta -= TIE_BIAS * np.arange(N_ACTIONS)
        return Policy(theta=theta, method="hql", kind="q",
                      epsilon=float(self.config.hql.epsilon), reward=self.config.reward,
                      **task_metadata(self.task))

    def converged(self) -> bool:
        return self.steps_done >= int(self.config.hql.steps)

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {
            "q": self.q.copy(),
            "rng": self.rng.copy(),
            "pos": self.pos.copy(),
            "free_idx": self.free_idx.copy(),
            "since": self.since.copy(),
            "frozen": self.frozen.copy(),
            "steps_done": np.array(self.steps_done, dtype=np.int64),
            "goals": np.array(self.goals, dtype=np.int64),
        }

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        q = np.asarray(arrays["q"], dtype=np.float64)
        if q.shape != self.q.shape:
            raise ShapeformError(
                f"HQL state has Q tables of shape {q.shape}, expected {self.q.shape}")
        self.q = np.ascontiguousarray(q).copy()
        self.rng = np.asarray(arrays["rng"], dtype=np.uint64).reshape(1).copy()
        self.pos = np.asarray(arrays["pos"], dtype=np.int64).copy()
        self.free_idx = np.asarray(arrays["free_idx"], dtype=np.int64).copy()
        self.since = np.asarray(arrays.get("since", 0), dtype=np.int64).reshape(1).copy()
        frozen = arrays.get("frozen", np.zeros(self.task.n_agents, dtype=np.int64))
        self.frozen = np.asarray(frozen, dtype=np.int64).reshape(self.task.n_agents).copy()
        self.steps_done = int(arrays["steps_done"])
        self.goals = int(arrays["goals"])
        self.grid = self.task.grid0.copy()
        for p in self.pos:
            if p >= 0:
                self.grid[p] = AGENT
