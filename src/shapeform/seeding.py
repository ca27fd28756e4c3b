"""Seeds: every random stream of a run is derived from the run's one integer seed.

A stream is named by a *key*, a tuple of small integers (for example ``(EVAL, block)``),
and its SplitMix64 start state is drawn from ``numpy.random.SeedSequence(seed,
spawn_key=key)``; the same seed and key give the same stream on every machine and backend,
and different keys give independent streams.
"""

from __future__ import annotations

import numpy as np

# Stream families (first element of a key).
EVAL = 1
TRAIN = 2
SHOW = 3
HQL = 4
COPY = 5
"""A copy of an environment taken before its first reset (``shapeform.env``)."""
CONTINUOUS = 6
"""Continuous execution's episodes (``shapeform.continuous``)."""
WARMUP = 7
"""The one-step runs that compile a training run's kernels before its clock starts
(``Run.warm_up``; also a key's element there): their draws are thrown away. A stream is a
pure function of its seed and key, so drawing one consumes nothing of any other."""


def stream_state(seed: int, *key: int) -> np.ndarray:
    """A fresh ``uint64[1]`` kernel random state for stream ``key`` of run ``seed``."""
    sequence = np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key))
    return sequence.generate_state(1, dtype=np.uint64)
