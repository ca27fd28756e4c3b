"""What a world set holds: sizes, obstacles, and how close it comes to the held-out worlds.

    python -m benchmarks distribution [--worlds SPEC] [--show 3]

For the set (default: the robust study's training set, square4): the count of worlds per
size, the share with no obstacle, the blocked fraction, and for every Fig. 6 world (in each
of its 8 orientations) the nearest training world of its size, in cells that differ: 0
would mean a held-out world was trained on. Prints ``--show`` worlds as ASCII.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from benchmarks.machine import describe
from shapeform.studies.robust import HELD_OUT, TRAINING
from shapeform.world import load_shape
from shapeform.worldset import (
    fig6_worlds,
    held_out_random,
    load_world_set,
    nearest_distance,
    symmetries,
)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", default=TRAINING)
    p.add_argument("--show", type=int, default=3)
    args = p.parse_args(argv)
    print(describe())
    shape = load_shape("square4")
    worlds = load_world_set(args.worlds, shape)
    print(f"{args.worlds}: {len(worlds)} worlds")
    sizes = Counter((w.width, w.height) for w in worlds)
    print("sizes (W x H: count): " + ", ".join(f"{a}x{b}: {n}" for (a, b), n
                                                in sorted(sizes.items())))
    empty = sum(not w.blocked.any() for w in worlds)
    blocked = np.mean([w.blocked.mean() for w in worlds])
    print(f"no obstacle: {empty} ({100 * empty / len(worlds):.1f} %); mean blocked share "
          f"{100 * blocked:.1f} %; free cells {min(w.n_free for w in worlds)} to "
          f"{max(w.n_free for w in worlds)}")
    for world in fig6_worlds():
        d = min(nearest_distance(image, worlds) for image in symmetries(world))
        print(f"nearest training world to {world.name} (any orientation): {d} cells differ")
    held = held_out_random(HELD_OUT, shape, worlds)
    d = min(nearest_distance(w, worlds) for w in held)
    print(f"held-out random worlds ({HELD_OUT.spec()}): {len(held)}, none in the set; the "
          f"closest to a training world differs in {d} cells")
    for w in worlds[: args.show]:
        print(f"\n{w.name} ({w.width}x{w.height})\n{w.to_ascii()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
