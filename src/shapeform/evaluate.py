"""Steps to goal: how many steps a group needs from a random start to form its shape.

An evaluation of ``K`` episodes with seed ``s`` is split into blocks of ``EVAL_BLOCK``
episodes; block ``b`` draws from the stream ``(EVAL, b)`` of ``s`` (``shapeform.seeding``),
so its numbers do not depend on how the blocks are run (in one loop, with a progress bar,
or on several workers). An episode that reaches the step cap is *censored*: it counts
with the cap as its value (so the mean is then a lower bound) and is reported.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from shapeform import kernels
from shapeform.parallel import Executor, split
from shapeform.policy import UNIFORM_CUM, Policy
from shapeform.seeding import EVAL, stream_state
from shapeform.task import Task

EVAL_BLOCK = 250
DEFAULT_MAX_STEPS = 10_000_000


@dataclass(frozen=True)
class StepsToGoal:
    """Summary statistics of one evaluation (steps; censored episodes at the cap)."""

    mean: float
    median: float
    std: float
    sem: float
    p90: float
    max: int
    episodes: int
    censored: int
    max_steps: int
    seconds: float

    def as_dict(self) -> dict:
        return asdict(self)


def policy_arrays(policy: Policy | None, greedy: bool = False) -> tuple[np.ndarray, bool]:
    """``(cum, uniform)`` as the kernels take them; ``None`` is the uniform policy."""
    if policy is None:
        return UNIFORM_CUM, True
    return policy.cumulative(greedy), False


def run_block(task: Task, cum: np.ndarray, uniform: bool, block: int, episodes: int,
              max_steps: int, seed: int, finals: bool = False) -> np.ndarray:
    """Episodes of block ``block``: int64 steps, censored ones as ``-1 - max_steps``; with
    ``finals``, int64[episodes, 1 + n]: each episode's steps, then the agents' padded
    cells where it ended (the corner report)."""
    out = np.zeros(episodes, dtype=np.int64)
    pos = np.zeros((episodes if finals else 0, task.n_agents), dtype=np.int64)
    kernels.steps_to_goal(task.kernel(), cum, uniform, episodes, max_steps,
                          stream_state(seed, EVAL, block), out, pos)
    return np.concatenate([out[:, None], pos], axis=1) if finals else out


def blocks(episodes: int) -> list[tuple[int, int]]:
    """``(block index, episodes in it)`` for an evaluation of ``episodes`` episodes."""
    return [(b, min(EVAL_BLOCK, episodes - b * EVAL_BLOCK))
            for b in range((episodes + EVAL_BLOCK - 1) // EVAL_BLOCK)]


def run_blocks(piece: tuple) -> list[np.ndarray]:
    """``run_block`` for each ``(block, episodes)`` of a piece of an evaluation (the unit
    of work an executor maps: ``(task, cum, uniform, blocks, max_steps, seed, finals)``)."""
    task, cum, uniform, todo, max_steps, seed, finals = piece
    return [run_block(task, cum, uniform, b, k, max_steps, seed, finals) for b, k in todo]


def episode_steps(task: Task, policy: Policy | None, episodes: int, seed: int,
                  max_steps: int = DEFAULT_MAX_STEPS, greedy: bool = False,
                  on_block: Callable[[int], None] | None = None,
                  executor: Executor | None = None, finals: bool = False) -> np.ndarray:
    """Raw per-episode results (see ``run_block``; with ``finals``, each row also holds
    the episode's final cells), deterministic for ``seed``.

    ``on_block(k)`` is called after each block (with an ``executor``: each piece of
    blocks, two pieces per worker) with the number of episodes it ran.
    """
    cum, uniform = policy_arrays(policy, greedy)
    if executor is not None and executor.workers > 1 and episodes > EVAL_BLOCK:
        pieces = split(blocks(episodes), 2 * executor.workers)

        def done(i: int, result: list[np.ndarray]) -> None:
            if on_block is not None:
                on_block(sum(len(r) for r in result))

        results = executor.map(run_blocks, [(task, cum, uniform, p, max_steps, seed, finals)
                                            for p in pieces], on_result=done)
        return np.concatenate([r for rs in results for r in rs])
    parts = []
    for b, k in blocks(episodes):
        parts.append(run_block(task, cum, uniform, b, k, max_steps, seed, finals))
        if on_block is not None:
            on_block(k)
    if not parts:
        return np.zeros((0, 1 + task.n_agents) if finals else 0, dtype=np.int64)
    return np.concatenate(parts)


def summarise(raw: np.ndarray, max_steps: int, seconds: float) -> StepsToGoal:
    """Statistics of raw results: censored episodes count at the cap."""
    censored = raw < 0
    steps = np.where(censored, -1 - raw, raw).astype(np.float64)
    n = len(steps)
    std = float(steps.std(ddof=1)) if n > 1 else 0.0
    return StepsToGoal(
        mean=float(steps.mean()), median=float(np.median(steps)), std=std,
        sem=std / np.sqrt(n) if n > 1 else 0.0, p90=float(np.percentile(steps, 90)),
        max=int(steps.max()), episodes=n, censored=int(censored.sum()), max_steps=max_steps,
        seconds=seconds)


def steps_to_goal(task: Task, policy: Policy | None, episodes: int, seed: int,
                  max_steps: int = DEFAULT_MAX_STEPS, greedy: bool = False,
                  on_block: Callable[[int], None] | None = None,
                  executor: Executor | None = None) -> StepsToGoal:
    """Evaluate ``policy`` (None: uniform random) on ``episodes`` random starts (with an
    ``executor``, its blocks on the executor's workers: the same numbers)."""
    start = time.perf_counter()
    raw = episode_steps(task, policy, episodes, seed, max_steps, greedy, on_block, executor)
    return summarise(raw, max_steps, time.perf_counter() - start)
