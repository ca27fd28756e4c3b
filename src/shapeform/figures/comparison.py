"""The studies' plots, drawn from their results (each study renders through these):

- ``fig5_boxes``: Fig. 5, the consistency study's box per group;
- ``fig7_worlds``: Fig. 7, the obstacle study's group means per world;
- ``robust_groups``: the robust study's group means per world;
- ``ablation_steps``: the ablation's final steps to goal per step;
- ``requirement_levels``: the requirements study's steps against a perturbation's level;
- ``planner_values``: section V-C, the planners' values against the horizon.

The studies' own words (worlds, steps, planners) come in as arguments: this module
imports no study.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from shapeform.figures import METHOD_COLOURS, METHOD_LABELS, pyplot, save_figure

KINDS = ("gpomdp", "hql", "random")
"""The kinds of group a comparison draws: the two learners and the untrained group."""


class GroupEpisodes(Protocol):
    """One group's evaluation as Fig. 5 draws it (``studies.groups.Episodes``)."""

    @property
    def steps(self) -> np.ndarray: ...

    @property
    def censored(self) -> np.ndarray: ...


def fig5_boxes(path: str | Path, groups: Mapping[tuple[str, int], GroupEpisodes],
               summary: dict) -> None:
    """Fig. 5: one box of steps to goal per group (``groups``: ``(method, index)`` ->
    its episodes), log scale, censored episodes as red crosses at the cap; ``summary``
    (the consistency study's) gives the title's shape, world, starts, cap and level."""
    plt = pyplot()
    from matplotlib.patches import Patch

    keys = list(groups)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.0 + 0.8 * len(keys)), 4.5))
    data = [np.maximum(groups[k].steps, 1) for k in keys]
    box = ax.boxplot(data, whis=1.5, patch_artist=True, widths=0.6,
                     flierprops={"marker": "o", "markersize": 3, "alpha": 0.6})
    for patch, (method, _) in zip(box["boxes"], keys):
        patch.set_facecolor(METHOD_COLOURS[method])
        patch.set_alpha(0.5)
    capped = False
    for x, k in enumerate(keys, start=1):
        ep = groups[k]
        if ep.censored.any():
            capped = True
            ax.plot([x] * int(ep.censored.sum()), ep.steps[ep.censored], "x", color="red",
                    markersize=8)
    ax.set_yscale("log")
    ax.set_xticks(range(1, len(keys) + 1))
    ax.set_xticklabels([f"{'GA' if m == 'gpomdp' else 'HQL'} {g}" for m, g in keys])
    ax.set_ylabel("steps to goal (log scale; 0 drawn at 1)")
    ax.legend(handles=[Patch(facecolor=METHOD_COLOURS[m], alpha=0.5, label=METHOD_LABELS[m])
                       for m in dict.fromkeys(m for m, _ in keys)], fontsize=8,
              loc="upper right")
    level = f"{summary['label']}: " if summary.get("label") else ""
    title = (f"{level}{summary['shape']} in {summary['world']}, {summary['episodes']} random "
             f"starts per group")
    if capped:
        title += f"\n(red x: censored at the cap, {summary['max_steps']:,} steps)"
    ax.set_title(title, fontsize=9)
    ax.grid(axis="y", which="both", alpha=0.3)
    save_figure(fig, path)


