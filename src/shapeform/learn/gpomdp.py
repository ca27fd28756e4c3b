"""GPOMDP for all agents at once (paper eq. 5-6; ALGORITHMS.md section 1).

One estimate simulates the whole group's continuing training run for ``T`` steps and
returns every agent's gradient estimate ``Delta_i`` (or, with a shared table, their sum).
The hot loop is ``shapeform.kernels.gpomdp``; this module plans an estimate and combines it.

An estimate is a list of *chains* ``(key, length)``: independent continuing runs whose
random streams are ``stream_state(seed, TRAIN, *key, chain)`` and whose counts add up (so
the combined ``Delta`` is their length-weighted mean). ``chains`` is part of the run's
configuration, so the numbers do not depend on how the chains are executed: one after
the other here, or mapped over an executor (``shapeform.parallel``), the chains cut into
one piece per worker so that the policy table travels to a worker once per estimate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from shapeform.kernels import gpomdp as kernel
from shapeform.kernels.rules import Training
from shapeform.parallel import Executor, split
from shapeform.policy import cumulative, softmax
from shapeform.seeding import TRAIN, stream_state
from shapeform.task import N_ACTIONS, N_OBS, Task

MIN_BLOCK = 65_536
BATCHES = 20
"""Batches per chain for the batch-means standard error of ``p = Delta . d``."""


def block_length(beta: float) -> int:
    """Steps per recorded block: at least ``MIN_BLOCK`` and long enough that a reward one
    block further ahead is discounted below double rounding (``beta^B < 2^-60``)."""
    if beta <= 0.0:
        return MIN_BLOCK
    return max(MIN_BLOCK, math.ceil(-60 * math.log(2.0) / math.log(beta)) + 1)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a . b`` over all elements, the same on every machine: not ``np.vdot``, whose BLAS
    splits the sum over its threads, so that its rounding depends on the thread count (one
    in a Ray worker, one per core here)."""
    return float(np.sum(np.multiply(a, b)))


