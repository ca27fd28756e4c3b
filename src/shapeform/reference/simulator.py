"""Plain-Python twins of the kernels: slow, obvious, and the contract's reading.

Two layers:

- The *contract* functions (``observe``, ``step``, ``is_goal``, ``random_start``) work on a
  ``World``, a ``Shape`` and positions as ``(row, col)`` tuples, exactly as
  ``../shared/spec/SEMANTICS.md`` states them. The Dec-POMDP model is generated from them.
- The *twins* (``steps_to_goal``, ``continuing_run``, ``record_episode``) repeat the
  kernels of ``shapeform.kernels`` on the same ``Task`` arrays, drawing the same SplitMix64
  numbers in the same order, so the tests can require identical results.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from shapeform.task import AGENT, BLOCKED, EMPTY, MOVES, NEIGHBOURS, Task
from shapeform.world import Shape, World

Cell = tuple[int, int]
_MASK = (1 << 64) - 1


class SplitMix64:
    """The kernels' random stream (Steele, Lea & Flood 2014), in Python integers."""

    def __init__(self, state: int) -> None:
        self.state = int(state) & _MASK

    def next_u64(self) -> int:
        self.state = (self.state + 0x9E3779B97F4A7C15) & _MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        return z ^ (z >> 31)

    def uniform01(self) -> float:
        return (self.next_u64() >> 11) * 2.0**-53


# --- the contract ----------------------------------------------------------------------

def cell_content(world: World, positions: Sequence[Cell], cell: Cell) -> int:
    """0 empty, 1 another agent, 2 blocked (outside the grid or an obstacle)."""
    if not world.is_free(*cell):
        return BLOCKED
    return AGENT if cell in positions else EMPTY


def observe(world: World, positions: Sequence[Cell]) -> list[int]:
    """Each agent's observation code ``sum_k c_k 3**k`` over NW, N, NE, E, SE, S, SW, W."""
    codes = []
    for r, c in positions:
        codes.append(sum(cell_content(world, positions, (r + dr, c + dc)) * 3**k
                         for k, (dr, dc) in enumerate(NEIGHBOURS)))
    return codes


