"""Plain-Python twins of the kernels: slow, obvious, and the contract's reading.

Two layers:

- The *contract* functions (``observe``, ``step``, ``is_goal``) work on a ``World``, a
  ``Shape`` and positions as ``(row, col)`` tuples, exactly as
  ``../shared/spec/SEMANTICS.md`` states them. The Dec-POMDP model is generated from them,
  and ``is_goal`` (brute force over translations) is the oracle of the kernels' anchor
  test (``kernels.rules.is_goal``).
- The *runs* (``steps_to_goal``, ``continuing_run``, ``record_episode``) are a second
  derivation of the kernels' rollouts: they move agents on cells with the contract's
  ``observe``, ``step`` and ``is_goal`` (not the kernels' padded arrays), and draw the same
  SplitMix64 numbers in the same order (the starts as the documented partial shuffles of
  the free-cell list), so the tests can require identical results.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shapeform.perturbations import Perturbations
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


# --- perturbations: the contract's step and observation under noise ---------------------

def senses(noise: Perturbations) -> bool:
    return noise.sensor_miss > 0 or noise.sensor_ghost > 0 or noise.wall_miss > 0


def acts(noise: Perturbations) -> bool:
    return noise.slip > 0 or noise.activation < 1 or noise.stall > 0


def read(world: World, positions: Sequence[Cell], i: int, noise: Perturbations,
         rng: SplitMix64) -> int:
    """Agent ``i``'s observation code as its sensor reads it: with sensor errors on, two
    64-bit draws give a 16-bit number per cell in observation order (the first draw's
    lowest 16 bits for NW, ...); an agent is missed (read empty) if its number is below
    ``sensor_miss * 2**16`` (rounded), an empty cell holds a ghost below
    ``sensor_ghost * 2**16``, a blocked cell is read empty below ``wall_miss * 2**16``."""
    if not senses(noise):
        return observe(world, positions)[i]
    below = {EMPTY: int(noise.sensor_ghost * 65536 + 0.5),
             AGENT: int(noise.sensor_miss * 65536 + 0.5),
             BLOCKED: int(noise.wall_miss * 65536 + 0.5)}
    misread = {EMPTY: AGENT, AGENT: EMPTY, BLOCKED: EMPTY}
    bits = rng.next_u64() | rng.next_u64() << 64
    r, c = positions[i]
    code = 0
    for k, (dr, dc) in enumerate(NEIGHBOURS):
        content = cell_content(world, positions, (r + dr, c + dc))
        number = (bits >> (16 * k)) & 0xFFFF
        code += (misread[content] if number < below[content] else content) * 3**k
    return code


def fields(noise: Perturbations) -> bool:
    """Step 2 cuts its tests from one draw an agent: two or more of stalls, activation and
    slips on."""
    return (noise.stall > 0) + (noise.activation < 1) + (noise.slip > 0) >= 2


def executed(actions: Sequence[int], frozen: list[int], noise: Perturbations,
             rng: SplitMix64) -> list[int]:
    """The actions the agents carry out, agent after agent: a frozen agent waits and counts
    down; else it may freeze (below ``stall``: frozen for ``stall_steps`` steps, this one
    included), then sit the step out (at or above ``activation``), then, for a move, slip
    (below ``slip``). With one of these on, each test that is on is one draw, taken only
    when the agent gets to it. With two or more (``fields``), every agent draws one 64-bit
    number and the tests are its 21-bit fields, lowest first: stall, activation, slip, each
    against its probability times ``2**21``, rounded up."""
    if not acts(noise):
        return list(actions)
    if fields(noise):
        return _executed_fields(actions, frozen, noise, rng)
    out = []
    for i, a in enumerate(actions):
        if frozen[i] > 0:
            frozen[i] -= 1
            a = 4
        elif noise.stall > 0 and rng.uniform01() < noise.stall:
            frozen[i] = noise.stall_steps - 1
            a = 4
        elif noise.activation < 1 and rng.uniform01() >= noise.activation:
            a = 4  # the agent sits this step out
        elif a != 4 and noise.slip > 0 and rng.uniform01() < noise.slip:
            a = 4  # the move slips
        out.append(a)
    return out


def _executed_fields(actions: Sequence[int], frozen: list[int], noise: Perturbations,
                     rng: SplitMix64) -> list[int]:
    """``executed`` with the tests cut from one draw an agent."""
    stall, act, slip = (math.ceil(p * 2**21) for p in (noise.stall, noise.activation, noise.slip))
    out = []
    for i, a in enumerate(actions):
        x = rng.next_u64()
        stall_test, act_test, slip_test = ((x >> (21 * k)) & (2**21 - 1) for k in range(3))
        if frozen[i] > 0:
            frozen[i] -= 1
            a = 4
        elif stall_test < stall:
            frozen[i] = noise.stall_steps - 1
            a = 4
        elif act_test >= act or slip_test < slip:
            a = 4  # it sits the step out, or its move slips (a stay stays)
        out.append(a)
    return out


# --- the runs: a second derivation of the kernels' rollouts ---------------------------

class _Run:
    """One run's state in the contract's terms: the agents' cells, the free-cell list (in
    the order the random starts have shuffled it; row-major at first, world after world
    on a world set) and the stream."""

    def __init__(self, task: Task, state: int, free: Sequence[int] | None = None) -> None:
        self.task = task
        self.rng = SplitMix64(state)
        flats = task.free_idx if free is None else free
        self.free = [task.to_cell(int(p)) for p in flats]
        self.cells: list[Cell] = []
        self.variants = task.shape.variants(task.symmetric)
        self.noise = task.perturbations
        self.frozen = [0] * task.n_agents

    def draw_world(self) -> int:
        """One draw ``floor(u K)`` on a set of ``K > 1`` worlds, else world 0, no draw."""
        k = len(self.task.bounds) - 1
        return int(self.rng.uniform01() * k) if k > 1 else 0

    def random_start(self) -> None:
        """The world, then the first ``n`` cells of a partial Fisher-Yates shuffle of its
        free cells (SEMANTICS.md: distinct uniform cells, in random order)."""
        w = self.draw_world()
        lo, hi = int(self.task.bounds[w]), int(self.task.bounds[w + 1])
        free, m = self.free, hi - lo
        for i in range(self.task.n_agents):
            j = i + int(self.rng.uniform01() * (m - i))
            free[lo + i], free[lo + j] = free[lo + j], free[lo + i]
        self.cells = free[lo:lo + self.task.n_agents]
        self.frozen[:] = [0] * self.task.n_agents

    def near_goal_start(self, displaced: int) -> None:
        """A goal placement of a random world, then ``displaced`` agents, chosen by a partial
        shuffle, moved one by one to random free cells of that world no agent holds."""
        task, rng = self.task, self.rng
        w = self.draw_world()
        lo, hi = int(task.pbounds[w]), int(task.pbounds[w + 1])
        row = task.placements[lo + int(rng.uniform01() * (hi - lo))]
        cells = [task.to_cell(int(p)) for p in row]
        n, d = len(cells), min(displaced, len(cells))
        for i in range(d):
            j = i + int(rng.uniform01() * (n - i))
            cells[i], cells[j] = cells[j], cells[i]
        f0, m = int(task.bounds[w]), int(task.bounds[w + 1] - task.bounds[w])
        for i in range(d):
            held = set(cells[:i]) | set(cells[d:])
            cell = self.free[f0 + int(rng.uniform01() * m)]
            while cell in held:
                cell = self.free[f0 + int(rng.uniform01() * m)]
            cells[i] = cell
        self.cells = cells
        self.frozen[:] = [0] * self.task.n_agents

    def training_start(self, near_goal: int) -> None:
        if near_goal > 0:
            self.near_goal_start(near_goal)
        else:
            self.random_start()

    def formed(self) -> bool:
        """The contract's goal test."""
        return is_goal(self.task.world, self.task.shape, self.cells, self.task.symmetric)

    def rewarded(self, slack: int) -> bool:
        """The training run's reward: the goal, or with ``slack > 0`` all but ``slack``
        agents on the cells of one goal placement."""
        if slack <= 0:
            return self.formed()
        held = set(self.cells)
        return any(sum(self.task.to_cell(int(c)) not in held for c in row) <= slack
                   for row in self.task.placements)

    def read(self, i: int) -> int:
        """Agent ``i``'s observation as its sensor reads it (``read``)."""
        return read(self.task.world, self.cells, i, self.noise, self.rng)

    def choose(self, cum: np.ndarray, uniform: bool) -> tuple[list[int], list[int]]:
        """Every agent's observation code (0 for the uniform policy, which reads none) and
        action, agent after agent: its reading, then one draw through its table's
        cumulative row."""
        codes, actions = [], []
        for i in range(len(self.cells)):
            y = 0 if uniform else self.read(i)
            codes.append(y)
            u = self.rng.uniform01()
            row = cum[0, 0] if uniform else cum[0 if cum.shape[0] == 1 else i, y]
            a = 0
            while a < 4 and u >= row[a]:
                a += 1
            actions.append(a)
        return codes, actions

    def step(self, actions: Sequence[int]) -> None:
        """The contract's step of the actions the agents carry out (``executed``)."""
        done = executed(actions, self.frozen, self.noise, self.rng)
        self.cells = step(self.task.world, self.cells, done)

    def flats(self) -> list[int]:
        return [self.task.to_flat(c) for c in self.cells]


