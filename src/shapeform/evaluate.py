"""Steps to goal: how many steps a group needs from a random start to form its shape.

An evaluation of ``K`` episodes with seed ``s`` is split into blocks of ``EVAL_BLOCK``
episodes; block ``b`` draws from the stream ``(EVAL, b)`` of ``s`` (``shapeform.seeding``),
so its numbers do not depend on how the blocks are run (in one loop, with a progress bar,
or on several workers). An episode that reaches the step cap is *censored*: it counts
with the cap as its value (so the mean is then a lower bound) and is reported.

Evaluations stream: results are produced a round of blocks at a time and folded into the
statistics, so any episode count runs in constant memory and Ctrl-C stops it between
blocks. Up to ``EXACT_EPISODES`` the raw results are kept and the statistics are exact;
beyond, the mean, std, max and censored count stay exact (running sums) while the median
and p90 come from a histogram with unit bins below ``2**16`` steps and bins of relative
width ``2**(1/1024) - 1`` (0.07 %) above.

Formations that hold (``steps_to_hold``, ``shapeform eval --hold H``): the shape is *held
for H steps* when the configuration is a goal at ``H + 1`` consecutive observation times
``t_G, ..., t_G + H`` (the paper's Problem 3.2 asks ``x^t`` in ``X_G`` for every
``t >= t_G``; ``H`` is the window that is checked). *Steps to a held formation* is that
``t_G``, the step at which the formation that then held first appeared (so ``H = 0`` is
steps to goal, exactly); the episode ends at ``t_G + H``. A formation appearing by the
step cap is followed to its end; an episode with none is censored at the cap. The *share
of first formations that hold* is, over the episodes whose shape appeared at all, the
share whose first formation was the one that held.

Any policy, a trained network say, is measured the same way by ``evaluate_policy``: a
callable from a batch of observations to actions, run on the same blocks, streams,
starts, cap and censoring, into the same statistics (see its docstring).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass

import numpy as np

from shapeform import kernels, parallel
from shapeform.env.observation import observation_table
from shapeform.errors import ShapeformError
from shapeform.kernels.lockstep import Slots, advance, draw_uniforms, start_slots
from shapeform.limits import check_memory
from shapeform.parallel import Executor, split
from shapeform.policy import UNIFORM_CUM, Policy
from shapeform.seeding import EVAL, stream_state
from shapeform.task import Task
from shapeform.vector.instances import check_actions

EVAL_BLOCK = 250
DEFAULT_MAX_STEPS = 10_000_000
EXACT_EPISODES = 1_000_000
"""Up to this many episodes the raw results are kept (8 MB) and every statistic is exact."""
ROUND_BLOCKS = EXACT_EPISODES // EVAL_BLOCK
"""Blocks handed to an executor at once (one round): what bounds an evaluation's memory."""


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
              max_steps: int, seed: int, finals: bool = False, hold: int = 0) -> np.ndarray:
    """Episodes of block ``block``: int64 steps, censored ones as ``-1 - max_steps``; with
    ``finals``, int64[episodes, 1 + n]: each episode's steps, then the agents' padded
    cells where it ended (the corner report); with ``hold > 0`` (not with ``finals``),
    int64[episodes, 2]: each episode's steps to a formation held for ``hold`` steps, then
    the step of its first formation (-1 if none; ``kernels.steps_to_hold``)."""
    out = np.zeros(episodes, dtype=np.int64)
    if hold > 0:
        if finals:
            raise ValueError("finals are recorded by steps to goal only (hold 0)")
        first = np.zeros(episodes, dtype=np.int64)
        kernels.steps_to_hold(task.kernel(), cum, uniform, episodes, max_steps, hold,
                              stream_state(seed, EVAL, block), out, first,
                              task.perturbations.kernel())
        return np.stack([out, first], axis=1)
    pos = np.zeros((episodes if finals else 0, task.n_agents), dtype=np.int64)
    kernels.steps_to_goal(task.kernel(), cum, uniform, episodes, max_steps,
                          stream_state(seed, EVAL, block), out, pos, task.perturbations.kernel())
    return np.concatenate([out[:, None], pos], axis=1) if finals else out


