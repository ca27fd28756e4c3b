"""The T schedule: how many steps each of MAGRADASCENT's estimates simulates.

Fixed (``estimate_steps > 0``), or adaptive: enough steps for the goals aimed for at the
current policy's training steps per goal, between a floor and ``t_max``. The goals aimed
for grow from ``goals_start`` by ``goals_growth`` per iteration of the current ascent up
to ``goals_per_estimate``. The floor is ``t_min``, times ``t_scale`` while an ascent is
polished: ``rescale`` doubles it (up to ``polish_t``) after a line search whose first probe
could not tell the sign of ``p`` and halves it (down to 1) when it could by far, so that
near an optimum, where the gradient shrinks against its noise, only the tasks that need
longer estimates pay for them. ``t_scale`` is this part's one checkpoint array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shapeform.learn.config import GpomdpConfig
from shapeform.learn.gsearch import SearchResult


@dataclass
class TSchedule:
    config: GpomdpConfig
    t_scale: float = 1.0
    """while polishing, the factor of t_min under T (1 to polish_t)"""

    def goals(self, n: int) -> float:
        """Goals aimed for per estimate in the ``n``-th iteration (from 0) of an ascent."""
        c = self.config
        if c.goals_start <= 0:
            return c.goals_per_estimate
        n = max(n, 0)
        return min(c.goals_per_estimate, c.goals_start * c.goals_growth ** min(n, 200))

    def floor(self, polishing: bool) -> int:
        """The least adaptive T: t_min, times ``t_scale`` while polishing (at most t_max)."""
        c = self.config
        return int(min(c.t_min * (self.t_scale if polishing else 1.0), c.t_max))

    def t(self, steps_per_goal: float, n: int, polishing: bool) -> int:
        """T for the next line search of the ``n``-th iteration of an ascent whose policy
        needs ``steps_per_goal`` training steps per goal (nan: not known, ``t_max``)."""
        c = self.config
        if c.estimate_steps > 0:
            return int(c.estimate_steps)
        if not math.isfinite(steps_per_goal):
            return int(c.t_max)
        wanted = math.ceil(self.goals(n) * steps_per_goal)
        return int(min(max(wanted, self.floor(polishing)), c.t_max))

    def rescale(self, result: SearchResult, polishing: bool) -> None:
        """While polishing: double ``t_scale`` (up to polish_t) when the search's first
        probe could not tell the sign of ``p`` (``|p|`` under 2 standard errors), halve it
        (down to 1) when it could by far (over 4)."""
        first = result.probes[0] if result.probes else None
        if not polishing or first is None or not first.eps > 0:
            return
        ratio = abs(first.p) / first.eps
        if ratio < 2.0:
            self.t_scale = min(2.0 * self.t_scale, self.config.polish_t)
        elif ratio > 4.0:
            self.t_scale = max(self.t_scale / 2.0, 1.0)

    def arrays(self) -> dict[str, np.ndarray]:
        return {"t_scale": np.array(self.t_scale)}

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        """From a checkpoint (one without ``t_scale``, from before polishing, has 1)."""
        self.t_scale = float(arrays["t_scale"]) if "t_scale" in arrays else 1.0