def steps_to_goal(task: Task, cum: np.ndarray, uniform: bool, episodes: int, max_steps: int,
                  state: int) -> tuple[list[int], list[list[int]], int]:
    """The reading of ``kernels.steps_to_goal``: the per-episode counts (censored ones
    stored as ``-1 - max_steps``), each episode's final padded cells, and the final random
    state."""
    run = _Run(task, state)
    out, finals = [], []
    for _ in range(episodes):
        run.random_start()
        t = 0
        done = run.formed()
        while not done and t < max_steps:
            run.step(run.choose(cum, uniform)[1])
            t += 1
            done = run.formed()
        out.append(t if done else -1 - t)
        finals.append(run.flats())
    return out, finals, run.rng.state


def steps_to_hold(task: Task, cum: np.ndarray, uniform: bool, episodes: int, max_steps: int,
                  hold: int, state: int) -> tuple[list[int], list[int], int]:
    """The reading of ``kernels.steps_to_hold``: ``(steps, firsts, final state)``. Each
    episode records whether the configuration is a goal at every observation time; the
    shape is held at ``t_G`` once the times ``t_G .. t_G + hold`` are all goals (the first
    such window found, checked at every time, starts where its run of goals began), and
    ``steps[e] = t_G``. The episode stops there, or, censored (``-1 - max_steps``), at the
    first time ``>= max_steps`` that is not a goal (no later run can start by the cap).
    ``firsts[e]``: the first time that is a goal (-1 if none)."""
    run = _Run(task, state)
    out, firsts = [], []
    for _ in range(episodes):
        run.random_start()
        formed = [run.formed()]
        while True:
            t = len(formed) - 1
            if t >= hold and all(formed[t - hold:]):
                out.append(t - hold)
                break
            if t >= max_steps and not formed[t]:
                out.append(-1 - max_steps)
                break
            run.step(run.choose(cum, uniform)[1])
            formed.append(run.formed())
        firsts.append(formed.index(True) if True in formed else -1)
    return out, firsts, run.rng.state


