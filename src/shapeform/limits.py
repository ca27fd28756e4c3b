"""What this machine can hold: sizes refused up front, in one line that gives the size.

Work whose memory can be computed before it starts (a chain for ``exact``, an explicit
Dec-POMDP model, a batch of vectorised groups, an evaluation's results) is checked here
against the memory this process may use: the physical memory, or less if an address-space
limit (``ulimit -v``) is set. A request over ``MEMORY_SHARE`` of it is refused, naming the
size, so that nothing is killed for memory half-way.
"""

from __future__ import annotations

import os
import resource

from shapeform.errors import ShapeformError

MEMORY_SHARE = 0.5
"""The share of the usable memory one request may take."""

MAX_COUNT = 10**12
"""The largest count (episodes, iterations, steps, restarts) any setting may take."""
MAX_RESTARTS = 10_000
"""The most random restarts ``exact --optimize`` takes (each a full L-BFGS-B solve)."""


def usable_memory() -> int:
    """Bytes this process may allocate: physical memory, capped by ``RLIMIT_AS``."""
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX
        physical = 8 * 2**30
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY and soft > 0:
        physical = min(physical, soft)
    return int(physical)


def size_text(nbytes: float) -> str:
    """``nbytes`` as a short human size: ``1.5 GiB``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(nbytes) < 1024 or unit == "PiB":
            return f"{nbytes:,.0f} {unit}" if unit == "B" else f"{nbytes:,.1f} {unit}"
        nbytes /= 1024
    raise AssertionError  # unreachable


def check_memory(nbytes: float, what: str) -> None:
    """Refuse ``what`` (e.g. "the chain of square4 in 7x7") if it needs more than
    ``MEMORY_SHARE`` of the usable memory."""
    budget = MEMORY_SHARE * usable_memory()
    if nbytes > budget:
        raise ShapeformError(f"{what} needs about {size_text(nbytes)} of memory, more than "
                             f"the {size_text(budget)} this machine allows one task "
                             f"({MEMORY_SHARE:.0%} of {size_text(usable_memory())})")
