"""GPOMDP for all agents at once (paper eq. 5-6; ALGORITHMS.md section 1).

One estimate simulates the whole group's continuing training run for ``T`` steps and
returns every agent's gradient estimate ``Delta_i`` (or, with a shared table, their sum).
The hot loop is ``shapeform.kernels.gpomdp``; this module plans an estimate and combines it.

An estimate is a list of *chains* ``(key, length)``: independent continuing runs whose
random streams are ``stream_state(seed, TRAIN, *key, chain)`` and whose counts add up (so
the combined ``Delta`` is their length-weighted mean). ``chains`` is part of the run's
configuration, so the numbers do not depend on how the chains are executed: one after
the other here, or mapped over an executor (``shapeform.parallel``), the chains cut into
one piece per worker so that the policy table travels to a worker once per estimate (the
compiled task once per worker: ``executor.share``). Only an estimate of at least
``parallel.PARALLEL_MIN_STEPS`` steps goes to the workers, and only once they are warm: a process
pool starts in the background at the first such estimate, which runs here meanwhile.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from shapeform import parallel
from shapeform.kernels import gpomdp as kernel
from shapeform.kernels.rules import KernelTask, Training, perturbations, reward_code
from shapeform.parallel import Executor, Shared, split
from shapeform.policy import cumulative, softmax
from shapeform.seeding import TRAIN, WARMUP, stream_state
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


def chain_buffers(task: Task | int, beta: float,
                  length: int) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's two block buffers for chains of up to ``length`` steps on ``task`` (or
    for that many agents), reused by the chains of a piece: fresh ones for each chain
    would cost a page fault per 4 KiB."""
    n_agents = task if isinstance(task, int) else task.n_agents
    rows = max(1, min(block_length(beta), int(length)))
    return (np.empty((2, rows, n_agents), dtype=np.int32),
            np.empty((2, rows), dtype=np.int8))


@dataclass(frozen=True)
class ChainResult:
    """The counts of one chain, or of the first piece's chains added in chain order."""

    cells: np.ndarray       # int32[k]: the flat (agent, y, u) cells of the counts not zero
    values: np.ndarray      # float64[k]: their counts, the sum of F(t) per visit of (y, u)
    goals: int
    steps: int
    batch_sums: np.ndarray  # float64[BATCHES * chains]: per-batch sums of the terms of
                            # Delta . d, chain after chain


