"""The plain-Python twin of ``shapeform.kernels.continuous``: continuous execution on the
world's cells, in Python floats.

A second reading of the model of ``shapeform.continuous``: robots are ``[x, y]`` lists, the
walls are read from the ``World`` (``World.is_free``), a robot's view from the contract's
neighbour order (``task.NEIGHBOURS``), and the goal through the contract's brute-force
``reference.is_goal`` on the robots' cells. It draws the same SplitMix64 numbers in the
same order as the kernel (the start as the grid's partial shuffle of the free cells, an
action draw per robot and period, two draws per robot and integration step when
``sigma > 0``), so a seeded run gives the same trajectory, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from shapeform.reference.simulator import SplitMix64, is_goal
from shapeform.task import MOVES, NEIGHBOURS, Task

Cell = tuple[int, int]


class Robots:
    """One run: the task, the model's numbers, the stream and the robots' positions."""

    def __init__(self, task: Task, cum: np.ndarray, uniform: bool, model, state: int) -> None:
        self.task, self.world, self.cum, self.uniform = task, task.world, cum, uniform
        self.model = model
        self.rng = SplitMix64(state)
        self.free = list(task.world.free_cells())
        self.pos: list[list[float]] = []
        self.trace: list[list[tuple[float, float]]] = []

    # --- geometry ----------------------------------------------------------------------

    @staticmethod
    def cell(p: list[float]) -> Cell:
        return (math.floor(p[1]), math.floor(p[0]))

    def wall_free(self, x: float, y: float) -> bool:
        """The disc at ``(x, y)`` inside the box and off every blocked cell."""
        radius, world = self.model.radius, self.world
        if x < radius or x > world.width - radius or y < radius or y > world.height - radius:
            return False
        r, c = math.floor(y), math.floor(x)
        for row in (r - 1, r, r + 1):
            for col in (c - 1, c, c + 1):
                if world.is_free(row, col):
                    continue
                qx = min(max(x, col), col + 1.0)
                qy = min(max(y, row), row + 1.0)
                if (x - qx) * (x - qx) + (y - qy) * (y - qy) < radius * radius:
                    return False
        return True

    def robot_free(self, i: int, x: float, y: float) -> bool:
        gap2 = 4.0 * self.model.radius * self.model.radius
        return all((x - p[0]) * (x - p[0]) + (y - p[1]) * (y - p[1]) >= gap2
                   for j, p in enumerate(self.pos) if j != i)

    # --- the lattice controller ---------------------------------------------------------

    def content(self, i: int, cell: Cell) -> int:
        """What robot ``i`` reads of ``cell``: 2 blocked, 1 a robot within sensing range
        has its centre there, else 0."""
        if not self.world.is_free(*cell):
            return 2
        me = self.pos[i]
        sensing2 = self.model.sensing * self.model.sensing
        for j, p in enumerate(self.pos):
            dx, dy = p[0] - me[0], p[1] - me[1]
            if j != i and self.cell(p) == cell and dx * dx + dy * dy < sensing2:
                return 1
        return 0

    def choose(self) -> tuple[list[Cell], list[Cell], list[bool]]:
        """Each robot's lattice cell, target cell, and whether it moves into a cell its
        view reads empty."""
        homes = [self.cell(p) for p in self.pos]
        targets, clear = [], []
        for i, (r, c) in enumerate(homes):
            code = sum(self.content(i, (r + dr, c + dc)) * 3**k
                       for k, (dr, dc) in enumerate(NEIGHBOURS))
            u = self.rng.uniform01()
            table = 0 if self.uniform or self.cum.shape[0] == 1 else i
            row = self.cum[table, 0 if self.uniform else code]
            a = sum(int(u >= row[b]) for b in range(4))
            target = (r + MOVES[a][0], c + MOVES[a][1])
            targets.append(target if self.world.is_free(*target) else (r, c))
            clear.append(a < 4 and self.content(i, target) == 0)
        return homes, targets, clear

    def normals(self) -> tuple[float, float]:
        u1 = 1.0 - self.rng.uniform01()
        u2 = self.rng.uniform01()
        rad = math.sqrt(-2.0 * math.log(u1))
        return rad * math.cos(2.0 * math.pi * u2), rad * math.sin(2.0 * math.pi * u2)

    def drive(self, i: int, aim: Cell) -> bool:
        """One integration step of robot ``i`` towards ``aim``'s centre; True if another
        robot was in the way of the full step."""
        m = self.model
        dt = m.period / m.substeps
        x, y = self.pos[i]
        dx, dy = aim[1] + 0.5 - x, aim[0] + 0.5 - y
        dist = math.sqrt(dx * dx + dy * dy)
        if dist > dt:
            dx, dy = dx * (dt / dist), dy * (dt / dist)
        if m.sigma > 0.0:
            zx, zy = self.normals()
            dx += m.sigma * math.sqrt(dt) * zx
            dy += m.sigma * math.sqrt(dt) * zy
            length = math.sqrt(dx * dx + dy * dy)
            if length > dt:
                dx, dy = dx * (dt / length), dy * (dt / length)
        hit = not self.robot_free(i, x + dx, y + dy)
        if not hit and self.wall_free(x + dx, y + dy):
            self.pos[i] = [x + dx, y + dy]
            return False
        lo, hi = 0.0, 1.0
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            if self.robot_free(i, x + mid * dx, y + mid * dy) and \
                    self.wall_free(x + mid * dx, y + mid * dy):
                lo = mid
            else:
                hi = mid
        if lo > 0.0:
            self.pos[i] = [x + lo * dx, y + lo * dy]
        return hit

    def formed(self) -> bool:
        """Every robot within ``eps`` of its cell's centre, and those cells a goal."""
        eps2 = self.model.eps * self.model.eps
        cells = []
        for p in self.pos:
            r, c = self.cell(p)
            ex, ey = p[0] - (c + 0.5), p[1] - (r + 0.5)
            if ex * ex + ey * ey > eps2:
                return False
            cells.append((r, c))
        return len(set(cells)) == len(cells) and is_goal(
            self.world, self.task.shape, cells, self.task.symmetric)

    # --- an episode ---------------------------------------------------------------------

    def start(self) -> None:
        """The grid's random start (partial Fisher-Yates of the free cells, kept across
        episodes), the robots on the cells' centres."""
        free, m = self.free, len(self.free)
        for i in range(self.task.n_agents):
            j = i + int(self.rng.uniform01() * (m - i))
            free[i], free[j] = free[j], free[i]
        self.pos = [[c + 0.5, r + 0.5] for r, c in free[:self.task.n_agents]]

    def period(self, record: bool) -> int:
        """One control period; the step (1-based) at which the shape formed, or 0."""
        homes, targets, clear = self.choose()
        turned = [False] * len(self.pos)
        for s in range(self.model.substeps):
            for i in range(len(self.pos)):
                if self.drive(i, homes[i] if turned[i] else targets[i]) \
                        and targets[i] != homes[i]:
                    turned[i] = True
            if record:
                self.trace.append([tuple(p) for p in self.pos])
            if self.formed():
                return s + 1
        self.counts(homes, targets, clear)
        return 0

    def counts(self, homes: list[Cell], targets: list[Cell], clear: list[bool]) -> None:
        for i, p in enumerate(self.pos):
            if clear[i]:
                self.moves[0] += 1
                self.moves[1] += self.cell(p) == targets[i]
            elif targets[i] == homes[i]:
                self.moves[2] += self.cell(p) != homes[i]

    def episode(self, record: bool) -> list[int]:
        """``[steps, clear moves, completed, drifts]`` as the kernel's ``out`` row."""
        self.start()
        if record:
            self.trace.append([tuple(p) for p in self.pos])
        self.moves = [0, 0, 0]
        cap = self.model.max_periods * self.model.substeps
        t, done = 0, self.formed()
        while not done and t < cap:
            at = self.period(record)
            t += at if at else self.model.substeps
            done = at > 0
        return [t if done else -1 - t, *self.moves]


def continuous_episodes(task: Task, cum: np.ndarray, uniform: bool, model, episodes: int,
                        state: int) -> tuple[np.ndarray, list]:
    """The kernel's ``out`` rows for ``episodes`` episodes from stream state ``state``, and
    the first episode's positions after every integration step (row 0 its start)."""
    run = Robots(task, cum, uniform, model, state)
    rows = [run.episode(record=e == 0) for e in range(episodes)]
    return np.array(rows, dtype=np.int64).reshape(episodes, 4), run.trace
