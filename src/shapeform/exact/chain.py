"""The absorbing Markov chain of an episode under a memoryless policy: its structure.

An episode (SEMANTICS.md, "Evaluation") under a policy that maps each agent's observation
to a distribution over actions is a Markov chain over *placements*: ordered tuples
``(p_0, ..., p_{n-1})`` of distinct free cells, agent ``i`` at ``p_i``. Goal placements are
absorbing. Everything here is independent of the policy and built once per task:

- every placement, each agent's observation code in it, and whether it is a goal;
- for every non-goal (*transient*) placement ``s`` and joint action ``ja`` the placement
  reached (agents moved one at a time in agent order, SEMANTICS.md step 2);
- the sparsity pattern of ``I - Q`` (``Q`` the transient-to-transient block), with the slot
  of every ``(s, ja)`` in it, so that a policy's matrix is one ``bincount`` away.

Why ordered placements even for a shared table: the agents move in a fixed order, so who
is where matters. Two agents side by side in a row, both moving right: if the left one
moves first it is blocked and the pair ends one cell apart; if the right one moves first
both move. The unordered chain is therefore not lumpable and is not used.

Joint actions are integers in mixed radix with the **last agent fastest** (as
``shapeform.decpomdp.model``): for two agents ``ja = 5 * u_0 + u_1``.

Size: ``states x joint actions = m!/(m-n)! * 5**n`` for ``n`` agents on ``m`` free cells;
``check_size`` refuses a chain over ``MAX_SIZE``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csc_matrix, csr_matrix
from scipy.sparse.csgraph import breadth_first_order
from scipy.sparse.linalg import splu

from shapeform.errors import ShapeformError
from shapeform.exact.linear import LU_MAX_STATES
from shapeform.limits import check_memory
from shapeform.task import AGENT, BLOCKED, N_ACTIONS, Task
from shapeform.world import placements as goal_placements

BYTES_PER_PAIR = 64
"""Memory of a chain per (placement, joint action) pair besides the agents' cells: its
successor, slot and CSR entries and their temporaries (an upper estimate)."""
MAX_SIZE = 2_000_000
"""Largest ``states x joint actions`` built by default (a few hundred MB at most)."""


@dataclass(frozen=True)
class ChainSize:
    """How big the chain of a task is: ordered placements and joint actions."""

    states: int
    joint_actions: int

    @property
    def size(self) -> int:
        """``states x joint actions``: the number of (placement, joint action) pairs."""
        return self.states * self.joint_actions


@dataclass(frozen=True, eq=False)
class Chain:
    """The policy-independent structure of a task's episode chain.

    ``S`` placements, ``St`` of them transient, ``n`` agents, ``JA = 5**n`` joint actions,
    ``K`` observation codes seen by some agent in a transient placement.

    placements:   int64[S, n], padded flat cell of each agent, lexicographic in the free
                  cells' row-major order (the order of ``shape_formation_model``).
    goal:         bool[S], the placement is a goal (absorbing).
    transient:    int64[St], indices into ``placements`` of the non-goal placements, in
                  a fill-reducing order for LU (``fill_reducing_order``) on small chains.
    codes:        int64[K], sorted observation codes (0..6560) seen in transient placements.
    obs_index:    int64[St, n], index into ``codes`` of each agent's observation.
    seen:         bool[n, K], agent ``i`` observes ``codes[k]`` in some transient placement.
    successor:    int64[St, JA], transient index reached from ``s`` by ``ja``; -1: a goal.
    indptr, indices: CSR pattern of ``I - Q`` over transient placements (diagonal included).
    slot:         int64[St * JA], position in the CSR data of entry ``(s, ja)`` (row-major
                  over ``(s, ja)``); -1 where ``ja`` reaches a goal.
    diag_slot:    int64[St], position of the diagonal entry of each row.
    """

    task: Task
    placements: np.ndarray
    goal: np.ndarray
    transient: np.ndarray
    codes: np.ndarray
    obs_index: np.ndarray
    seen: np.ndarray
    successor: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    slot: np.ndarray
    diag_slot: np.ndarray

    @property
    def n_agents(self) -> int:
        return int(self.placements.shape[1])

    @property
    def n_states(self) -> int:
        """All placements, goals included (the start distribution is uniform over them)."""
        return int(self.placements.shape[0])

    @property
    def n_transient(self) -> int:
        return int(self.transient.size)

    @property
    def n_joint_actions(self) -> int:
        return N_ACTIONS**self.n_agents

    @property
    def start(self) -> np.ndarray:
        """float64[St]: the start distribution on transient placements (uniform over all
        ``S`` placements, SEMANTICS.md; the mass on goals starts absorbed, 0 steps)."""
        return np.full(self.n_transient, 1.0 / self.n_states)


def chain_size(task: Task) -> ChainSize:
    """The chain's size, without building it."""
    m, n = task.world.n_free, task.n_agents
    return ChainSize(states=math.perm(m, n), joint_actions=N_ACTIONS**n)


