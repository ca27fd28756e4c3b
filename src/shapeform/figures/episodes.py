"""The drawn figures of configurations and episodes (matplotlib, through ``figures.pyplot``).

- ``fig1_formation``: Fig. 1, a formed shape in its grid with the 8-cell views of some
  agents beside it;
- ``fig3_heatmaps``: Fig. 3, where trained groups form their shape: per cell, the share of
  episodes whose final formation covers it, one panel per group;
- ``fig4_filmstrip``: Fig. 4, the frames of one episode, each agent's chosen action drawn
  as an arrow (a dot for wait);
- ``fig6_worlds``: Fig. 6, obstacle worlds with the formations groups most often ended in;
- ``animate_episode``: one episode as an animated GIF (Pillow) or MP4 (ffmpeg), with the
  chosen actions; ``shapeform show --out``.

An episode's actions are the ones its kernel drew and recorded (``Episode.actions``).
"""

from __future__ import annotations

import shutil
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from shapeform.atomic import write_atomic
from shapeform.corner import CORNER_MAX_STEPS, formation_episodes
from shapeform.env.render import (
    BLOCKED_COLOUR,
    FORMED_COLOUR,
    FREE_COLOUR,
    agent_colour,
    draw_image,
)
from shapeform.episode import Episode
from shapeform.errors import ShapeformError
from shapeform.figures import pyplot, save_figure
from shapeform.policy import Policy
from shapeform.reference import decode, observe
from shapeform.task import ACTION_NAMES, MOVES, NEIGHBOURS, Task
from shapeform.world import Shape, World, placements

WAIT_ACTION = ACTION_NAMES.index("wait")
ANIMATION_SUFFIXES = (".gif", ".mp4")
Cell = tuple[int, int]


# --- drawing one configuration ----------------------------------------------------------

def draw_config(ax, world: World, cells: Sequence[Cell], formed: bool = False,
                actions: Sequence[int] | None = None, title: str = "",
                labels: bool = False) -> None:
    """The world with agents at ``cells`` on ``ax``; ``actions`` as arrows (dot: wait);
    ``labels`` writes each agent's number in its cell."""
    cell = 16
    ax.imshow(draw_image(world, cells, formed, cell=cell), interpolation="nearest")
    if labels:
        for i, (r, c) in enumerate(cells):
            ax.text((c + 0.5) * cell - 0.5, (r + 0.5) * cell - 0.5, str(i), ha="center",
                    va="center", fontsize=8)
    if actions is not None:
        for (r, c), a in zip(cells, actions):
            x, y = (c + 0.5) * cell - 0.5, (r + 0.5) * cell - 0.5
            if a == WAIT_ACTION:
                ax.plot(x, y, "o", color="black", markersize=3)
            else:
                dr, dc = MOVES[a]
                ax.annotate("", xy=(x + 0.45 * cell * dc, y + 0.45 * cell * dr),
                            xytext=(x, y), arrowprops={"arrowstyle": "->", "lw": 1.2,
                                                       "color": "black"})
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=8)


def centre_placement(world: World, shape: Shape) -> tuple[Cell, ...]:
    """The placement of ``shape`` nearest the centre of ``world`` (Fig. 1's square)."""
    centre = ((world.height - 1) / 2, (world.width - 1) / 2)

    def distance(cells: tuple[Cell, ...]) -> float:
        r = np.mean([x for x, _ in cells])
        c = np.mean([y for _, y in cells])
        return (r - centre[0]) ** 2 + (c - centre[1]) ** 2

    return min(placements(world, shape), key=distance)


def draw_view(ax, code: int, colour: tuple[int, int, int], label: str) -> None:
    """An agent's 8-cell observation as a 3x3 picture (the agent in the middle)."""
    image = np.full((3, 3, 3), 235, np.uint8)
    contents = decode(code)
    for k, (dr, dc) in enumerate(NEIGHBOURS):
        image[1 + dr, 1 + dc] = (FREE_COLOUR, FORMED_COLOUR, BLOCKED_COLOUR)[contents[k]]
    image[1, 1] = colour
    ax.imshow(image, interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"{label}\ncode {code}", fontsize=7)
    ax.text(1, 1, label.split()[-1], ha="center", va="center", fontsize=8, color="white")


def fig1_formation(path: str | Path, world: World, shape: Shape,
                   shown: Sequence[int] = (0, 1, 3)) -> None:
    """Fig. 1: ``shape`` formed near the centre of ``world``, and the views of the agents
    ``shown`` (gold: another agent, black: blocked or outside the grid)."""
    plt = pyplot()
    cells = list(centre_placement(world, shape))
    codes = observe(world, cells)
    fig = plt.figure(figsize=(3.2 + 1.3 * len(shown), 3.2))
    grid = fig.add_gridspec(1, 1 + len(shown), width_ratios=[3] + [1] * len(shown))
    draw_config(fig.add_subplot(grid[0, 0]), world, cells, formed=True, labels=True,
                title=f"{shape.n} agents forming {shape.name} in {world.name}")
    for k, i in enumerate(shown):
        draw_view(fig.add_subplot(grid[0, 1 + k]), codes[i], agent_colour(i), f"agent {i}")
    save_figure(fig, path)


# --- where formations end ---------------------------------------------------------------