def blocks(episodes: int, first: int = 0, stop: int | None = None) -> list[tuple[int, int]]:
    """``(block index, episodes in it)`` for an evaluation of ``episodes`` episodes (blocks
    ``first`` to ``stop``, default all)."""
    n_blocks = (episodes + EVAL_BLOCK - 1) // EVAL_BLOCK
    stop = n_blocks if stop is None else min(stop, n_blocks)
    return [(b, min(EVAL_BLOCK, episodes - b * EVAL_BLOCK)) for b in range(first, stop)]


def run_blocks(piece: tuple) -> list[np.ndarray]:
    """``run_block`` for each ``(block, episodes)`` of a piece of an evaluation (the unit
    of work an executor maps: ``(task, cum, uniform, blocks, max_steps, seed, finals,
    hold)``)."""
    task, cum, uniform, todo, max_steps, seed, finals, hold = piece
    return [run_block(task, cum, uniform, b, k, max_steps, seed, finals, hold)
            for b, k in todo]


def iter_episode_steps(task: Task, policy: Policy | None, episodes: int, seed: int,
                       max_steps: int = DEFAULT_MAX_STEPS, greedy: bool = False,
                       on_block: Callable[[int], None] | None = None,
                       executor: Executor | None = None,
                       finals: bool = False, hold: int = 0) -> Iterator[np.ndarray]:
    """Raw per-episode results (see ``run_block``) block by block, in order; at most
    ``ROUND_BLOCKS`` blocks are in flight or held at once.

    With an ``executor`` of several workers the first block runs here; the blocks after
    it go to the workers (a round at a time, two pieces per worker) once they hold at
    least ``parallel.PARALLEL_MIN_STEPS`` steps by the blocks so far and the workers are
    warm (a process pool starts in the background; the blocks run here meanwhile).
    ``on_block(k)`` is called after each block (on the workers: each piece of blocks)
    with the number of episodes it ran.
    """
    cum, uniform = policy_arrays(policy, greedy)
    n_blocks = (episodes + EVAL_BLOCK - 1) // EVAL_BLOCK
    pool = executor is not None and executor.workers > 1 and n_blocks > 1

    def done(i: int, result: list[np.ndarray]) -> None:
        if on_block is not None:
            on_block(sum(len(r) for r in result))

    b, steps_here, episodes_here = 0, 0, 0
    while b < n_blocks:
        if pool and episodes_here and _worth_workers(
                steps_here / episodes_here * (episodes - b * EVAL_BLOCK), executor,
                (run_blocks, (task, cum, uniform, [(0, 1)], 1, seed, finals, hold))):
            stop = min(b + ROUND_BLOCKS, n_blocks)
            pieces = split(blocks(episodes, b, stop), 2 * executor.workers)
            results = executor.map(run_blocks, [(task, cum, uniform, p, max_steps, seed,
                                                 finals, hold) for p in pieces],
                                   on_result=done)
            for rs in results:
                yield from rs
            b = stop
            continue
        k = min(EVAL_BLOCK, episodes - b * EVAL_BLOCK)
        raw = run_block(task, cum, uniform, b, k, max_steps, seed, finals, hold)
        steps_here += int(np.abs(raw if raw.ndim == 1 else raw[:, 0]).sum())
        episodes_here += k
        yield raw
        if on_block is not None:
            on_block(k)
        b += 1


def _worth_workers(steps_left: float, executor: Executor, warm: tuple) -> bool:
    """Whether the rest of an evaluation (``steps_left`` steps, as its blocks so far
    suggest) goes to the executor: long enough to gain, the workers warm (a pool not yet
    started starts in the background; the blocks run here meanwhile)."""
    return steps_left >= parallel.PARALLEL_MIN_STEPS and executor.ready(warm=warm)