def check_size(task: Task, max_size: int = MAX_SIZE) -> ChainSize:
    """The chain's size; a ShapeformError (one line, with the size) if over ``max_size``,
    or if the task is perturbed (the chain is the contract's run)."""
    if not task.perturbations.off:
        raise ShapeformError(f"the exact chain models the run without perturbations, not "
                             f"under {task.perturbations.label()}")
    size = chain_size(task)
    if size.size > max_size:
        raise ShapeformError(
            f"{task.shape.name} in {task.world.name}: the exact chain has {size.states:,} "
            f"placements x {size.joint_actions:,} joint actions = {size.size:,}, over the "
            f"limit of {max_size:,}")
    check_memory(size.size * (8 * task.n_agents + BYTES_PER_PAIR),
                 f"{task.shape.name} in {task.world.name}: the exact chain ({size.states:,} "
                 f"placements x {size.joint_actions:,} joint actions)")
    return size


def joint_actions(n_agents: int) -> np.ndarray:
    """int64[5**n, n]: the actions of every joint action, last agent fastest."""
    return np.array(list(itertools.product(range(N_ACTIONS), repeat=n_agents)),
                    dtype=np.int64).reshape(-1, n_agents)


def enumerate_placements(task: Task) -> np.ndarray:
    """int64[S, n]: every ordered placement as padded flat cells, lexicographic."""
    m, n = task.free_idx.size, task.n_agents
    flat = itertools.chain.from_iterable(itertools.permutations(range(m), n))
    index = np.fromiter(flat, dtype=np.int64, count=math.perm(m, n) * n).reshape(-1, n)
    return task.free_idx[index]


class PlacementIndex:
    """Maps placements (padded flat cells, ``(..., n)``) to their index in
    ``enumerate_placements`` through a dense table over ``m**n`` keys."""

    def __init__(self, task: Task, placements: np.ndarray) -> None:
        self.m = int(task.free_idx.size)
        self.free_of = np.full(task.grid0.size, -1, dtype=np.int64)
        self.free_of[task.free_idx] = np.arange(self.m)
        self.table = np.full(self.m ** placements.shape[1], -1, dtype=np.int64)
        self.table[self.key(placements)] = np.arange(placements.shape[0])

    def key(self, cells: np.ndarray) -> np.ndarray:
        out = np.zeros(cells.shape[:-1], dtype=np.int64)
        for i in range(cells.shape[-1]):
            out = out * self.m + self.free_of[cells[..., i]]
        return out

    def __call__(self, cells: np.ndarray) -> np.ndarray:
        return self.table[self.key(cells)]


def observation_codes(task: Task, placements: np.ndarray) -> np.ndarray:
    """int64[S, n]: each agent's code ``sum_k c_k 3**k`` over NW, N, NE, E, SE, S, SW, W,
    ``c_k`` 0 empty, 1 another agent, 2 blocked (outside or an obstacle)."""
    weights = 3 ** np.arange(8, dtype=np.int64)
    codes = np.zeros(placements.shape, dtype=np.int64)
    for i in range(placements.shape[1]):
        around = placements[:, i, None] + task.nbr[None, :]
        content = task.grid0[around].astype(np.int64)
        occupied = (around[:, :, None] == placements[:, None, :]).any(axis=2)
        content = np.where(occupied, AGENT, content)
        codes[:, i] = content @ weights
    return codes


def goal_mask(task: Task, placements: np.ndarray, index: PlacementIndex) -> np.ndarray:
    """bool[S]: the occupied cells equal a goal cell set (``world.placements``)."""
    cell_sets = goal_placements(task.world, task.shape, task.symmetric)
    flat = np.array([sorted(task.to_flat(c) for c in cells) for cells in cell_sets],
                    dtype=np.int64)
    return np.isin(index.key(np.sort(placements, axis=1)), index.key(flat))


