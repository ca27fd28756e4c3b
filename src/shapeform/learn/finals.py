"""The finals (``finalists > 0``, off by default): how a run of MAGRADASCENT ends.

Without them a run restarts stalled ascents until its budget ends and returns the iterate
with the lowest training estimate, which on line2 is chosen by luck among thousands of
noisy estimates and is an ascent's point at its own floor. With ``finalists = F``:

1. *Exploring*: ascents restart as ``learn.restarts`` says (no polish); each stalled
   ascent's tables are offered to a pool that keeps the ``F`` lowest stalls (the ascent's
   best training steps per goal).
2. *Trials*: once ``polish_after`` ascents have stalled, each finalist, lowest stall
   first, is polished: a fresh ascent from its tables at the floor ``polish_range``, every
   estimate ``final_steps`` long, for ``final_trial`` iterations. Its score is one estimate
   of ``SCORE_FACTOR * final_steps`` steps at the trial's last point, every finalist's
   drawn from the same stream (common random numbers), so that the comparison of two
   finalists is sharper than either estimate.
3. *Held*: the finalist with the lowest score goes on from its trial's last state, never
   restarted, each estimate ``final_growth`` times longer than the last (up to ``t_max``),
   until the budget ends. ``eval.select_by final`` returns its latest iterate.

Model-free: every choice is made on the learner's own estimates. ``stage`` is 0, 1 or 2
(the history's ``finals`` column). The checkpoint arrays are ``finals_state`` (stage,
finalist, iterations of the trial or the hold, pool size), ``finals_stalls``,
``finals_scores``, ``finals_pool`` (the pool's tables) and, once a trial is scored, the
best trial's last search state under ``finals_best_`` (``conjpomdp.SEARCH_KEYS``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from shapeform.learn.config import GpomdpConfig
from shapeform.learn.conjpomdp import SEARCH_KEYS, AscentState, EstimateFn

SCORE_FACTOR = 10
"""A trial's score estimate is this many times ``final_steps`` long."""
SCORE_KEY = (0, 0, 1 << 30)
"""The stream of every trial's score estimate (no other estimate of a run draws it: a
learner's keys are ``(iteration, search, estimate)`` with small ``estimate``)."""
EXPLORING, TRIALS, HELD = 0, 1, 2


@dataclasses.dataclass
class Finals:
    config: GpomdpConfig
    stage: int = EXPLORING
    index: int = 0
    """the finalist on trial (stage 1)"""
    done: int = 0
    """iterations of the current trial (stage 1) or of the hold (stage 2)"""
    stalls: list[float] = dataclasses.field(default_factory=list)
    """the pool's stalls, lowest first ..."""
    pool: list[np.ndarray] = dataclasses.field(default_factory=list)
    """... and their tables"""
    scores: list[float] = dataclasses.field(default_factory=list)
    """the scored trials' scores, in trial order"""
    best: AscentState | None = None
    """the last search state of the lowest-scored trial so far"""

    @property
    def on(self) -> bool:
        return self.config.finalists > 0

    def offer(self, steps_per_goal: float, theta: np.ndarray) -> None:
        """A stalled ascent's best training steps per goal and tables: kept if among the
        ``finalists`` lowest (ties: the earlier stays ahead)."""
        if not math.isfinite(steps_per_goal):
            return
        at = sum(1 for s in self.stalls if s <= steps_per_goal)
        if at >= self.config.finalists:
            return
        self.stalls.insert(at, float(steps_per_goal))
        self.pool.insert(at, theta.copy())
        del self.stalls[self.config.finalists:], self.pool[self.config.finalists:]

    def begin(self) -> AscentState:
        """The first trial's ascent (the exploring ends)."""
        self.stage, self.index, self.done = TRIALS, 0, 0
        return self._fresh(0)

    def _fresh(self, i: int) -> AscentState:
        return AscentState.fresh(self.pool[i].copy(), self.config.step0)

    def steps(self) -> int:
        """T of every estimate in the current trial, or of the held ascent's next
        iteration."""
        c = self.config
        if self.stage == HELD:
            return int(min(c.t_max, c.final_steps * c.final_growth ** self.done))
        return int(c.final_steps)

    def after(self) -> None:
        """One finals iteration is done."""
        self.done += 1

    def due(self) -> bool:
        """Whether the current trial is over (before the next iteration)."""
        return self.stage == TRIALS and self.done >= self.config.final_trial

    def switch(self, ascent: AscentState, estimate: EstimateFn, events: list[str],
               iteration: int) -> AscentState:
        """After a trial of ``ascent`` (``due``): its score, then the next finalist's
        fresh ascent, or after the last trial the winner's (the lowest score), held."""
        est = estimate(ascent.theta, SCORE_FACTOR * int(self.config.final_steps), SCORE_KEY,
                       None)
        score = est.steps_per_goal if est.goals else math.inf
        events.append(f"iteration {iteration}: finalist {self.index + 1} of "
                      f"{len(self.pool)} (stall {self.stalls[self.index]:.4g}) scores "
                      f"{score:.6g}")
        if not self.scores or score < min(self.scores):
            self.best = AscentState.from_arrays(ascent.arrays())
        self.scores.append(score)
        self.index += 1
        self.done = 0
        if self.index < len(self.pool):
            return self._fresh(self.index)
        events.append(f"iteration {iteration}: finalist {int(np.argmin(self.scores)) + 1} "
                      "held to the end")
        self.stage = HELD
        assert self.best is not None
        return AscentState.from_arrays(self.best.arrays())

    def arrays(self) -> dict[str, np.ndarray]:
        if not self.on:
            return {}
        shape = self.pool[0].shape if self.pool else (0,)
        out = {"finals_state": np.array([self.stage, self.index, self.done, len(self.pool)],
                                        dtype=np.int64),
               "finals_stalls": np.array(self.stalls, dtype=np.float64),
               "finals_scores": np.array(self.scores, dtype=np.float64),
               "finals_pool": (np.stack(self.pool) if self.pool
                               else np.zeros((0, *shape)))}
        if self.best is not None:
            out.update({f"finals_best_{k}": v for k, v in self.best.arrays().items()})
        return out

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        """From a checkpoint (one without ``finals_state``: exploring, nothing pooled)."""
        if "finals_state" not in arrays:
            return
        self.stage, self.index, self.done, size = (int(v) for v in arrays["finals_state"])
        self.stalls = [float(v) for v in arrays["finals_stalls"]]
        self.scores = [float(v) for v in arrays["finals_scores"]]
        self.pool = [np.asarray(t, dtype=np.float64).copy()
                     for t in arrays["finals_pool"][:size]]
        self.best = (AscentState.from_arrays(arrays, prefix="finals_best_")
                     if all(f"finals_best_{k}" in arrays for k in SEARCH_KEYS) else None)

