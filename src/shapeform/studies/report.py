"""What a study writes: CSV files, markdown tables, step counts for a table, and bootstrap
intervals of pooled statistics."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from shapeform.atomic import write_text_atomic


def csv_text(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buffer.getvalue()


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence]) -> None:
    write_text_atomic(path, csv_text(header, rows))


def fmt(x: float) -> str:
    """A step count for a table: integers with thousands separators, small values with
    one decimal."""
    if not np.isfinite(x):
        return "-"
    return f"{x:,.1f}" if abs(x) < 100 else f"{x:,.0f}"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def bootstrap_ci(groups: Sequence[np.ndarray], statistic: Callable[[np.ndarray], float],
                 rounds: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % interval of ``statistic(pooled episodes)`` under a two-level bootstrap:
    resample the groups, then the episodes within each (groups differ, so the between-group
    spread is part of the uncertainty)."""
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(rounds):
        picked = rng.integers(0, len(groups), len(groups))
        pooled = np.concatenate([rng.choice(groups[g], len(groups[g])) for g in picked])
        values.append(statistic(pooled))
    lo, hi = np.percentile(values, [2.5, 97.5])
    return float(lo), float(hi)