def successors(task: Task, placements: np.ndarray, index: PlacementIndex) -> np.ndarray:
    """int64[len(placements), 5**n]: placement index reached by each joint action.

    The agents act one at a time in agent order; agent ``i`` moves iff its target cell is
    free (``grid0``) and held by no agent at that moment (``wait`` targets its own cell,
    which it holds, so it stays)."""
    n = placements.shape[1]
    acts = joint_actions(n)
    cur = np.repeat(placements[:, None, :], acts.shape[0], axis=1)
    for i in range(n):
        target = cur[:, :, i] + task.moves[acts[None, :, i]]
        held = (target[:, :, None] == cur).any(axis=2)
        move = (task.grid0[target] != BLOCKED) & ~held
        cur[:, :, i] = np.where(move, target, cur[:, :, i])
    return index(cur)


def check_absorbing(task: Task, successor: np.ndarray) -> None:
    """Refuse a chain where some transient placement cannot reach a goal at all (then no
    policy has a finite expected number of steps). ``successor`` as in ``Chain``."""
    st = successor.shape[0]
    rows = np.repeat(np.arange(st), successor.shape[1])
    cols = np.where(successor < 0, st, successor).ravel()
    # Reverse edges (reached -> from), from a virtual node ``st`` that stands for the goals.
    graph = csr_matrix((np.ones(rows.size), (cols, rows)), shape=(st + 1, st + 1))
    reached = breadth_first_order(graph, st, directed=True, return_predecessors=False)
    if reached.size < st + 1:
        raise ShapeformError(
            f"{task.shape.name} in {task.world.name}: {st + 1 - reached.size:,} placements "
            f"can never reach the shape")


def matrix_pattern(successor: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(indptr, indices, slot, diag_slot)`` of ``I - Q`` (see ``Chain``)."""
    st, ja = successor.shape
    rows = np.repeat(np.arange(st), ja)
    cols = successor.ravel()
    keep = cols >= 0
    keys = np.concatenate([rows[keep] * st + cols[keep], np.arange(st) * (st + 1)])
    unique, inverse = np.unique(keys, return_inverse=True)
    slot = np.full(st * ja, -1, dtype=np.int64)
    slot[keep] = inverse[: int(keep.sum())]
    diag_slot = inverse[int(keep.sum()):]
    indptr = np.searchsorted(unique // st, np.arange(st + 1)).astype(np.int64)
    return indptr, (unique % st).astype(np.int64), slot, diag_slot.astype(np.int64)


def fill_reducing_order(successor: np.ndarray) -> np.ndarray:
    """A numbering of the transient states that keeps the LU factors of ``I - Q`` sparse:
    SuperLU's minimum-degree ordering of ``(I - Q) + (I - Q)'``, taken once from the
    uniform policy's matrix (the pattern is the same for every policy with full support).
    ``order[j]`` is the old index of new state ``j``."""
    indptr, indices, slot, diag_slot = matrix_pattern(successor)
    keep = slot >= 0
    data = -np.bincount(slot[keep], minlength=indices.size) / successor.shape[1]
    data[diag_slot] += 1.0
    n = successor.shape[0]
    lu = splu(csc_matrix((data, indices, indptr), shape=(n, n)), permc_spec="MMD_AT_PLUS_A",
              diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return np.argsort(lu.perm_c)


def transient_successors(task: Task, placements: np.ndarray, index: PlacementIndex,
                         goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(transient, successor)`` of ``Chain``; numbered for LU (``fill_reducing_order``)
    when the chain is small enough to be solved by LU."""
    transient = np.flatnonzero(~goal)
    reached = successors(task, placements[transient], index)
    to_transient = np.full(placements.shape[0], -1, dtype=np.int64)
    to_transient[transient] = np.arange(transient.size)
    successor = to_transient[reached]
    check_absorbing(task, successor)
    if 0 < transient.size <= LU_MAX_STATES:
        order = fill_reducing_order(successor)
        transient, reached = transient[order], reached[order]
        to_transient[transient] = np.arange(transient.size)
        successor = to_transient[reached]
    return transient, successor


def build_chain(task: Task, max_size: int = MAX_SIZE) -> Chain:
    """The chain of ``task`` (refused over ``max_size``, or if a goal is unreachable)."""
    check_size(task, max_size)
    placements = enumerate_placements(task)
    index = PlacementIndex(task, placements)
    goal = goal_mask(task, placements, index)
    transient, successor = transient_successors(task, placements, index, goal)
    obs = observation_codes(task, placements[transient])
    codes, inverse = np.unique(obs, return_inverse=True)
    obs_index = inverse.reshape(obs.shape).astype(np.int64)
    seen = np.zeros((task.n_agents, codes.size), dtype=bool)
    for i in range(task.n_agents):
        seen[i, obs_index[:, i]] = True
    indptr, indices, slot, diag_slot = matrix_pattern(successor)
    return Chain(task, placements, goal, transient, codes, obs_index, seen, successor,
                 indptr, indices, slot, diag_slot)
