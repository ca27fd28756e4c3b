"""One table for every square (issue 24): its steps beside each k-specific policy's, and
what it has learnt.

    python -m benchmarks squares docs/large-groups/squares-2to5.npz [--episodes 1000] \\
        [--seed 0] [--record 40] [--views 12] [--corner 300]

The tasks are the k x k squares, k = 2..5 (4, 9, 16, 25 agents), at 44 % and at 8 %
density (``TASKS``), each with its k-specific policy (a committed file). For each task:
the one table's mean steps to the goal and the k-specific policy's, from ``--episodes``
uniformly random starts each (seed ``--seed``, capped at ``--max-steps``, a censored
episode counted at the cap), and their ratio against the target (at most 2).

What the table has learnt, from its action choices on the common observations:

- *views*: (every action distribution *effective*: a move into a cell the view shows
  blocked is a wait, and is counted as one) ``--record`` recorded episodes of the one table per task (seeds 0, 1, ...,
  each capped at 10,000 steps); every agent's view (its 8 neighbours) at every step is
  counted, each task's counts normalised to frequencies and the eight averaged. For the
  ``--views`` most frequent views: the one table's action probabilities, the k-specific
  tables' mean, and how many of the eight k-specific tables' most likely action is the one
  table's. Per task: the frequency-weighted total-variation distance between the one
  table's and the k-specific table's action distributions over the task's views, and the
  share of visits whose most likely actions agree.
- *corners*: where the formations lie (``shapeform.corner``: a corner, along a wall,
  elsewhere), ``--corner`` random starts per task, for both policies.

Its figures are in ``docs/large-groups.md`` ("One table for every square"; the output:
``docs/large-groups/squares-targets.txt``).
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from benchmarks.machine import describe
from shapeform.cli.common import bounded_int, positive_int
from shapeform.corner import corner_report
from shapeform.episode import record_episode
from shapeform.evaluate import steps_to_goal
from shapeform.policy import Policy, for_group, load_policy
from shapeform.task import ACTION_NAMES, N_OBS, Task, make_task
from shapeform.world import load_shape, load_world

S9, S16, S25 = (f"benchmarks/shapes/square{n}.txt" for n in (9, 16, 25))
TASKS = (
    ("square4", "3x3", "docs/large-groups/squares/square4-3x3.npz"),
    (S9, "4x5", "docs/large-groups/squares/square9-4x5.npz"),
    (S16, "6x6", "docs/large-groups/square16-6x6.npz"),
    (S25, "7x8", "docs/large-groups/squares/square25-7x8.npz"),
    ("square4", "7x7", "docs/square4-policy.npz"),
    (S9, "10x10", "docs/large-groups/squares/square9-10x10.npz"),
    (S16, "14x14", "docs/large-groups/square16-14x14.npz"),
    (S25, "18x18", "docs/large-groups/square25-18x18.npz"),
)
"""(shape, world, the k-specific policy) of every task: 44 % density, then 8 %."""
TARGET = 2.0
"""The one table's mean steps at most this times the k-specific policy's."""
RECORD_CAP = 10_000
VIEW_CHARS = ".o#"


def view_art(code: int) -> str:
    """A view as ``NW N NE|W x E|SW S SE`` (``.`` empty, ``o`` an agent, ``#`` blocked)."""
    digits = [(code // 3**k) % 3 for k in range(8)]  # NW, N, NE, E, SE, S, SW, W
    c = [VIEW_CHARS[d] for d in digits]
    return f"{c[0]}{c[1]}{c[2]}|{c[7]}x{c[3]}|{c[6]}{c[5]}{c[4]}"


def view_counts(task: Task, policy: Policy, episodes: int) -> Counter:
    """Every agent's view at every step of ``episodes`` recorded episodes (seeds 0, 1, ...)."""
    counts: Counter = Counter()
    powers = 3 ** np.arange(8)
    for seed in range(episodes):
        ep = record_episode(task, policy, seed, RECORD_CAP)
        for t in range(ep.steps):
            grid = task.grid0.copy()
            grid[ep.positions[t]] = 1
            codes = grid[ep.positions[t][:, None] + task.nbr[None, :]].astype(np.int64) @ powers
            counts.update(codes.tolist())
    return counts


H_VIEW, V_VIEW = (2, 1, 0, 7, 6, 5, 4, 3), (6, 5, 4, 3, 2, 1, 0, 7)
"""Where each of the 8 neighbours (NW, N, NE, E, SE, S, SW, W) goes under a mirror
left-right (H) and top-bottom (V)."""
H_ACTION, V_ACTION = (0, 3, 2, 1, 4), (2, 1, 0, 3, 4)


def mirrored(probs: np.ndarray, corner: str, onto: str) -> np.ndarray:
    """A table's action probabilities mirrored so that its ``corner`` (tl, tr, bl, br) lies
    at ``onto``: left-right if their columns differ, top-bottom if their rows do."""
    digits = (np.arange(N_OBS)[:, None] // 3 ** np.arange(8)) % 3
    out = probs
    for flip, view, action in ((corner[1] != onto[1], H_VIEW, H_ACTION),
                               (corner[0] != onto[0], V_VIEW, V_ACTION)):
        if flip:
            moved = np.zeros_like(digits)
            moved[:, list(view)] = digits
            out = out[moved @ 3 ** np.arange(8)][:, list(action)]
    return out


MOVE_NEIGHBOUR = (1, 3, 5, 7)
"""The neighbour each move (up, right, down, left) enters: N, E, S, W."""


def probabilities(policy: Policy) -> np.ndarray:
    """float64[N_OBS, 5]: a shared table's *effective* action probabilities (a per-agent
    policy's mean over its agents): a move into a cell the view shows blocked leaves the
    agent where it is (SEMANTICS.md), so its probability is counted as waiting's."""
    probs = policy.probabilities()
    probs = (probs.mean(axis=0) if policy.theta.shape[0] > 1 else probs[0]).copy()
    digits = (np.arange(N_OBS)[:, None] // 3 ** np.arange(8)) % 3
    for action, neighbour in enumerate(MOVE_NEIGHBOUR):
        wall = digits[:, neighbour] == 2
        probs[wall, 4] += probs[wall, action]
        probs[wall, action] = 0.0
    return probs


def compare_steps(rows: list, args: argparse.Namespace) -> list[float]:
    print(f"\nsteps to the square, {args.episodes:,} random starts each (seed {args.seed}, "
          f"capped at {args.max_steps:,})")
    print(f"{'agents':>6} {'world':>6} {'density':>7} {'one table':>16} {'cens':>4} "
          f"{'k-specific':>16} {'cens':>4} {'ratio':>6}  target <= {TARGET:g}x")
    ratios = []
    for task, one, specific, name in rows:
        a = steps_to_goal(task, for_group(one, task), args.episodes, args.seed, args.max_steps)
        b = steps_to_goal(task, specific, args.episodes, args.seed, args.max_steps)
        ratio = a.mean / b.mean
        ratios.append(ratio)
        density = task.n_agents / task.world.n_free
        print(f"{task.n_agents:>6} {task.world.name:>6} {density:>7.0%} "
              f"{a.mean:>9.2f} +- {a.sem:<4.2f} {a.censored:>4} {b.mean:>9.2f} +- "
              f"{b.sem:<4.2f} {b.censored:>4} {ratio:>6.2f}  "
              f"{'met' if ratio <= TARGET else 'NOT met'} ({name})", flush=True)
    return ratios


def view_frequencies(rows: list, args: argparse.Namespace) -> list[dict[int, float]]:
    """Each task's view frequencies in the one table's recorded episodes."""
    freqs = []
    for task, one, _, _ in rows:
        counts = view_counts(task, for_group(one, task), args.record)
        total = sum(counts.values())
        freqs.append({code: n / total for code, n in counts.items()})
    return freqs


def compare_views(rows: list, args: argparse.Namespace, corners: list[tuple[str, str]]) -> None:
    """The views' action distributions (``corners``: each task's preferred corner of the one
    table and of the k-specific policy; the latter's table is compared as it is and
    mirrored so that its corner lies at the one table's)."""
    one_probs = probabilities(rows[0][1])
    freqs = view_frequencies(rows, args)
    pooled: Counter = Counter()
    for freq in freqs:
        for code, f in freq.items():
            pooled[code] += f / len(rows)
    raw = [probabilities(s) for _, _, s, _ in rows]
    aligned = [mirrored(p, theirs, mine) for p, (mine, theirs) in zip(raw, corners)]
    print(f"\nthe {args.views} most frequent views ({args.record} recorded episodes of the one "
          "table per task, each task's frequencies averaged); probabilities in % of "
          f"{'/'.join(a[0] for a in ACTION_NAMES)}; the k-specific tables mirrored to the one "
          "table's corner")
    print(f"{'view':<12} {'freq':>5}  {'one table':<20} {'k-specific mean':<20} agree")
    for code, f in pooled.most_common(args.views):
        mine = one_probs[code]
        theirs = np.mean([p[code] for p in aligned], axis=0)
        agree = sum(int(np.argmax(p[code]) == np.argmax(mine)) for p in aligned)
        print(f"{view_art(code):<12} {f:>5.1%}  {pct(mine):<20} {pct(theirs):<20} "
              f"{agree}/{len(aligned)}")
    print("\nper task, over its views (frequency-weighted): total-variation distance of the "
          "one table's action distribution from the k-specific table's, and the share of "
          "visits whose most likely actions agree; as it is, and mirrored to the one table's "
          "corner")
    for (task, _, _, name), freq, (mine, theirs), a, b in zip(rows, freqs, corners, raw,
                                                              aligned):
        codes = np.array(list(freq))
        w = np.array([freq[c] for c in codes])
        parts = []
        for probs in (a, b):
            tv = 0.5 * np.abs(one_probs[codes] - probs[codes]).sum(axis=1)
            same = np.argmax(one_probs[codes], axis=1) == np.argmax(probs[codes], axis=1)
            parts.append(f"{float(w @ tv):.3f} / {float(w @ same):4.0%}")
        print(f"{task.n_agents:>3} agents {task.world.name:>6}: as it is {parts[0]}; mirrored "
              f"{theirs}->{mine} {parts[1]} ({len(codes):,} views; {name})")


def pct(p: np.ndarray) -> str:
    return " ".join(f"{100 * x:3.0f}" for x in p)


def compare_corners(rows: list, args: argparse.Namespace) -> list[tuple[str, str]]:
    """Where each policy forms the square; returns each task's preferred corners (the one
    table's, the k-specific policy's)."""
    preferred = []
    print(f"\nwhere the square forms, {args.corner} random starts per task (seed {args.seed}): "
          "shares in a corner / along a wall / elsewhere, and the preferred corner")
    for task, one, specific, _ in rows:
        parts, found = [], []
        for label, policy in (("one table", for_group(one, task)), ("k-specific", specific)):
            r = corner_report(task, policy, args.corner, args.seed, args.max_steps)
            n = max(1, args.corner - r.counts["unfinished"])
            corner = sum(r.counts[c] for c in ("tl", "tr", "bl", "br")) / n
            wall = sum(r.counts[w] for w in ("top", "bottom", "left", "right")) / n
            parts.append(f"{label} {corner:4.0%} / {wall:4.0%} / "
                         f"{r.counts['elsewhere'] / n:4.0%} ({r.preferred})")
            found.append(r.preferred)
        print(f"{task.n_agents:>3} agents {task.world.name:>6}: " + "; ".join(parts))
        preferred.append((found[0], found[1]))
    return preferred


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks squares",
                                description=__doc__.splitlines()[0])
    p.add_argument("table", help="the one table (a shared softmax policy file)")
    p.add_argument("--episodes", type=positive_int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=positive_int, default=1_000_000)
    p.add_argument("--record", type=positive_int, default=40,
                   help="recorded episodes per task (views)")
    p.add_argument("--views", type=positive_int, default=12)
    p.add_argument("--corner", type=bounded_int(0, 10**9), default=300,
                   help="starts per task (corners; 0: off, and no mirroring of the views)")
    p.add_argument("--only", type=bounded_int(0, len(TASKS) - 1), nargs="*", default=None,
                   help="the tasks to run, by index in TASKS (default: all)")
    args = p.parse_args(argv)
    print(describe())
    one = load_policy(args.table)
    if one.theta.shape[0] != 1:
        p.error(f"{args.table}: not a shared table")
    rows = []
    for i, (shape, world, specific) in enumerate(TASKS):
        if args.only is None or i in args.only:
            task = make_task(load_world(world), load_shape(shape))
            rows.append((task, one, load_policy(specific), specific))
    print(f"one table: {args.table}; tasks: {len(rows)}; observation codes {N_OBS}")
    ratios = compare_steps(rows, args)
    worst = max(ratios)
    print(f"\nworst ratio {worst:.2f}: the one table is within {TARGET:g}x of every k-specific "
          f"policy: {'met' if worst <= TARGET else 'NOT met'}")
    corners = compare_corners(rows, args) if args.corner > 0 else [("tl", "tl")] * len(rows)
    if args.record > 0 and args.views > 0:
        compare_views(rows, args, corners)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
