"""A reproduction's policies re-evaluated on new random starts, against its
``table1.csv``: each row's difference in combined standard errors (``z``)
(``shapeform reevaluate``)."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.policy import load_policy, policy_task


@dataclass(frozen=True)
class Reevaluation:
    """One ``table1.csv`` row against ``episodes`` new starts of its policy."""

    policy: str
    table_mean: float
    table_sem: float
    episodes: int
    mean: float
    sem: float

    @property
    def z(self) -> float:
        return (self.mean - self.table_mean) / math.hypot(self.sem, self.table_sem)

    def line(self) -> str:
        return (f"{self.policy:36s} table {self.table_mean:.3f} +- {self.table_sem:.3f}; "
                f"{self.episodes} new starts {self.mean:.3f} +- {self.sem:.3f}; "
                f"z {self.z:+.2f}")


def table_rows(root: Path) -> list[dict[str, str]]:
    """The rows of a reproduction's ``table1.csv``."""
    path = root / "table1.csv"
    if not path.is_file():
        raise ShapeformError(f"{root}: no table1.csv (give a reproduction's folder)")
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def reevaluate(root: Path, episodes: int, seed: int) -> Iterator[Reevaluation]:
    """Each ``table1.csv`` row's policy evaluated on ``episodes`` new random starts of
    ``seed`` (at the row's step cap), in the table's order."""
    for r in table_rows(root):
        policy = load_policy(root / r["policy"])
        new = steps_to_goal(policy_task(policy), policy, episodes, seed, int(r["max_steps"]))
        yield Reevaluation(r["policy"], float(r["after_mean"]), float(r["after_sem"]),
                           episodes, new.mean, new.sem)
