"""The restart controller: when MAGRADASCENT's ascent starts over, or is polished.

An ascent whose training steps per goal has not improved by ``restart_tol`` in
``restart_patience`` iterations has *stalled*. Then, with ``polish_range`` set and at least
``polish_after`` restarts behind it, the ascent that stalled lowest so far (this one, or
one kept in ``saved`` while the first ascents explored) is *polished*: it goes on with the
lower floor ``polish_range`` under every parameter until it stalls again. With
``polish_again``, a later ascent is polished too when it stalls within ``restart_tol`` of
the lowest stall of an unpolished ascent (``best_rough``), so a run polishes each new
contender, not only the first. Any other stall restarts from the initial tables (with
``restart_range``, from the first ascent's point at that range instead: the learner keeps
it, and ``offset`` says where in its range schedule such an ascent begins). The
controller keeps the current ascent's progress (``epoch_*``), the count of restarts,
whether the ascent is polished, the lowest stall and the saved ascent; its checkpoint
arrays are ``epoch``, ``epoch_best``, ``polishing``, ``saved_<key>``
(``conjpomdp.SEARCH_KEYS``) and, with ``polish_again``, ``best_rough``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shapeform.learn.config import GpomdpConfig
from shapeform.learn.conjpomdp import SEARCH_KEYS, AscentState


@dataclass
class RestartController:
    config: GpomdpConfig
    epoch_start: int = 0
    """the iteration before the current ascent's first (0 for the run's first ascent)"""
    epoch_best: float = math.inf
    """the best training steps per goal of this ascent ..."""
    epoch_best_iteration: int = 0
    """... and the iteration that set it"""
    restarts: int = 0
    polishing: bool = False
    best_stall: float = math.inf
    """the lowest training steps per goal at which an ascent (polished or not) stalled"""
    best_rough: float = math.inf
    """the lowest at which an unpolished ascent stalled (``polish_again``'s bar)"""
    polish_start: int = 0
    """the iteration before the polished ascent's first polished one"""
    offset: int = 0
    """the index in its ascent of the current ascent's first iteration: 0, or after the
    snapshot's for an ascent restarted from it (restart_range)"""
    saved: AscentState | None = None
    """the ascent that stalled at ``best_stall`` while polishing had to wait
    (polish_after), to be polished later; None once polished"""

    def into_ascent(self, iteration: int) -> int:
        """Which iteration of the current ascent ``iteration`` is (0: its first)."""
        return iteration - self.epoch_start - 1 + self.offset

    def due(self, iteration: int, started: bool) -> bool:
        """Whether the ascent has stalled before ``iteration + 1`` (restart_patience)."""
        patience = self.config.restart_patience
        return bool(patience and started
                    and iteration - self.epoch_best_iteration >= patience)

    def progress(self, iteration: int, steps_per_goal: float) -> None:
        """The ascent's training steps per goal after ``iteration``: a new best of this
        ascent if it improves on the last by more than restart_tol."""
        if steps_per_goal < self.epoch_best * (1.0 - self.config.restart_tol):
            self.epoch_best, self.epoch_best_iteration = steps_per_goal, iteration

    def stalled(self, iteration: int, ascent: AscentState,
                fresh: Callable[[], AscentState], events: list[str]) -> AscentState:
        """The ascent to go on with after ``ascent`` stalled at ``iteration``: polished
        (itself, or the saved one) if it is within restart_tol of the best any ascent
        stalled at, not yet polished, and at least polish_after ascents were restarted
        before it; else ``fresh()``, a restart."""
        c = self.config
        best = self.best_stall
        self.best_stall = min(best, self.epoch_best)    # a polished stall sets the bar too
        if c.polish_again and not self.polishing:   # ... unless unpolished ones set it
            best, self.best_rough = self.best_rough, min(self.best_rough, self.epoch_best)
        if self.polishing or not c.polish_range:
            return self.restart(iteration, ascent, fresh, events)
        if self.restarts < c.polish_after:      # still exploring: keep the best, restart
            if self.epoch_best <= best:
                self.saved = AscentState.from_arrays(ascent.arrays())
            return self.restart(iteration, ascent, fresh, events)
        if self.epoch_best > best * (1.0 + c.restart_tol):
            if self.saved is None:
                return self.restart(iteration, ascent, fresh, events)
            events.append(f"iteration {iteration}: back to the best stalled ascent (steps "
                          f"per goal {self.saved.steps_per_goal:.4g})")
            ascent = self.saved
        self.saved = None
        events.append(f"iteration {iteration}: polish with theta_range {c.polish_range:g} "
                      f"(steps per goal {ascent.steps_per_goal:.4g}, best "
                      f"{self.best_stall:.4g})")
        self.polishing = True
        self.polish_start = iteration
        self.epoch_best = math.inf  # the polished ascent's own progress from here
        self.epoch_best_iteration = iteration
        return ascent

    def restart(self, iteration: int, ascent: AscentState,
                 fresh: Callable[[], AscentState], events: list[str]) -> AscentState:
        """Back to the initial tables: the run keeps the best policy it has seen; the new
        ascent's estimates draw fresh streams (their keys carry the iteration)."""
        events.append(f"iteration {iteration}: restart (steps per goal "
                      f"{ascent.steps_per_goal:.4g}, best {self.epoch_best:.4g} at iteration "
                      f"{self.epoch_best_iteration})")
        self.new_ascent(iteration)
        self.restarts += 1
        self.polishing = False
        return fresh()

    def new_ascent(self, iteration: int) -> None:
        """An ascent begins after ``iteration`` (a restart's, or a finalist's): its
        progress from here, its estimates' streams keyed from ``iteration``."""
        self.epoch_start = iteration
        self.epoch_best = math.inf
        self.epoch_best_iteration = iteration

    def arrays(self) -> dict[str, np.ndarray]:
        saved = self.saved.arrays() if self.saved is not None else {}
        return {"epoch": np.array([self.epoch_start, self.epoch_best_iteration,
                                   self.restarts, self.polish_start, self.offset],
                                  dtype=np.int64),
                "epoch_best": np.array([self.epoch_best, self.best_stall]),
                **({"best_rough": np.array(self.best_rough)} if self.config.polish_again
                   else {}),
                "polishing": np.array(self.polishing),
                **{f"saved_{k}": v for k, v in saved.items()}}

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        """From a checkpoint (version 0.1's has no restarts: the defaults stay)."""
        if "epoch" in arrays:
            epoch = [int(v) for v in arrays["epoch"]]
            self.epoch_start, self.epoch_best_iteration, self.restarts = epoch[:3]
            # a checkpoint from before the polished floor widened has no polish_start
            self.polish_start = epoch[3] if len(epoch) > 3 else self.epoch_best_iteration
            self.offset = epoch[4] if len(epoch) > 4 else 0
            self.epoch_best, self.best_stall = (float(v) for v in arrays["epoch_best"])
            # polish_again's bar (a checkpoint made without it has none: none yet)
            self.best_rough = float(arrays["best_rough"]) if "best_rough" in arrays else math.inf
            self.polishing = bool(arrays["polishing"])
        self.saved = (AscentState.from_arrays(arrays, prefix="saved_")
                      if all(f"saved_{k}" in arrays for k in SEARCH_KEYS) else None)
