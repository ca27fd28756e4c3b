"""The continuous-execution study's figure: success rate and time to goal against the
actuation noise, a line per policy, drawn from ``continuous.PolicyStudy.as_dict()``
values (this module imports no study)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from shapeform.figures import pyplot, save_figure


def noise_curves(path: str | Path, studies: Sequence[dict], title: str) -> None:
    """Two panels against ``sigma``: the share of episodes that formed the shape within
    the cap, and their mean time to goal (log scale, standard errors as bars); each
    policy's grid result is a dashed line of its colour (the grid has no noise axis)."""
    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(10.0, 4.2))
    for k, study in enumerate(studies):
        colour = f"C{k % 10}"
        levels = study["levels"]
        sigmas = [o["sigma"] for o in levels]
        left.plot(sigmas, [100 * o["success"] for o in levels], "o-", color=colour,
                  label=study["label"])
        left.axhline(100 * study["grid"]["success"], color=colour, ls="--", lw=0.8)
        shown = [o for o in levels if o["mean_time"] is not None]
        right.errorbar([o["sigma"] for o in shown], [o["mean_time"] for o in shown],
                       yerr=[o["sem_time"] or 0.0 for o in shown], fmt="o-",
                       color=colour, capsize=3, label=study["label"])
        if study["grid"]["mean_steps"] is not None:
            right.axhline(study["grid"]["mean_steps"], color=colour, ls="--", lw=0.8)
    left.set_xlabel("actuation noise sigma (per unit time)")
    left.set_ylabel("episodes formed within the cap (%)")
    left.set_ylim(-3, 103)
    right.set_xlabel("actuation noise sigma (per unit time)")
    right.set_ylabel("mean time to goal of those (time units)")
    right.set_yscale("log")
    left.legend(fontsize=8, title="dashed: the grid", title_fontsize=8)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path)
