"""The reproduction's figures, drawn from its trained groups into ``DIR/figures``.

``draw_table_figures`` (from the Table I runs): Fig. 1 (ring8 in 5x5 and some agents'
views), Fig. 2 (learning curves of every row's first seed from iteration 0), Fig. 3 (where
the line2, square4 and plus5 groups form), Fig. 4 (a filmstrip of one square4 episode)
and ``episode.gif`` (the same episode, animated). ``draw_comparison_figures`` (from the
groups of Figs. 5-7): the two levels' Fig. 5 and Fig. 7, and Fig. 6 (the obstacle worlds
with the formations the plateau level's first groups ended in most often).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from shapeform.corner import CORNERS, classify
from shapeform.episode import record_episode
from shapeform.evaluate import DEFAULT_MAX_STEPS
from shapeform.figures import episodes as figures
from shapeform.figures.curves import plot_learning_curves
from shapeform.learn import rundir
from shapeform.policy import load_policy, policy_task
from shapeform.studies.obstacles import WORLD_LABELS, WORLDS, world_spec
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

FIG3_SHAPES = ("line2", "square4", "plus5")
"""Fig. 3's groups of 2, 4 and 5 agents."""
FIGURE_SEED = 0
EPISODE_MAX_STEPS = 200
FILMSTRIP_FRAMES = 24


def _first(rows: list[dict[str, Any]], shape: str) -> dict[str, Any] | None:
    """The Table I (beta 0.9) run of ``shape`` with the lowest seed."""
    mine = [r for r in rows if r["shape"] == shape and r["beta"] == "0.9"]
    return min(mine, key=lambda r: r["seed"]) if mine else None


def corner_share(world, counts) -> float:
    """The share of formations in a corner of ``world``."""
    total = sum(counts.values())
    inside = sum(k for cells, k in counts.items() if classify(sorted(cells), world) in CORNERS)
    return inside / total if total else float("nan")


PAPER_FIG2 = {"line4": ((0.0, 1e4), (30.0, 25.0)), "ring8": ((0.0, 1e5), (20.0, 5e3))}
"""Fig. 2's ends as read off the paper's plot (../shared/paper/README.md): (iteration,
steps to goal); the paper's curves fall steadily between them."""


def draw_table_figures(out: Path, rows: list[dict[str, Any]], episodes: int,
                       max_steps: int | None,
                       paper_runs: list[dict[str, Any]] = ()) -> dict[str, Any]:
    """Figs. 1-4 and the animation; returns what the claims need (Fig. 3's corners).
    Fig. 2 also draws ``paper_runs`` (``reproduce.run_fig2_paper``: the paper preset's
    curves, dashed) and the paper's own curves as read off its plot."""
    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    cap = max_steps or DEFAULT_MAX_STEPS
    figures.fig1_formation(folder / "fig1.png", load_world("5x5"), load_shape("ring8"))
    curves = []
    for shape in dict.fromkeys(r["shape"] for r in rows):
        r = _first(rows, shape)
        if r is not None:
            curves.append((f"{shape} {r['world']} (seed {r['seed']})", r["before_mean"],
                           rundir.read_history(r["folder"])))
    dashed = [(f"{r['shape']} {r['world']} paper preset (seed {r['seed']})", r["before_mean"],
               rundir.read_history(r["folder"])) for r in paper_runs]
    readings = [(f"{shape}: the paper's Fig. 2 (ends read off its plot)", points)
                for shape, points in PAPER_FIG2.items()]
    plot_learning_curves(curves, folder / "fig2.png", dashed, readings,
                         "Fig. 2: our defaults (Table I runs, solid), the paper preset "
                         "(dashed) and the paper's curves (read off its plot)")
    panels, fig3 = [], {}
    for shape in FIG3_SHAPES:
        r = _first(rows, shape)
        if r is None:
            continue
        policy = load_policy(out / r["policy"])
        task = policy_task(policy, source=r["policy"])
        counts, censored = figures.formation_counts(task, policy, episodes, FIGURE_SEED, cap)
        share = corner_share(task.world, counts)
        fig3[shape] = {"in_corner": share, "formed": sum(counts.values()),
                       "censored": censored, "episodes": episodes}
        panels.append((f"{shape} ({task.n_agents} agents), {100 * share:.0f} % in a corner",
                       task.world, counts))
    figures.fig3_heatmaps(folder / "fig3.png", panels)
    episode = draw_episode(out, rows, folder)
    return {"fig3": fig3, "episode": episode}


def draw_episode(out: Path, rows: list[dict[str, Any]], folder: Path) -> dict[str, Any]:
    """Fig. 4 and ``episode.gif``: one episode of the first square4 group."""
    r = _first(rows, "square4")
    if r is None:
        return {}
    policy = load_policy(out / r["policy"])
    task = policy_task(policy, source=r["policy"])
    episode = record_episode(task, policy, FIGURE_SEED, EPISODE_MAX_STEPS)
    figures.fig4_filmstrip(folder / "fig4.png", task, episode, FILMSTRIP_FRAMES)
    figures.animate_episode(folder / "episode.gif", task, episode)
    return {"policy": r["policy"], "seed": FIGURE_SEED, "steps": episode.steps,
            "reached": episode.reached}


def draw_comparison_figures(out: Path, levels: dict[str, Any], episodes: int,
                            max_steps: int) -> dict[str, Any]:
    """Figs. 5 and 7 of each level (copied from the studies: ``fig5.png`` is the paper's
    level, ``fig5-plateau.png`` the other) and Fig. 6."""
    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    names = {}
    for level in levels:
        suffix = "" if level == "paper" else f"-{level}"
        for study, fig in (("consistency", "fig5"), ("obstacles", "fig7")):
            source = out / "studies" / level / study / f"{fig}.png"
            shutil.copyfile(source, folder / f"{fig}{suffix}.png")
            names[f"{fig}{suffix}"] = f"figures/{fig}{suffix}.png"
    level = "plateau" if "plateau" in levels else next(iter(levels))
    info = levels[level]["obstacles"]["groups_info"]
    rows, fig6 = [], []
    for method, label in (("gpomdp", "gradient ascent"), ("hql", "HQL")):
        group = next((g for g in info if g["method"] == method and g["group"] == 0), None)
        if group is None:
            continue
        policy = load_policy(Path(group["source"]) / rundir.POLICY)
        panels = []
        for world in WORLDS[1:]:
            spec = world_spec(world, group["corner"])
            task = make_task(load_world(spec), load_shape("square4"))
            counts, unfinished = figures.formation_counts(task, policy, episodes,
                                                          FIGURE_SEED, max_steps)
            panels.append((f"{WORLD_LABELS[world]}: {unfinished} of {episodes} unfinished",
                           task.world, counts))
            fig6.append({"method": method, "group": 0, "level": level, "world": world,
                         "corner": group["corner"], "episodes": episodes,
                         "unfinished": int(unfinished)})
        rows.append((f"{label} group 0, level {level} (corner {group['corner']})", panels))
    figures.fig6_worlds(folder / "fig6.png", rows)
    names["fig6"] = "figures/fig6.png"
    names["fig6_groups"] = fig6
    return names
