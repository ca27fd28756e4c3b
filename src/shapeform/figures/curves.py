"""Learning curves of run folders.

- ``plot_training_curves``: the paper's Fig. 2, evaluated steps to goal per iteration (or
  against training time) of one or more run folders, log scale, one line per run;
- ``plot_learning_curves``: the same from iteration 0, the untrained group's figure first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from shapeform.errors import ShapeformError
from shapeform.figures import pyplot, save_figure
from shapeform.learn import rundir

X_AXES = {"iteration": ("iteration", "iteration"),
          "seconds": ("wall_seconds", "training time (s)")}
"""``plot_training_curves``'s x axes: the history column and its label."""


def plot_training_curves(runs: Sequence[str | Path], out: str | Path, x: str = "iteration",
                         log_x: bool = False) -> None:
    """Steps to goal (the per-iteration evaluation) against ``x`` (a key of ``X_AXES``:
    the iteration or the training time), one line per run; ``log_x`` for a log x axis
    (long runs, whose learning happens in their first few percent)."""
    histories = [(Path(run), rundir.read_history(run)) for run in runs]  # before a figure
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    try:
        _draw_curves(ax, histories, x)
    except BaseException:
        plt.close(fig)
        raise
    ax.set_yscale("log")
    if log_x:
        ax.set_xscale("log")
    ax.set_xlabel(X_AXES[x][1])
    ax.set_ylabel("steps to goal (mean over random starts)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    save_figure(fig, out)


def _draw_curves(ax, histories: list[tuple[Path, list[dict[str, float]]]], x: str) -> None:
    for run, rows in histories:
        if not rows:
            raise ShapeformError(
                f"{run}: no {rundir.HISTORY} (not a run folder, or no iteration yet)")
        column, _ = X_AXES[x]
        points = [(r.get(column, math.nan), r["eval_steps_mean"]) for r in rows
                  if math.isfinite(r.get("eval_steps_mean", math.nan))]
        label = run.name
        if rundir.is_run(run):
            config = rundir.read_config(run)
            label = f"{config.shape} {config.world} ({run.name})"
        ax.plot([p[0] for p in points], [p[1] for p in points], label=label)


def plot_learning_curves(curves: Sequence[tuple[str, float, list[dict[str, float]]]],
                         out: str | Path,
                         dashed: Sequence[tuple[str, float, list[dict[str, float]]]] = (),
                         readings: Sequence[tuple[str, Sequence[tuple[float, float]]]] = (),
                         title: str = "") -> None:
    """The paper's Fig. 2 from iteration 0: per curve ``(label, untrained mean, history
    rows)``, the untrained group's steps to goal at iteration 0, then each iteration's
    evaluation; log y axis, x linear to 1 and logarithmic beyond (symlog). ``dashed``:
    more curves of the same form, drawn dashed (another learner); ``readings``: ``(label,
    [(iteration, steps)])`` read off the paper's plot, drawn as black crosses joined by a
    dotted line."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for style, group in (("-", curves), ("--", dashed)):
        for label, before, rows in group:
            points = [(0.0, before)] + [(r["iteration"], r["eval_steps_mean"]) for r in rows
                                        if math.isfinite(r.get("eval_steps_mean", math.nan))]
            ax.plot([p[0] for p in points], [p[1] for p in points], style, marker=".",
                    markersize=3, label=label, lw=1.0 if style == "-" else 1.4)
    for label, points in readings:
        ax.plot([p[0] for p in points], [p[1] for p in points], "k:", marker="x",
                markersize=7, lw=1.2, label=label)
    if title:
        ax.set_title(title, fontsize=9)
    ax.set_yscale("log")
    ax.set_xscale("symlog", linthresh=1)       # 0 shown; long runs learn in their first few
    ax.set_xlim(left=0)
    ax.set_xlabel("iteration (0: the untrained group; log scale from 1)")
    ax.set_ylabel("steps to goal (mean over random starts)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="x-small" if dashed or readings else "small")
    save_figure(fig, out)
