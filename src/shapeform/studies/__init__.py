"""The paper's comparison studies (section V-B): ``shapeform study consistency|obstacles``.

- ``consistency``: Fig. 5, groups of each method trained on square4 in 7x7 and evaluated
  on random starts, one box per group.
- ``obstacles``: Figs. 6-7, trained groups and an untrained one evaluated in the empty
  world and in the five obstacle worlds they never saw.

This module holds what both share: the methods compared, training (or reusing) one group
through the run folders of ``shapeform.learn.run`` (``shapeform train``), evaluating a group episode by episode
(steps, censoring and where each formation ended), and the CSV and statistics helpers.
Groups run on an executor (``shapeform.parallel``; ``--backend processes`` runs them side
by side): each group's work is one job seeded by its own numbers, so the backend changes
no result.
"""

from __future__ import annotations

import argparse
import csv
import io
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shapeform.atomic import write_text_atomic
from shapeform.corner import formation_episodes, regions_of
from shapeform.errors import ShapeformError
from shapeform.policy import Policy, load_policy
from shapeform.task import Task

METHODS = ("gpomdp", "hql")
LABELS = {"gpomdp": "gradient ascent", "hql": "HQL", "random": "untrained"}
COLOURS = {"gpomdp": "tab:blue", "hql": "tab:orange", "random": "tab:gray"}
SHAPE, WORLD = "square4", "7x7"
"""The paper's comparison task: 4 agents forming a square in an empty 7x7 grid."""


@dataclass(frozen=True)
class Episodes:
    """One group's evaluation: per episode the steps (censored ones at the cap), whether
    it was censored, and where its formation ended (``shapeform.corner`` regions)."""

    steps: np.ndarray
    censored: np.ndarray
    regions: list[str]
    max_steps: int

    @property
    def n(self) -> int:
        return len(self.steps)


def evaluate_group(task: Task, policy: Policy | None, episodes: int, seed: int,
                   max_steps: int) -> Episodes:
    """Evaluate ``policy`` (None: untrained) on ``episodes`` random starts of ``task``
    (the evaluation streams of ``seed``; a ``q`` policy acts epsilon-greedily)."""
    raw, cells = formation_episodes(task, policy, episodes, seed, max_steps)
    censored = raw < 0
    steps = np.where(censored, -1 - raw, raw)
    return Episodes(steps=steps, censored=censored, regions=regions_of(task, raw, cells),
                    max_steps=max_steps)


def group_stats(ep: Episodes) -> dict[str, float]:
    """Mean, median, p90, max (censored episodes at the cap: the mean is then a lower
    bound) and the count of censored episodes."""
    s = ep.steps.astype(np.float64)
    return {"mean": float(s.mean()), "median": float(np.median(s)),
            "p90": float(np.percentile(s, 90)), "max": float(s.max()),
            "sem": float(s.std(ddof=1) / np.sqrt(len(s))) if len(s) > 1 else 0.0,
            "censored": int(ep.censored.sum())}


def bootstrap_ci(groups: Sequence[np.ndarray], statistic, rounds: int = 2000,
                 seed: int = 0) -> tuple[float, float]:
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


# --- training groups -------------------------------------------------------------------

def group_seed(base_seed: int, method: str, index: int) -> int:
    """The training seed of group ``index`` of ``method``: distinct for every group."""
    return 1000 * base_seed + 100 * (1 + METHODS.index(method)) + index


def study_config(method: str, seed: int, overrides: dict):
    """The ``TrainConfig`` of a study group: square4 in 7x7, the learner's defaults but
    for ``overrides``. Policy-gradient groups have one table per agent, as the paper's
    (the learner's default is one shared table). An HQL run is one iteration of all its
    steps, so that its policy is the one after the whole budget (the paper's), not the best
    of its chunks."""
    from shapeform.learn.config import TrainConfig

    if method == "gpomdp":
        overrides = {"shared_policy": False, **overrides}
    if method == "hql":
        overrides = {"hql_chunk": overrides.get("hql_steps", TrainConfig().hql_steps),
                     **overrides}
    return TrainConfig(method=method, shape=SHAPE, world=WORLD, seed=seed, **overrides)