def decode(code: int) -> list[int]:
    """The 8 cell contents an observation code stands for (inverse of ``observe``)."""
    return [(code // 3**k) % 3 for k in range(8)]


def step(world: World, positions: Sequence[Cell], actions: Sequence[int]) -> list[Cell]:
    """One time step: the actions carried out one agent at a time in agent order; an agent
    moves iff its target cell is inside the grid, free and unoccupied at that moment."""
    current = list(positions)
    for i, a in enumerate(actions):
        dr, dc = MOVES[a]
        target = (current[i][0] + dr, current[i][1] + dc)
        if a != 4 and world.is_free(*target) and target not in current:
            current[i] = target
    return current


def is_goal(world: World, shape: Shape, positions: Sequence[Cell], symmetric: bool = False) -> bool:
    """True if the occupied cells equal ``S + d`` for a variant ``S`` of the shape and some
    translation ``d`` that puts ``S + d`` on free cells inside the grid.

    The one goal test of the contract: the kernels' anchor test is held equal to it, and
    the PettingZoo environment calls it. Brute force over the translations that could
    work: ``S + d`` must cover the occupied cells, so ``d`` carries ``S``'s first cell
    onto one of them, and only those ``n`` translations per variant are tried."""
    occupied = set(positions)
    for cells in shape.variants(symmetric):
        r0, c0 = cells[0]
        for r, c in occupied:
            moved = {(x + r - r0, y + c - c0) for x, y in cells}
            if moved == occupied and all(world.is_free(*x) for x in moved):
                return True
    return False


# --- twins of the kernels --------------------------------------------------------------

def _draw_world(task: Task, rng: SplitMix64) -> int:
    """Twin of ``kernels.simulator.draw_world``: one draw on a set of several worlds."""
    k = len(task.bounds) - 1
    return int(rng.uniform01() * k) if k > 1 else 0


def _random_start(task: Task, grid: list[int], pos: list[int], free: list[int],
                  rng: SplitMix64) -> None:
    """Clear the agents, pick the world (one draw, on a set of several), then a partial
    Fisher-Yates shuffle of that world's free cells (``kernels.simulator.random_start_in``)."""
    for p in pos:
        if p >= 0:
            grid[p] = EMPTY
    w = _draw_world(task, rng)
    lo, hi = int(task.bounds[w]), int(task.bounds[w + 1])
    m = hi - lo
    for i in range(len(pos)):
        j = i + int(rng.uniform01() * (m - i))
        free[lo + i], free[lo + j] = free[lo + j], free[lo + i]
        pos[i] = free[lo + i]
        grid[pos[i]] = AGENT


def _near_goal_start(task: Task, grid: list[int], pos: list[int], free: list[int],
                     rng: SplitMix64, displaced: int) -> None:
    """Twin of ``kernels.simulator.near_goal_start``: a goal placement of a random world,
    then ``displaced`` random agents moved, one by one, to random empty free cells."""
    for p in pos:
        if p >= 0:
            grid[p] = EMPTY
    w = _draw_world(task, rng)
    lo, hi = int(task.pbounds[w]), int(task.pbounds[w + 1])
    placement = task.placements[lo + int(rng.uniform01() * (hi - lo))]
    n = len(pos)
    pos[:] = [int(c) for c in placement]
    for p in pos:
        grid[p] = AGENT
    d = min(displaced, n)
    for i in range(d):
        j = i + int(rng.uniform01() * (n - i))
        pos[i], pos[j] = pos[j], pos[i]
    for i in range(d):
        grid[pos[i]] = EMPTY
    f0, m = int(task.bounds[w]), int(task.bounds[w + 1] - task.bounds[w])
    for i in range(d):
        cell = free[f0 + int(rng.uniform01() * m)]
        while grid[cell] != EMPTY:
            cell = free[f0 + int(rng.uniform01() * m)]
        pos[i] = cell
        grid[cell] = AGENT


def _training_start(task: Task, grid: list[int], pos: list[int], free: list[int],
                    rng: SplitMix64, near_goal: int) -> None:
    """Twin of ``kernels.simulator.training_start``."""
    if near_goal > 0:
        _near_goal_start(task, grid, pos, free, rng, near_goal)
    else:
        _random_start(task, grid, pos, free, rng)


def _training_goal(task: Task, grid: list[int], pos: list[int], slack: int) -> bool:
    """Twin of the kernels' goal test in the training run: ``is_goal``, or with
    ``slack > 0`` ``near_shape``."""
    if slack <= 0:
        return _is_goal(task, grid, pos)
    return any(sum(grid[int(c)] != AGENT for c in cells) <= slack for cells in task.placements)


def _observe(task: Task, grid: list[int], p: int) -> int:
    return sum(grid[p + int(task.nbr[k])] * 3**k for k in range(8))


def _sample(row: np.ndarray, u: float) -> int:
    a = 0
    while a < 4 and u >= row[a]:
        a += 1
    return a


def _choose(task: Task, grid: list[int], pos: list[int], cum: np.ndarray, uniform: bool,
            rng: SplitMix64) -> tuple[list[int], list[int]]:
    obs, actions = [0] * len(pos), []
    for i, p in enumerate(pos):
        u = rng.uniform01()
        if uniform:
            actions.append(_sample(cum[0, 0], u))
        else:
            obs[i] = _observe(task, grid, p)
            table = 0 if cum.shape[0] == 1 else i
            actions.append(_sample(cum[table, obs[i]], u))
    return obs, actions


def _apply(task: Task, grid: list[int], pos: list[int], actions: list[int]) -> None:
    for i, a in enumerate(actions):
        if a == 4:
            continue
        q = pos[i] + int(task.moves[a])
        if grid[q] == EMPTY:
            grid[pos[i]] = EMPTY
            grid[q] = AGENT
            pos[i] = q


def _is_goal(task: Task, grid: list[int], pos: list[int]) -> bool:
    """The kernel's anchor test (see ``shapeform.task``), in Python; the tests hold the
    kernel's version equal to the brute-force ``is_goal``."""
    first = min(pos)
    r, c = task.to_cell(first)
    for offsets, (ac, w, h) in zip(task.goal_offsets.tolist(), task.goal_info.tolist()):
        if c - ac < 0 or c - ac + w > task.world.width or r + h > task.world.height:
            continue
        if all(grid[first + off] == AGENT for off in offsets):
            return True
    return False


def steps_to_goal(task: Task, cum: np.ndarray, uniform: bool, episodes: int, max_steps: int,
                  state: int) -> tuple[list[int], list[list[int]], int]:
    """Twin of ``kernels.steps_to_goal``: the per-episode counts (censored ones stored as
    ``-1 - max_steps``), each episode's final padded cells, and the final random state."""
    rng = SplitMix64(state)
    grid = [int(x) for x in task.grid0]
    free = [int(x) for x in task.free_idx]
    pos = [-1] * task.n_agents
    out, finals = [], []
    for _ in range(episodes):
        _random_start(task, grid, pos, free, rng)
        t = 0
        done = _is_goal(task, grid, pos)
        while not done and t < max_steps:
            _, actions = _choose(task, grid, pos, cum, uniform, rng)
            _apply(task, grid, pos, actions)
            t += 1
            done = _is_goal(task, grid, pos)
        out.append(t if done else -1 - t)
        finals.append(list(pos))
    return out, finals, rng.state


def continuing_run(task: Task, cum: np.ndarray, uniform: bool, n_steps: int,
                   state: int, reset_after: int = 0,
                   near_goal: int = 0,
                   slack: int = 0) -> tuple[list[list[int]], list[int], int]:
    """Twin of ``kernels.continuing_run`` with recording: ``(cells, rewards, final state)``
    where ``cells[t][i] = 5 y + u``; ``reset_after > 0`` gives up a start after that many
    steps without the goal; ``near_goal > 0`` starts near the goal; ``slack > 0`` also
    rewards the intermediate goal."""
    rng = SplitMix64(state)
    grid = [int(x) for x in task.grid0]
    free = [int(x) for x in task.free_idx]
    pos = [-1] * task.n_agents
    _training_start(task, grid, pos, free, rng, near_goal)
    cells, rewards = [], []
    since = 0
    for _ in range(n_steps):
        obs, actions = _choose(task, grid, pos, cum, uniform, rng)
        _apply(task, grid, pos, actions)
        since += 1
        reached = _training_goal(task, grid, pos, slack)
        cells.append([5 * y + u for y, u in zip(obs, actions)])
        rewards.append(int(reached))
        if reached or since == reset_after:
            _training_start(task, grid, pos, free, rng, near_goal)
            since = 0
    return cells, rewards, rng.state


def record_episode(task: Task, cum: np.ndarray, uniform: bool, max_steps: int,
                   state: int, actions_out: list[list[int]] | None = None
                   ) -> tuple[list[list[Cell]], int]:
    """Twin of ``kernels.record_episode``: the positions after each step, as cells.
    ``actions_out``, if given, receives each step's actions in agent order (the kernel
    records positions only)."""
    rng = SplitMix64(state)
    grid = [int(x) for x in task.grid0]
    free = [int(x) for x in task.free_idx]
    pos = [-1] * task.n_agents
    _random_start(task, grid, pos, free, rng)
    frames = [[task.to_cell(p) for p in pos]]
    t = 0
    while t < max_steps and not _is_goal(task, grid, pos):
        _, actions = _choose(task, grid, pos, cum, uniform, rng)
        if actions_out is not None:
            actions_out.append(list(actions))
        _apply(task, grid, pos, actions)
        t += 1
        frames.append([task.to_cell(p) for p in pos])
    return frames, rng.state