def formation_counts(task: Task, policy: Policy | None, episodes: int, seed: int,
                     max_steps: int = CORNER_MAX_STEPS) -> tuple[Counter, int]:
    """How often each final formation (a frozenset of cells) was formed over ``episodes``
    random starts (the evaluation streams of ``seed``), and how many were censored."""
    raw, cells = formation_episodes(task, policy, episodes, seed, max_steps)
    counts: Counter = Counter()
    for steps, final in zip(raw, cells):
        if steps >= 0:
            counts[frozenset((int(r), int(c)) for r, c in final)] += 1
    return counts, int((raw < 0).sum())


def cell_shares(world: World, counts: Counter) -> np.ndarray:
    """Per cell, the share of formed episodes whose formation covers it."""
    heat = np.zeros((world.height, world.width))
    for cells, k in counts.items():
        for r, c in cells:
            heat[r, c] += k
    return heat / max(1, sum(counts.values()))


def fig3_heatmaps(path: str | Path, panels: Sequence[tuple[str, World, Counter]]) -> None:
    """Fig. 3: one heat map per group (title, world, ``formation_counts``)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.4), squeeze=False)
    for ax, (title, world, counts) in zip(axes[0], panels):
        heat = np.ma.masked_where(world.blocked, cell_shares(world, counts))
        im = ax.imshow(heat, cmap="viridis", vmin=0, vmax=1)
        ax.set_xticks(range(world.width))
        ax.set_yticks(range(world.height))
        ax.tick_params(labelsize=6)
        ax.set_title(f"{title}\n{sum(counts.values())} formations", fontsize=8)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    fig.suptitle("Share of formations covering each cell", fontsize=9)
    save_figure(fig, path)


def fig6_worlds(path: str | Path,
                rows: Sequence[tuple[str, Sequence[tuple[str, World, Counter]]]]) -> None:
    """Fig. 6: each world with its most common formation outlined in red; one row of
    panels (title, world, ``formation_counts``) per group, the row's label on its left."""
    plt = pyplot()
    from matplotlib.patches import Rectangle

    width = max(len(panels) for _, panels in rows)
    fig, axes = plt.subplots(len(rows), width, figsize=(2.4 * width, 2.7 * len(rows)),
                             squeeze=False)
    for (label, panels), line in zip(rows, axes):
        for ax, (title, world, counts) in zip(line, panels):
            total = sum(counts.values())
            if counts:
                cells, k = counts.most_common(1)[0]
                draw_config(ax, world, sorted(cells), formed=True,
                            title=f"{title}\nmost common: {k} of {total}")
                for r, c in cells:
                    ax.add_patch(Rectangle((c * 16 - 0.5, r * 16 - 0.5), 16, 16, fill=False,
                                           edgecolor="tab:red", linewidth=1.2))
            else:
                draw_config(ax, world, [], title=f"{title}\nno formation")
        line[0].set_ylabel(label, fontsize=8)
    save_figure(fig, path)


# --- one episode ------------------------------------------------------------------------

def fig4_filmstrip(path: str | Path, task: Task, episode: Episode, max_frames: int = 24,
                   columns: int = 6) -> None:
    """Fig. 4: the first ``max_frames`` frames of ``episode`` (the last frame always
    included), each with the actions the agents chose in it."""
    plt = pyplot()
    times = list(range(min(episode.steps + 1, max_frames)))
    if times[-1] != episode.steps:
        times[-1] = episode.steps
    rows = -(-len(times) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(1.7 * columns, 1.8 * rows),
                             squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, t in zip(axes.ravel(), times):
        ax.axis("on")
        last = t == episode.steps
        draw_config(ax, task.world, episode.frame(t), formed=last and episode.reached,
                    actions=None if last else episode.actions[t], title=f"t = {t}")
    fig.suptitle(f"{task.shape.name} in {task.world.name}: one episode, "
                 f"{episode.steps} steps (arrows: chosen actions; dot: wait)", fontsize=9)
    save_figure(fig, path)


def animate_episode(path: str | Path, task: Task, episode: Episode, fps: int = 4) -> None:
    """Write ``episode`` as an animation: ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg on
    PATH); each frame shows the actions chosen in it."""
    path = Path(path)
    if path.suffix not in ANIMATION_SUFFIXES:
        raise ShapeformError(f"{path}: an animation is .gif or .mp4")
    if path.suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ShapeformError(f"{path}: .mp4 needs ffmpeg on PATH (write a .gif instead)")
    plt = pyplot()
    from matplotlib import animation

    fig, ax = plt.subplots(figsize=(3.2, 3.4))

    def draw(t: int) -> None:
        ax.clear()
        last = t == episode.steps
        draw_config(ax, task.world, episode.frame(t), formed=last and episode.reached,
                    actions=None if last else episode.actions[t],
                    title=f"{task.shape.name} in {task.world.name}, t = {t}")

    frames = list(range(episode.steps + 1)) + [episode.steps] * 2
    movie = animation.FuncAnimation(fig, draw, frames=frames, interval=1000 / fps)
    writer = (animation.PillowWriter(fps=fps) if path.suffix == ".gif"
              else animation.FFMpegWriter(fps=fps))
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        movie.save(str(tmp), writer=writer)
        data = tmp.read_bytes()
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
    write_atomic(path, lambda handle: handle.write(data))