def episode_steps(task: Task, policy: Policy | None, episodes: int, seed: int,
                  max_steps: int = DEFAULT_MAX_STEPS, greedy: bool = False,
                  on_block: Callable[[int], None] | None = None,
                  executor: Executor | None = None, finals: bool = False) -> np.ndarray:
    """Raw per-episode results (see ``run_block``; with ``finals``, each row also holds
    the episode's final cells), deterministic for ``seed``, all kept: refused (one line
    with the size) if they would not fit in memory."""
    width = 1 + task.n_agents if finals else 1
    check_memory(8.0 * episodes * width, f"the raw results of {episodes:,} episodes")
    parts = list(iter_episode_steps(task, policy, episodes, seed, max_steps, greedy,
                                    on_block, executor, finals))
    if not parts:
        return np.zeros((0, width) if finals else 0, dtype=np.int64)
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
    ``executor``, its blocks on the executor's workers: the same numbers), in constant
    memory (see the module docstring)."""
    start = time.perf_counter()
    stream = iter_episode_steps(task, policy, episodes, seed, max_steps, greedy, on_block,
                                executor)
    return _statistics(stream, episodes, max_steps, start)


def _statistics(stream: Iterator[np.ndarray], episodes: int, max_steps: int,
                start: float) -> StepsToGoal:
    """The statistics of a stream of raw step counts: exact up to ``EXACT_EPISODES``,
    else folded block by block (``RunningSteps``)."""
    if episodes <= EXACT_EPISODES:
        parts = list(stream)
        raw = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
        return summarise(raw, max_steps, time.perf_counter() - start)
    running = RunningSteps()
    for raw in stream:
        running.add(raw)
    return running.summary(max_steps, time.perf_counter() - start)


@dataclass(frozen=True)
class HeldFormations:
    """An evaluation of formations that hold (the module docstring's terms): ``steps``,
    the statistics of steps to a formation held for ``hold`` steps (censored episodes at
    the cap); ``formations``, the episodes whose shape appeared at all; ``first_held``, those
    whose first formation held."""

    hold: int
    steps: StepsToGoal
    formations: int
    first_held: int

    @property
    def share_held(self) -> float:
        """The share of first formations that held for ``hold`` steps (nan: none formed)."""
        return self.first_held / self.formations if self.formations else math.nan

    def as_dict(self) -> dict:
        return {**self.steps.as_dict(), "hold": self.hold, "formations": self.formations,
                "first_held": self.first_held, "share_held": self.share_held}


def steps_to_hold(task: Task, policy: Policy | None, episodes: int, seed: int, hold: int,
                  max_steps: int = DEFAULT_MAX_STEPS, greedy: bool = False,
                  on_block: Callable[[int], None] | None = None,
                  executor: Executor | None = None) -> HeldFormations:
    """Evaluate ``policy`` (None: uniform random) on ``episodes`` random starts until its
    shape is held for ``hold >= 0`` steps (the module docstring; kernel
    ``kernels.steps_to_hold``), in constant memory. With ``hold = 0`` every number is
    ``steps_to_goal``'s (the same kernel), and every formation holds."""
    if hold < 0:
        raise ShapeformError(f"hold must be a whole number >= 0, got {hold}")
    if hold == 0:
        stats = steps_to_goal(task, policy, episodes, seed, max_steps, greedy, on_block,
                              executor)
        formed = stats.episodes - stats.censored
        return HeldFormations(0, stats, formed, formed)
    start = time.perf_counter()
    tally = [0, 0]

    def steps(stream: Iterator[np.ndarray]) -> Iterator[np.ndarray]:
        for raw in stream:
            formed = raw[:, 1] >= 0
            tally[0] += int(formed.sum())
            tally[1] += int((formed & (raw[:, 0] == raw[:, 1])).sum())
            yield raw[:, 0]

    stream = iter_episode_steps(task, policy, episodes, seed, max_steps, greedy, on_block,
                                executor, hold=hold)
    stats = _statistics(steps(stream), episodes, max_steps, start)
    return HeldFormations(hold, stats, tally[0], tally[1])


EXACT_BINS = 2**16
LOG_BINS_PER_OCTAVE = 1024


class RunningSteps:
    """Statistics of raw results folded in block by block, in constant memory: exact
    count, mean, std (Chan's pairwise update), max and censored count; median and p90 from
    a histogram (see the module docstring)."""

    def __init__(self) -> None:
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0
        self.max = 0
        self.censored = 0
        self.counts = np.zeros(EXACT_BINS + 64 * LOG_BINS_PER_OCTAVE, dtype=np.int64)

    def add(self, raw: np.ndarray) -> None:
        if raw.size == 0:
            return
        censored = raw < 0
        steps = np.where(censored, -1 - raw, raw)
        values = steps.astype(np.float64)
        k, mean = values.size, float(values.mean())
        m2 = float(((values - mean) ** 2).sum())
        delta, total = mean - self.mean, self.n + k
        self.mean += delta * k / total
        self.m2 += m2 + delta * delta * self.n * k / total
        self.n = total
        self.max = max(self.max, int(steps.max()))
        self.censored += int(censored.sum())
        np.add.at(self.counts, _bin(steps), 1)

    def quantile(self, q: float) -> float:
        """The value below which a share ``q`` of the results lie (a bin's lower edge)."""
        rank = q * (self.n - 1)
        index = int(np.searchsorted(np.cumsum(self.counts), math.floor(rank) + 1))
        if index < EXACT_BINS:
            return float(index)
        return float(2.0 ** (16 + (index - EXACT_BINS) / LOG_BINS_PER_OCTAVE))

    def summary(self, max_steps: int, seconds: float) -> StepsToGoal:
        std = math.sqrt(self.m2 / (self.n - 1)) if self.n > 1 else 0.0
        return StepsToGoal(mean=self.mean, median=self.quantile(0.5), std=std,
                           sem=std / math.sqrt(self.n) if self.n > 1 else 0.0,
                           p90=self.quantile(0.9), max=self.max, episodes=self.n,
                           censored=self.censored, max_steps=max_steps, seconds=seconds)


def _bin(steps: np.ndarray) -> np.ndarray:
    """The histogram bin of each step count (unit bins, then logarithmic ones)."""
    out = steps.astype(np.int64).copy()
    big = steps >= EXACT_BINS
    if big.any():
        octaves = np.log2(steps[big].astype(np.float64)) - 16
        out[big] = EXACT_BINS + np.floor(octaves * LOG_BINS_PER_OCTAVE).astype(np.int64)
    return out


ROUND_SLOTS = 4096
"""Blocks evaluate_policy steps in lockstep at once (a round): its batches hold up to this
many episodes' agents."""


def evaluate_policy(task: Task, act: Callable, episodes: int, seed: int,
                    max_steps: int = DEFAULT_MAX_STEPS, observation: str = "code",
                    uniforms: bool = False,
                    on_block: Callable[[int], None] | None = None) -> StepsToGoal:
    """Steps to goal of any policy ``act``, measured exactly as ``steps_to_goal`` measures
    a table: the same blocks of ``EVAL_BLOCK`` episodes, each from the stream ``(EVAL, b)``
    of ``seed``, the same random starts, 0 steps for a start that already is a goal, the
    cap ``max_steps`` with censored episodes counted at it, the same statistics.

    The blocks run side by side (``kernels.lockstep``; up to ``ROUND_SLOTS`` at once), one
    episode of each at a time. Each step ``act`` gets one batch: ``observations``, a row
    for each agent of each episode under way (row ``j * n + i`` is agent ``i`` of the
    ``j``-th of them, the order of ``SharedPolicyVectorEnv``), in the form
    ``observation`` names (``"code"``: int64 codes; ``"view"``: int8[3, 3]; ``"onehot"``:
    float32[24], as the environments give them), and returns one action per row (any
    integer array-like of that many values, a CPU tensor too). With ``uniforms``, it is
    called as ``act(observations, uniforms)``, ``uniforms`` a float64 per row: the draws
    ``steps_to_goal`` makes for those agents' actions. A table's sampling from them (the
    first action whose cumulative probability exceeds the draw) gives, draw for draw,
    ``steps_to_goal``'s numbers for that seed; a policy that ignores them still starts its
    episodes where a table's start as long as its episodes last as long (the draws are
    made either way). A bad action is refused (``ShapeformError``, naming it).
    """
    start = time.perf_counter()
    table = observation_table(observation)
    todo = blocks(episodes)
    stream = (raw for r in range(0, len(todo), ROUND_SLOTS)
              for raw in _lockstep_round(task, act, todo[r:r + ROUND_SLOTS], seed, max_steps,
                                         table, uniforms, on_block))
    return _statistics(stream, episodes, max_steps, start)


def _lockstep_round(task: Task, act: Callable, todo: list[tuple[int, int]], seed: int,
                    max_steps: int, table: np.ndarray | None, uniforms: bool,
                    on_block: Callable[[int], None] | None) -> list[np.ndarray]:
    """The raw results of the blocks ``todo``, stepped side by side, in block order."""
    g, n = len(todo), task.n_agents
    slots = Slots(np.tile(task.grid0, (g, 1)), np.full((g, n), -1, dtype=np.int64),
                  np.tile(task.free_idx, (g, 1)),
                  np.array([stream_state(seed, EVAL, b)[0] for b, _ in todo], dtype=np.uint64),
                  np.zeros(g, dtype=np.int64), np.zeros(g, dtype=np.int64),
                  np.array([k for _, k in todo], dtype=np.int64), np.zeros(g, dtype=np.bool_),
                  np.zeros((g, EVAL_BLOCK), dtype=np.int64), np.zeros((g, n), dtype=np.int64))
    kernel_task, arrays = tuple(task.kernel()), tuple(slots)
    perturb = tuple(task.perturbations.kernel())
    obs = np.zeros((g, n), dtype=np.int64)
    draws = np.zeros((g, n), dtype=np.float64)
    actions = np.zeros((g, n), dtype=np.int64)
    start_slots(kernel_task, arrays, obs)
    finished = ~slots.active
    while True:
        if on_block is not None:
            for s in np.flatnonzero(~slots.active & ~finished):
                on_block(int(slots.sizes[s]))
        finished = ~slots.active
        live = np.flatnonzero(slots.active)
        if live.size == 0:
            break
        draw_uniforms(kernel_task, arrays, draws, obs, perturb)
        codes = obs[live].reshape(-1)
        batch = codes if table is None else table[codes]
        chosen = act(batch, draws[live].reshape(-1)) if uniforms else act(batch)
        actions[live] = _checked_actions(chosen, live.size, n)
        advance(kernel_task, arrays, actions, max_steps, obs, perturb)
    return [slots.results[s, :k] for s, (_, k) in enumerate(todo)]


def _checked_actions(chosen, episodes: int, n: int) -> np.ndarray:
    """A policy's actions for ``episodes`` episodes of ``n`` agents, as int64[episodes, n],
    or a ``ShapeformError`` naming the first bad one."""
    array = np.asarray(chosen)
    if array.size != episodes * n:
        raise ShapeformError(f"the policy gave {array.size} actions for a batch of "
                             f"{episodes * n} observations (one action for each)")
    return check_actions(array.reshape(episodes, n), episodes, n)


def table_act(policy: Policy | None, n_agents: int, greedy: bool = False) -> Callable:
    """A table (``None``: the uniform policy) as ``evaluate_policy`` calls a policy with
    ``uniforms=True``: ``act(codes, uniforms)`` samples each row's action from its agent's
    cumulative row as the kernels do, so ``evaluate_policy(task, table_act(policy, n),
    ..., uniforms=True)`` is ``steps_to_goal(task, policy, ...)`` draw for draw (under
    sensor errors only for a table that reads: the uniform policy's kernel run draws no
    reading, the lockstep blocks always hand one out)."""
    cum, uniform = policy_arrays(policy, greedy)
    agent = np.zeros(1, dtype=np.int64) if cum.shape[0] == 1 else np.arange(n_agents)

    def act(codes: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
        tables = np.resize(agent, codes.shape[0])
        rows = cum[tables, 0 if uniform else codes, :-1]
        return (uniforms[:, None] >= rows).sum(axis=1)

    return act
