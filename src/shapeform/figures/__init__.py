"""Every figure and the episode animation, drawn with matplotlib's Agg backend (no display
needed), in one package:

- ``figures.curves``: learning curves of run folders (the paper's Fig. 2; ``shapeform
  plot``);
- ``figures.episodes``: drawn configurations and episodes: Fig. 1 (a formed shape and
  some agents' views), Fig. 3 (where formations end), Fig. 4 (a filmstrip), Fig. 6 (the
  obstacle worlds) and the animation of ``shapeform show --out``;
- ``figures.comparison``: the studies' plots (Fig. 5's boxes, Fig. 7's group means per
  world, the robust groups, the ablation, the model-based planners), drawn from their
  results.

``pyplot`` is the one place matplotlib's backend is chosen; ``save_figure`` the one
place a figure is written (atomically) and closed. The package reads results and draws
them: it imports no study (``shapeform.studies`` imports it).
"""

from __future__ import annotations

from pathlib import Path

from shapeform.atomic import write_atomic

METHOD_LABELS = {"gpomdp": "gradient ascent", "hql": "HQL", "random": "untrained"}
"""The words for a group's learner in a figure or a table."""
METHOD_COLOURS = {"gpomdp": "tab:blue", "hql": "tab:orange", "random": "tab:gray"}


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (imported on first use: a command that
    draws nothing does not pay for matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int = 120) -> None:
    """Lay out ``fig``, write it atomically to ``path`` (format from the suffix, default
    PNG) and close it."""
    plt = pyplot()
    fig.tight_layout()
    path = Path(path)
    suffix = path.suffix.lstrip(".") or "png"
    try:
        write_atomic(path, lambda handle: fig.savefig(handle, format=suffix, dpi=dpi))
    finally:
        plt.close(fig)