def fig7_worlds(path: str | Path, summary: dict, worlds: Sequence[str],
                world_labels: Mapping[str, str],
                paper_ranges: Mapping[str, Sequence[tuple[float, float]]]) -> None:
    """Fig. 7: each group's mean steps to goal per world (``summary["per_group"]``, the
    obstacle study's), log scale, a group with censored episodes as a hollow triangle (its
    mean a lower bound); ``paper_ranges[world]``: the paper's (low, high) for gradient
    ascent, HQL and the untrained group, drawn as shaded bars."""
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(12.5, 4.8))
    offsets = {"gpomdp": -0.25, "hql": 0.0, "random": 0.25}
    markers = {"gpomdp": "o", "hql": "s", "random": "D"}
    for x, world in enumerate(worlds):
        for k, kind in enumerate(KINDS):
            lo, hi = paper_ranges[world][k]
            ax.fill_between([x + offsets[kind] - 0.1, x + offsets[kind] + 0.1],
                            lo / 1.15 if lo == hi else lo, hi * 1.15 if lo == hi else hi,
                            color=METHOD_COLOURS[kind], alpha=0.15, linewidth=0)
    stacked: dict[tuple[str, str], int] = {}
    for r in summary["per_group"]:
        x = worlds.index(r["world"]) + offsets[r["method"]] + 0.04 * (r["group"] - 1)
        colour = METHOD_COLOURS[r["method"]]
        if r["censored"]:
            ax.plot(x, r["mean"], "^", markersize=9, markerfacecolor="none",
                    markeredgecolor=colour, markeredgewidth=1.5)
            k = stacked.get((r["world"], r["method"]), 0)   # one label a line: no overlap
            stacked[(r["world"], r["method"])] = k + 1
            ax.annotate(f"g{r['group']}: {r['censored']} cens.", (x, r["mean"]),
                        textcoords="offset points", xytext=(6, -10 - 8 * k), fontsize=6,
                        color=colour)
        else:
            ax.plot(x, r["mean"], markers[r["method"]], color=colour, markersize=6,
                    alpha=0.85)
    ax.set_yscale("log")
    ax.set_xticks(range(len(worlds)))
    ax.set_xticklabels([world_labels[w] for w in worlds])
    ax.set_ylabel("mean steps to goal per group (log scale)")
    level = f"{summary['label']}: " if summary.get("label") else ""
    ax.set_title(f"{level}{summary['shape']}, {summary['groups']} trained groups per method "
                 f"and an untrained group, {summary['episodes']} random starts each",
                 fontsize=9)
    handles = [Line2D([], [], marker=markers[k], color=METHOD_COLOURS[k], linestyle="",
                      label=METHOD_LABELS[k]) for k in KINDS]
    handles.append(Line2D([], [], marker="^", color="k", markerfacecolor="none",
                          linestyle="", label=f"censored at {summary['max_steps']:,} "
                                              "(mean is a lower bound)"))
    handles.append(Patch(color="k", alpha=0.15, label="the paper's Fig. 7 (read off its "
                                                       "plot)"))
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0)
    ax.grid(axis="y", which="both", alpha=0.3)
    save_figure(fig, path)


def robust_groups(path: str | Path, summary: dict, columns: Sequence[str]) -> None:
    """The robust study's groups: each group's mean per column (``summary["table"]``, the
    robust study's; ``columns``: its world columns), log scale, groups trained over the
    world distribution filled, those trained in the empty world hollow."""
    plt = pyplot()
    from matplotlib.lines import Line2D

    cols = [c for c in columns if c != "worst corner variant"]
    fig, ax = plt.subplots(figsize=(10, 4.8))
    slots = {("gpomdp", "robust"): -0.3, ("gpomdp", "empty"): -0.15, ("hql", "robust"): 0.0,
             ("hql", "empty"): 0.15, ("random", "none"): 0.3}
    markers = {"gpomdp": "o", "hql": "s", "random": "D"}
    for t in summary["table"]:
        colour = METHOD_COLOURS[t["method"]]
        face = colour if t["training"] != "empty" else "none"
        for x, c in enumerate(cols):
            xx = x + slots[(t["method"], t["training"])] + 0.03 * (t["group"] - 1)
            ax.plot(xx, t[c], markers[t["method"]], markerfacecolor=face,
                    markeredgecolor=colour, markersize=6)
    ax.set_yscale("log")
    ax.set_xticks(range(len(cols)))
    ax.set_xticklabels([c.replace("-", " ") for c in cols], fontsize=8)
    ax.set_ylabel("mean steps to goal per group (log scale)")
    ax.set_title(f"{summary['shape']}: groups trained over a world distribution (filled) or "
                 f"in the empty 7x7 world (hollow); {summary['episodes']} starts per world",
                 fontsize=9)
    handles = [Line2D([], [], marker=markers[m], color=METHOD_COLOURS[m], linestyle="",
                      label=METHOD_LABELS[m]) for m in ("gpomdp", "hql", "random")]
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    ax.grid(axis="y", which="both", alpha=0.3)
    save_figure(fig, path)