def continuing_run(task: Task, cum: np.ndarray, uniform: bool, n_steps: int,
                   state: int, reset_after: int = 0,
                   near_goal: int = 0,
                   slack: int = 0, reward: str = "goal"
                   ) -> tuple[list[list[int]], list[int], int]:
    """The reading of ``kernels.continuing_run`` with recording: ``(cells, rewards, final
    state)`` where ``cells[t][i] = 5 y + u``; ``reset_after > 0`` gives up a start after
    that many steps without the goal; ``near_goal > 0`` starts near the goal; ``slack > 0``
    also rewards the intermediate goal. ``reward="per-step"``: the group stays where it is
    after a rewarded step, and a fresh start comes every ``reset_after`` steps of a start
    (never with 0), whatever it reached."""
    per_step = reward == "per-step"
    run = _Run(task, state)
    run.training_start(near_goal)
    cells, rewards = [], []
    since = 0
    for _ in range(n_steps):
        obs, actions = run.choose(cum, uniform)
        run.step(actions)
        since += 1
        reached = run.rewarded(slack)
        cells.append([5 * y + u for y, u in zip(obs, actions)])
        rewards.append(int(reached))
        if (since == reset_after) if per_step else (reached or since == reset_after):
            run.training_start(near_goal)
            since = 0
    return cells, rewards, run.rng.state


def record_episode(task: Task, cum: np.ndarray, uniform: bool, max_steps: int,
                   state: int, actions_out: list[list[int]] | None = None
                   ) -> tuple[list[list[Cell]], int]:
    """The reading of ``kernels.record_episode``: the positions after each step, as cells.
    ``actions_out``, if given, receives each step's actions in agent order (the kernel's
    ``act_out``)."""
    run = _Run(task, state)
    run.random_start()
    frames = [list(run.cells)]
    t = 0
    while t < max_steps and not run.formed():
        actions = run.choose(cum, uniform)[1]
        if actions_out is not None:
            actions_out.append(list(actions))
        run.step(actions)
        t += 1
        frames.append(list(run.cells))
    return frames, run.rng.state
