"""The groups the comparison studies (Figs. 5 and 7) compare: the methods, the task, a
group's training run and its evaluation episode by episode.

A trained group is a run folder of ``shapeform.learn`` (``shapeform train``'s): trained,
resumed or reused through ``learn.run.ensure_trained``, found again through
``learn.rundir``. A group's evaluation keeps every episode's steps, whether it was censored
and where its formation ended (``shapeform.corner`` regions); its statistics are
``evaluate.summarise``'s.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shapeform.atomic import write_atomic
from shapeform.corner import formation_episodes, regions_of
from shapeform.errors import ShapeformError
from shapeform.evaluate import StepsToGoal, summarise
from shapeform.figures import METHOD_LABELS
from shapeform.learn import rundir
from shapeform.learn.config import METHODS, ONE_CHAIN, VERSION_0_1, TrainConfig
from shapeform.learn.run import ensure_trained
from shapeform.policy import Policy, load_policy
from shapeform.task import Task

__all__ = ["LABELS", "METHODS", "SHAPE", "WORLD", "Episodes",
           "evaluate_group", "find_runs", "group_seed", "group_stats", "study_config",
           "train_group"]

LABELS = METHOD_LABELS
"""A group's learner in words (``figures.METHOD_LABELS``: the tables say what the plots
say)."""
SHAPE, WORLD = "square4", "7x7"
"""The paper's comparison task: 4 agents forming a square in an empty 7x7 grid."""


# --- a group's evaluation ---------------------------------------------------------------

@dataclass(frozen=True)
class Episodes:
    """One group's evaluation: per episode the raw result (steps; a censored episode as
    ``-1 - max_steps``, as ``evaluate.episode_steps``) and where its formation ended."""

    raw: np.ndarray
    regions: list[str]
    max_steps: int
    seconds: float = 0.0

    @property
    def n(self) -> int:
        return len(self.raw)

    @property
    def censored(self) -> np.ndarray:
        return self.raw < 0

    @property
    def steps(self) -> np.ndarray:
        """Steps per episode, a censored one at the cap."""
        return np.where(self.raw < 0, -1 - self.raw, self.raw)

    def stats(self) -> StepsToGoal:
        return summarise(self.raw, self.max_steps, self.seconds)


def evaluate_group(task: Task, policy: Policy | None, episodes: int, seed: int,
                   max_steps: int, cache: Path | None = None) -> Episodes:
    """Evaluate ``policy`` (None: untrained) on ``episodes`` random starts of ``task``
    (the evaluation streams of ``seed``; a ``q`` policy acts epsilon-greedily).

    With ``cache`` (a folder), an evaluation is kept there under ``evaluation_key`` and
    read back instead of run again: the reproduction's studies evaluate the same group in
    the same world on the same starts more than once (the HQL and untrained groups of both
    training levels, level (b)'s groups in the factorial), and an evaluation is a function
    of its key alone (seeded), so the copy is the same episodes."""
    if cache is not None:
        path = Path(cache) / f"{evaluation_key(task, policy, episodes, seed, max_steps)}.npz"
        if path.is_file():
            with np.load(path, allow_pickle=False) as data:
                return Episodes(raw=data["raw"].copy(), regions=data["regions"].tolist(),
                                max_steps=max_steps, seconds=float(data["seconds"]))
    start = time.perf_counter()
    raw, cells = formation_episodes(task, policy, episodes, seed, max_steps)
    ep = Episodes(raw=raw, regions=regions_of(task, raw, cells), max_steps=max_steps,
                  seconds=time.perf_counter() - start)
    if cache is not None:
        Path(cache).mkdir(parents=True, exist_ok=True)
        write_atomic(path, lambda handle: np.savez(
            handle, raw=ep.raw, regions=np.array(ep.regions, dtype=str),
            seconds=np.float64(ep.seconds)))
    return ep


def evaluation_key(task: Task, policy: Policy | None, episodes: int, seed: int,
                   max_steps: int) -> str:
    """A digest of everything an evaluation's episodes depend on: the world's and the
    goal's arrays, the task's perturbations, the policy's tables and kind (None:
    untrained), the starts' count and seed, and the step cap."""
    digest = hashlib.sha256()
    for array in (task.grid0, task.free_idx, task.goal_offsets, task.goal_info):
        digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(repr(array.shape).encode())
    if policy is None:
        digest.update(b"untrained")
    else:
        digest.update(np.ascontiguousarray(policy.theta, dtype=np.float64).tobytes())
        digest.update(repr((policy.theta.shape, policy.kind, policy.epsilon, policy.agents,
                            policy.symmetric)).encode())
    digest.update(repr((task.symmetric, task.perturbations, episodes, seed, max_steps)).encode())
    return digest.hexdigest()[:32]


def group_stats(ep: Episodes) -> dict[str, float]:
    """Mean, median, p90, max, sem (censored episodes at the cap: the mean is then a lower
    bound) and the count of censored episodes."""
    s = ep.stats()
    return {"mean": s.mean, "median": s.median, "p90": s.p90, "max": float(s.max),
            "sem": s.sem, "censored": s.censored}


# --- a group's training run -------------------------------------------------------------

def group_seed(base_seed: int, method: str, index: int) -> int:
    """The training seed of group ``index`` of ``method``: distinct for every group."""
    return 1000 * base_seed + 100 * (1 + METHODS.index(method)) + index


def study_config(method: str, seed: int, overrides: dict[str, Any]) -> TrainConfig:
    """The ``TrainConfig`` of a study group: square4 in 7x7, the learner as version 0.1 ran
    it (``VERSION_0_1``: no restarts, the paper's estimate lengths and best-policy choice;
    ``ONE_CHAIN``: one chain an estimate; so the studies' committed figures rerun from
    their commands) but for ``overrides``
    (flat names). Policy-gradient groups have one table per agent, as the paper's (the
    learner's default is one shared table). An HQL run is one iteration of all its steps,
    so that its policy is the one after the whole budget (the paper's), not the best of
    its chunks."""
    overrides = {**VERSION_0_1, **ONE_CHAIN, **overrides}
    if method == "gpomdp":
        overrides = {"shared_policy": False, **overrides}
    if method == "hql":
        overrides = {"hql_chunk": overrides.get("hql_steps", TrainConfig().hql.steps),
                     **overrides}
    return TrainConfig.from_flat({"method": method, "shape": SHAPE, "world": WORLD,
                                  "seed": seed, **overrides}, "study group")


def train_group(method: str, seed: int, run_dir: Path, overrides: dict[str, Any]) -> Policy:
    """Train one group into the run folder ``run_dir`` and return its (best) policy. A
    finished run with the same configuration is reused, an unfinished one resumed;
    another run there is refused."""
    ensure_trained(study_config(method, seed, overrides), run_dir)
    return load_policy(Path(run_dir) / rundir.POLICY)


def find_runs(paths: Sequence[Path]) -> list[tuple[str, Path]]:
    """``(method, run folder)`` of every finished run folder at or directly under
    ``paths``, sorted by folder; a run of another shape is refused."""
    found = []
    for folder in rundir.find_finished(list(paths)):
        config = rundir.read_config(folder)
        if config.shape != SHAPE:
            raise ShapeformError(f"{folder}: a run of {config.shape}, the study needs {SHAPE}")
        found.append((config.method, folder))
    return found