def chain_plan(key: tuple[int, ...], n_steps: int, chains: int,
               chain_min: int = 1) -> list[tuple[tuple[int, ...], int]]:
    """The chains of one estimate: ``min(chains, n_steps // chain_min)`` of them (at least
    one) as ``(random-stream key, length)``, lengths summing to ``n_steps``, as even as
    possible."""
    chains = max(1, min(int(chains), int(n_steps) // max(1, int(chain_min))))
    base, extra = divmod(int(n_steps), chains)
    return [(key + (c,), base + (1 if c < extra else 0)) for c in range(chains)]


def chain_buffers(task: Task, beta: float, length: int) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's two block buffers for chains of up to ``length`` steps (reused by the
    chains of a piece: fresh ones for each chain would cost a page fault per 4 KiB)."""
    rows = max(1, min(block_length(beta), int(length)))
    return (np.empty((2, rows, task.n_agents), dtype=np.int32),
            np.empty((2, rows), dtype=np.int8))


@dataclass(frozen=True)
class ChainResult:
    cells: np.ndarray       # int64[k]: the flat (agent, y, u) cells of the counts not zero
    values: np.ndarray      # float64[k]: their counts, the sum of F(t) per visit of (y, u)
    goals: int
    steps: int
    batch_sums: np.ndarray  # float64[BATCHES]: per-batch sums of the terms of Delta . d


def run_chain(task: Task, cum: np.ndarray, beta: float, seed: int, key: tuple[int, ...],
              length: int, dvec: np.ndarray, dmean: np.ndarray,
              options: tuple[int, int, int],
              scratch: tuple[np.ndarray, np.ndarray, np.ndarray]) -> ChainResult:
    """One continuing run of ``length`` steps (see ``kernels.gpomdp.gpomdp_counts``);
    ``options``: the training options ``(reset_after, near_goal, slack)``; ``scratch``:
    ``(counts, *chain_buffers(...))``, shared by a piece's chains, the counts all zero
    (and left all zero)."""
    reset_after, near_goal, slack = options
    counts, cells_buf, rew_buf = scratch
    batch_sums = np.zeros(BATCHES if dvec.shape[0] else 1)
    goals = kernel.gpomdp_counts(
        task.kernel(), cum, int(length), Training(int(reset_after), int(near_goal), int(slack)),
        float(beta), block_length(beta), stream_state(seed, TRAIN, *key), counts,
        (dvec, dmean, batch_sums), (cells_buf, rew_buf))
    flat = counts.ravel()
    cells = np.flatnonzero(flat)  # the counts are sparse: only these travel back
    values = flat[cells]
    flat[cells] = 0.0
    return ChainResult(cells, values, int(goals), int(length), batch_sums)


def run_chains(piece: tuple) -> list[ChainResult]:
    """``run_chain`` for each ``(key, length)`` of a piece of an estimate's plan (the
    unit of work an executor maps: ``(task, cum, beta, seed, plan, dvec, dmean,
    options)``)."""
    task, cum, beta, seed, plan, dvec, dmean, options = piece
    scratch = (np.zeros((task.n_agents, N_OBS * N_ACTIONS)),
               *chain_buffers(task, beta, max(length for _, length in plan)))
    return [run_chain(task, cum, beta, seed, k, length, dvec, dmean, options, scratch)
            for k, length in plan]


@dataclass(frozen=True)
class Estimate:
    """One GPOMDP estimate at a point ``theta``.

    grad:  float64[tables, N_OBS, 5], agent ``i``'s ``Delta_i`` in table ``i`` (shared: one
           table holding the sum over agents).
    p:     ``grad . direction`` (nan without a direction); ``p_se`` its batch-means
           standard error.
    """

    grad: np.ndarray
    steps: int
    goals: int
    p: float
    p_se: float
    seconds: float

    @property
    def steps_per_goal(self) -> float:
        return self.steps / self.goals if self.goals else math.inf


class GpomdpEstimator:
    """Estimates for one task, discount ``beta`` and run seed; ``tables`` is 1 for a shared
    table, else the number of agents. With an ``executor`` the chains run on its workers
    (the same numbers as without). ``reset_after > 0`` gives up a start after that many
    steps without the goal, ``near_goal > 0`` starts every start at a goal placement with
    that many agents displaced, ``slack > 0`` also rewards all but that many agents on a
    goal placement (training options; 0: the contract's run)."""

    def __init__(self, task: Task, beta: float, seed: int, shared: bool = False,
                 chains: int = 1, executor: Executor | None = None, chain_min: int = 1,
                 reset_after: int = 0, near_goal: int = 0, slack: int = 0) -> None:
        if not 0.0 <= beta < 1.0:
            raise ValueError("beta must be in [0, 1)")
        self.task = task
        self.beta = float(beta)
        self.seed = int(seed)
        self.shared = bool(shared)
        self.chains = int(chains)
        self.chain_min = int(chain_min)
        self.tables = 1 if shared else task.n_agents
        self.executor = executor
        self.options = (int(reset_after), int(near_goal), int(slack))

    def estimate(self, theta: np.ndarray, n_steps: int, key: tuple[int, ...],
                 direction: np.ndarray | None = None) -> Estimate:
        """The estimate at ``theta`` (float64[tables, N_OBS, 5]) from ``n_steps`` steps in
        the chains of ``key``; with ``direction`` (same shape) also ``p = Delta . d``."""
        start = time.perf_counter()
        probs = softmax(theta)
        cum = cumulative(probs)
        if direction is not None:
            dvec = np.ascontiguousarray(direction.reshape(self.tables, -1))
            dmean = np.ascontiguousarray((probs * direction).sum(axis=-1))
        else:
            dvec = np.zeros((0, N_OBS * N_ACTIONS))
            dmean = np.zeros((0, N_OBS))
        plan = chain_plan(key, n_steps, self.chains, self.chain_min)
        if self.executor is None or self.executor.workers <= 1 or len(plan) == 1:
            results = run_chains((self.task, cum, self.beta, self.seed, plan, dvec, dmean,
                                  self.options))
        else:
            pieces = [(self.task, cum, self.beta, self.seed, part, dvec, dmean, self.options)
                      for part in split(plan, self.executor.workers)]
            results = [r for rs in self.executor.map(run_chains, pieces) for r in rs]
        # the chains' counts added in chain order, as dense arrays would be (the cells left
        # out add exact zeros), so the sum is the same bit for bit on every backend
        counts = np.zeros((self.task.n_agents, N_OBS * N_ACTIONS))
        flat = counts.ravel()
        for r in results:
            flat[r.cells] += r.values
        grad = np.zeros_like(theta)
        kernel.combine(counts, probs, self.shared, int(n_steps), grad)
        goals = sum(r.goals for r in results)
        p, p_se = math.nan, math.nan
        if direction is not None:
            p = dot(grad, direction)
            sums = np.concatenate([r.batch_sums for r in results])
            k = len(sums)
            p_se = float(math.sqrt(k * sums.var(ddof=1)) / n_steps) if k > 1 else math.inf
        return Estimate(grad, int(n_steps), goals, p, p_se, time.perf_counter() - start)