def train_group(method: str, seed: int, run_dir: Path, overrides: dict) -> Policy:
    """Train one group into the run folder ``run_dir`` (``shapeform.learn.run``) and
    return its policy (the run's ``policy.npz``). A finished run with the same
    configuration is reused, an unfinished one resumed; another run there is refused."""
    from shapeform.learn import run as learn_run
    from shapeform.learn.config import load_config

    config = study_config(method, seed, overrides)
    if (run_dir / learn_run.CONFIG).is_file():
        found = load_config(str(run_dir / learn_run.CONFIG))
        if found != config:
            raise ShapeformError(
                f"{run_dir}: holds a run with another configuration; remove it or choose "
                "another --out")
        if not (run_dir / learn_run.SUMMARY).is_file():
            learn_run.Run.resume(run_dir, progress=False).train()
    else:
        learn_run.train(config, run_dir)
    return load_policy(run_dir / learn_run.POLICY)


def find_runs(paths: Sequence[Path]) -> list[tuple[str, Path]]:
    """``(method, run folder)`` of every finished run folder (with a summary and a
    policy) at or directly under ``paths``, sorted by folder."""
    from shapeform.learn import run as learn_run
    from shapeform.learn.config import load_config

    folders = []
    for path in paths:
        path = Path(path)
        if not path.is_dir():
            raise ShapeformError(f"{path}: no such run folder")
        if (path / learn_run.CONFIG).is_file():
            folders.append(path)
        else:
            folders += sorted(p for p in path.iterdir() if (p / learn_run.CONFIG).is_file())
    found = []
    for folder in sorted(folders):
        if not ((folder / learn_run.SUMMARY).is_file() and (folder / learn_run.POLICY).is_file()):
            continue
        config = load_config(str(folder / learn_run.CONFIG))
        if config.shape != SHAPE:
            raise ShapeformError(f"{folder}: a run of {config.shape}, the study needs {SHAPE}")
        found.append((config.method, folder))
    return found


def check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ShapeformError(f"{out}: exists and is not a folder")


def register_study(study_subparsers: argparse._SubParsersAction) -> None:
    """Add ``shapeform study consistency`` and ``shapeform study obstacles``."""
    from shapeform.studies import consistency, obstacles

    consistency.register(study_subparsers)
    obstacles.register(study_subparsers)


def add_study_arguments(parser: argparse.ArgumentParser, groups: int,
                        episodes_help: str) -> None:
    """The flags both studies share: output, groups, episodes, seed, cap, training budgets,
    run folders and the executor."""
    from shapeform.arguments import positive_int
    from shapeform.evaluate import DEFAULT_MAX_STEPS
    from shapeform.parallel import add_executor_arguments

    parser.add_argument("--out", required=True, type=Path, metavar="DIR",
                        help="output folder")
    parser.add_argument("--groups", type=positive_int, default=groups,
                        help=f"groups per method ({groups})")
    parser.add_argument("--episodes", type=positive_int, default=100,
                        help=f"{episodes_help} (100)")
    parser.add_argument("--seed", type=int, default=0, help="study seed (0)")
    parser.add_argument("--max-steps", type=positive_int, default=DEFAULT_MAX_STEPS,
                        help=f"step cap per episode ({DEFAULT_MAX_STEPS:,}; longer: censored)")
    parser.add_argument("--runs-dir", type=Path, default=None, metavar="DIR",
                        help="where groups trained here go (default: OUT/runs)")
    parser.add_argument("--pg-iterations", type=positive_int, default=10,
                        help="gradient-ascent iterations of a group trained here (10, the "
                             "paper's)")
    parser.add_argument("--hql-steps", type=positive_int, default=5_000_000,
                        help="HQL training steps of a group trained here (5,000,000, the "
                             "paper's)")
    add_executor_arguments(parser)