def _sparse(flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cells of ``flat`` that are not zero and their values (only these travel)."""
    cells = np.flatnonzero(flat)
    return cells.astype(np.int32), flat[cells]


def run_chain(task: KernelTask, cum: np.ndarray, beta: float, seed: int,
              key: tuple[int, ...], length: int, dvec: np.ndarray, dmean: np.ndarray,
              options: Training,
              scratch: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[int, np.ndarray]:
    """One continuing run of ``length`` steps (see ``kernels.gpomdp.gpomdp_counts``) on
    ``task`` (the compiled task, its ``free_idx`` in row-major order: left so);
    ``options``: the training options (a ``rules.Training``); ``scratch``:
    ``(counts, *chain_buffers(...))``, shared by a piece's chains, the counts all zero: the
    run's counts are added to them. Returns the rewarded steps and the batch sums."""
    counts, cells_buf, rew_buf = scratch
    batch_sums = np.zeros(BATCHES if dvec.shape[0] else 1)
    goals = kernel.gpomdp_counts(
        task._replace(free_idx=task.free_idx.copy()), cum, int(length),
        Training(*(int(x) for x in options[:4]), perturbations(*options.perturb)), float(beta),
        block_length(beta), stream_state(seed, TRAIN, *key), counts,
        (dvec, dmean, batch_sums), (cells_buf, rew_buf))
    return int(goals), batch_sums


def run_chains(piece: tuple) -> list[ChainResult]:
    """``run_chain`` for each ``(key, length)`` of a piece of an estimate's plan (the
    unit of work an executor maps: ``(task, cum, beta, seed, plan, dvec, dmean, options,
    first)``, ``task`` a ``parallel.Shared`` compiled task). The first piece (``first``)
    returns its chains' counts added in chain order, as one result (what the estimate
    would add them to: the same bits, fewer to send back); any other piece one result
    per chain, for the estimate to add in order after the pieces before it."""
    shared, cum, beta, seed, plan, dvec, dmean, options, first = piece
    task = shared.value
    n_agents = task.goal_offsets.shape[1]
    counts = np.zeros((n_agents, N_OBS * N_ACTIONS))
    scratch = (counts, *chain_buffers(n_agents, beta, max(length for _, length in plan)))
    flat = counts.ravel()
    total = np.zeros_like(flat) if first else flat
    out, goals, sums = [], 0, []
    for k, length in plan:
        g, batch_sums = run_chain(task, cum, beta, seed, k, length, dvec, dmean, options,
                                  scratch)
        if first:   # total + 0 is total: the dense add is the sparse one, bit for bit
            total += flat
            goals += g
            sums.append(batch_sums)
        else:
            out.append(ChainResult(*_sparse(flat), g, int(length), batch_sums))
        flat[:] = 0.0
    if first:
        steps = sum(int(length) for _, length in plan)
        out.append(ChainResult(*_sparse(total), goals, steps, np.concatenate(sums)))
    return out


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

    @property
    def rate(self) -> float:
        """Goals per step (what the line search's rate guard compares)."""
        return self.goals / self.steps

    def columns(self) -> dict[str, float]:
        """What the estimate adds to its iteration's history row (a task set's: each
        task's steps per goal; one task's: nothing)."""
        return {}


class GpomdpEstimator:
    """Estimates for one task, discount ``beta`` and run seed; ``tables`` is 1 for a shared
    table, else the number of agents. With an ``executor`` the chains of an estimate of at
    least ``parallel_min`` steps (default ``parallel.PARALLEL_MIN_STEPS``) run on its workers once they are warm (the same numbers as
    without; the compiled task is shared with the workers once, ``executor.share``).
    ``reset_after > 0`` gives up a start after that many steps without the goal,
    ``near_goal > 0`` starts every start at a goal placement with that many agents
    displaced, ``slack > 0`` also rewards all but that many agents on a goal placement,
    ``reward`` names the training reward (``rules.REWARDS``; training options; 0 and
    ``goal``: the contract's run)."""

    def __init__(self, task: Task, beta: float, seed: int, shared: bool = False,
                 chains: int = 1, executor: Executor | None = None, chain_min: int = 1,
                 reset_after: int = 0, near_goal: int = 0, slack: int = 0,
                 reward: str = "goal", parallel_min: int | None = None) -> None:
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
        self.options = Training(int(reset_after), int(near_goal), int(slack),
                                reward_code(reward), task.perturbations.kernel())
        self.parallel_min = parallel_min
        compiled = task.kernel()
        self.compiled = executor.share(compiled) if executor is not None else Shared(compiled)

    def pieces(self, cum: np.ndarray, dvec: np.ndarray, dmean: np.ndarray,
               plan: list[tuple[tuple[int, ...], int]], parts: int) -> list[tuple]:
        """``plan`` cut into ``parts`` pieces, ``run_chains``' items."""
        return [(self.compiled, cum, self.beta, self.seed, part, dvec, dmean, self.options,
                 i == 0) for i, part in enumerate(split(plan, parts))]

    def _on_workers(self, n_steps: int, plan: list, cum: np.ndarray, dvec: np.ndarray,
                    dmean: np.ndarray) -> bool:
        """Whether this estimate's chains go to the executor: long enough to gain, and the
        workers warm (a pool not started starts now, in the background, warming up on a
        one-step chain of this task while the estimates run here)."""
        ex = self.executor
        least = parallel.PARALLEL_MIN_STEPS if self.parallel_min is None else self.parallel_min
        if ex is None or ex.workers <= 1 or len(plan) == 1 or n_steps < least:
            return False
        return ex.ready(warm=(run_chains, self.pieces(cum, dvec, dmean, [((0,), 1)], 1)[0]))

    def warm_up(self, theta: np.ndarray) -> None:
        """Compile (or load from numba's cache) the kernels ``estimate`` calls, here: two
        one-step estimates at ``theta`` (with and without a direction) through
        ``estimate`` itself, so with the argument types training passes. Their chains'
        key, ``(WARMUP,)``, is one no estimate of a run draws; nothing of the estimator
        changes, and the results are thrown away."""
        for direction in (None, np.zeros_like(theta)):
            self.estimate(theta, 1, (WARMUP,), direction)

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
        if self._on_workers(n_steps, plan, cum, dvec, dmean):
            pieces = self.pieces(cum, dvec, dmean, plan, self.executor.workers)
            results = [r for rs in self.executor.map(run_chains, pieces) for r in rs]
        else:
            results = run_chains(self.pieces(cum, dvec, dmean, plan, 1)[0])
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