def ablation_steps(path: str | Path, runs: Sequence, step_labels: Sequence[str]) -> None:
    """The ablation: final steps to goal per step (``runs``: each with ``step``, ``shape``
    and ``after``; ``step_labels``: the steps' words), one line per shape, a dot per
    seed, log scale."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(9, 4.2))
    for k, shape in enumerate(dict.fromkeys(r.shape for r in runs)):
        mine = [r for r in runs if r.shape == shape]
        steps = sorted({r.step for r in mine})
        means = [np.mean([r.after for r in mine if r.step == s]) for s in steps]
        line, = ax.plot(steps, means, "-", label=f"{shape} (mean over seeds)")
        ax.plot([r.step + 0.06 * (k - 0.5) for r in mine], [r.after for r in mine], ".",
                color=line.get_color(), alpha=0.6)
    ax.set_yscale("log")
    ax.set_xticks(range(len(step_labels)))
    ax.set_xticklabels(list(step_labels), rotation=25, ha="right", fontsize=7)
    ax.set_ylabel("steps to goal after training (log)")
    ax.set_title("From the paper's Algorithm 1 to our defaults, at equal wall-clock time",
                 fontsize=9)
    ax.grid(axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path)


def planner_values(path: str | Path, rows: Sequence, shape: str, worlds: Sequence[str],
                   names: Mapping[str, str], labels: Mapping[str, str]) -> None:
    """Section V-C: value against horizon, one panel per world (``rows``: each with
    ``world``, ``horizon``, ``method``, ``value`` and ``status``; ``names``: a planner's
    words, ``labels``: the learned policy's per world); hollow markers: did not finish."""
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator

    fig, axes = plt.subplots(1, len(worlds), figsize=(11, 4.2))
    for ax, world in zip(np.atleast_1d(axes), worlds):
        methods = sorted({r.method for r in rows if r.world == world},
                         key=lambda m: (m == "policy", m))
        for method in methods:
            pts = [r for r in rows if r.world == world and r.method == method
                   and math.isfinite(r.value)]
            if not pts:
                continue
            hs = [r.horizon for r in pts]
            vs = [r.value for r in pts]
            name = labels.get(world, "policy") if method == "policy" else \
                names.get(method, method)
            line, = ax.plot(hs, vs, "-", label=name)
            done = [r.status in ("finished", "exact") for r in pts]
            ax.scatter([h for h, d in zip(hs, done) if d], [v for v, d in zip(vs, done) if d],
                       color=line.get_color(), zorder=3)
            ax.scatter([h for h, d in zip(hs, done) if not d],
                       [v for v, d in zip(vs, done) if not d],
                       facecolors="none", edgecolors=line.get_color(), zorder=3)
        ax.set_title(f"{shape} in {world}")
        ax.set_xlabel("horizon h")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel("value (expected rewarded steps)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Model-based planners vs a memoryless policy (hollow: did not finish)")
    save_figure(fig, path, dpi=110)


def requirement_levels(path: str | Path, rows: Sequence[Mapping], title: str,
                       hold: int) -> None:
    """The requirements study, one perturbation: each group's mean steps to goal against
    the level (``rows``: the study's rows of that perturbation, each with ``group``,
    ``kind``, ``level``, ``mean``, ``censored`` and ``share_held``), log y, the untrained
    groups dashed, a censored mean (a lower bound) hollow; beside it, each trained group's
    share of first formations that held for ``hold`` steps."""
    plt = pyplot()

    levels = sorted({r["level"] for r in rows})
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 4.8), width_ratios=(3, 2))
    groups = list(dict.fromkeys(r["group"] for r in rows))
    colours = plt.get_cmap("tab20")
    dashes = iter(("--", ":", "-.") * len(groups))
    for k, group in enumerate(groups):
        mine = sorted((r for r in rows if r["group"] == group), key=lambda r: r["level"])
        untrained = mine[0]["kind"] == "random"
        colour = "0.45" if untrained else colours(k % 20)
        xs = [levels.index(r["level"]) for r in mine]
        ax.plot(xs, [r["mean"] for r in mine], next(dashes) if untrained else "-", color=colour,
                label=group, linewidth=1.2)
        for x, r in zip(xs, mine):
            ax.plot(x, r["mean"], "o", color=colour, markersize=4,
                    markerfacecolor="none" if r["censored"] else colour)
        if not untrained:
            bx.plot(xs, [r["share_held"] for r in mine], "-o", color=colour, markersize=3,
                    label=group, linewidth=1.0)
    for a in (ax, bx):
        a.set_xticks(range(len(levels)))
        a.set_xticklabels([f"{100 * x:g} %" for x in levels])
        a.set_xlabel("level")
        a.grid(which="both", alpha=0.3)
    ax.set_yscale("log")
    ax.set_ylabel("mean steps to goal (log; hollow: censored, a lower bound)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=6, loc="center right", ncol=2)
    bx.set_ylim(-0.03, 1.03)
    bx.set_ylabel(f"share of first formations held {hold} steps")
    bx.set_title("formations that hold", fontsize=9)
    save_figure(fig, path)
