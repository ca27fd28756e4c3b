"""The perturbed step (issue 23), compiled with numba: sensor errors in step 1, stalls,
asynchrony and slips in step 2. The random draws and their order are
``kernels.simulator``'s module docstring (and the twin's, ``reference.simulator.read`` and
``executed``); this module only makes them cheap.

A kernel works out its perturbations once (``sensor_setting``, ``act_setting``: the
probabilities as thresholds on the random bits) and, when any is on, steps through
``choose_perturbed`` and ``act_agents``. Both are compiled to be inlined into the kernel's
loop (``forceinline``), and so are the functions they call: numba counts the references
of the arrays a function takes, and it can prune those counts only where it sees the
whole loop; a helper left as a call, or one inlined at numba's own level with branches
inside, kept an atomic count per array per step, which cost the perturbed loop half its
speed (measured: off/on 2.0-3.4x at P = 0.1 before, see docs/benchmarks.md).

Sensor errors: every agent still draws 2 x 64 bits, a 16-bit number per cell, and a cell
of content ``c`` is misread iff its number is below ``rules.sensor_thresholds[c]``. When
every nonzero threshold is the same ``T <= 2**15`` (one error rate, or one kind of error
on), ``read_fast`` finds the cells below ``T`` for the 8 numbers at once (a lane-wise
compare in the two 64-bit words, 4 error bits a word) and reads the code of 4 cells at a
time from one table, ``_READ4``, indexed by those 4 cells' contents (2 bits each) and
their 4 error bits, in the part of the table for the contents that are misread: the
same reading as ``read_cells``, which serves every other case.

Step 2 with one of stalls, activation and slips on tests the perturbation that is on
first (``if slips and ...``): an agent's own conditions (frozen, waiting, a move) are
random, and a test on them before the always-false one of a perturbation that is off was a
mispredicted branch an agent. With two or more on (``act_fields``), their tests, one a
mispredicted branch in a few agents out of ten, added up: there they are three 21-bit
fields of one draw an agent, taken for every agent, and step 2 has no branch on them (the
move is ``move_unless``'s). The draws of a loop that draws several numbers an agent (step
1 with sensor errors, ``act_fields``) run on a local copy of the stream's state
(``agents.advance``, ``agents.mix64``), written back once a step: through the array it was
stored and loaded at every draw, LLVM unable to tell it from the arrays the loop writes.
Step 1 with sensor errors reads every agent, then draws the actions: the same draws (the
``k``-th number after a state is ``mix64`` of the state plus ``k`` steps, worked out in any
order), and the policy rows that the noisy readings pick, scattered over the table, are
loaded for all the agents at once rather than one agent's after another's (measured:
ring8's sensor errors and all at once ran 1.15x and 1.72x slower than off in one agent
loop, 1.07x and 1.29x so, docs/benchmarks.md, "Perturbations").

Which perturbations draw is a run's *kind* (``kind_of``: bits ``READS``, ``FAST``,
``STALLS``, ``IDLES``, ``SLIPS``), the argument of ``choose_perturbed`` and ``act_agents``:
worked out at the call, or a constant in a loop compiled for one kind
(``simulator._training_loop``), where the tests of what is off fold away.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shapeform.kernels.agents import (
    _GOLDEN,
    _LOW16,
    _S11,
    _S16,
    advance,
    apply_actions,
    choose_actions,
    mix64,
    move_agent,
    next_u64,
    sample_action,
    unit,
)
from shapeform.kernels.rules import misread, senses_noise, sensor_thresholds

_UNIT53 = 9007199254740992.0  # 2**53: a draw's top 53 bits are uniform01's numerator
_ALL53 = np.uint64(1) << np.uint64(53)
_TOP = np.uint64(0x8000800080008000)  # the top bit of each 16-bit lane
_LANES = np.uint64(0x0001000100010001)  # 1 in each 16-bit lane
_GATHER = np.uint64((1 << 48) | (1 << 33) | (1 << 18) | (1 << 3))
_S15 = np.uint64(15)
_S48 = np.uint64(48)
_FAST_LIMIT = 0x8000
_GOLDEN2 = np.uint64(2 * int(_GOLDEN) % 2**64)  # 2 and 3 of agents.advance's steps
_GOLDEN3 = np.uint64(3 * int(_GOLDEN) % 2**64)


def _read_table() -> np.ndarray:
    """``_READ4``: for each choice ``m`` of the contents that are misread (bit 0 empty, bit 1
    agent, bit 2 blocked), each 4 error bits ``e`` and each 4 cells packed 2 bits each
    ``b`` (cell ``k`` at bits ``2k, 2k+1``), at ``4096 m + 256 e + b``, the observation code
    of those 4 cells as read: cell ``k`` flipped iff bit ``k`` of ``e`` is set and its
    content is misread (an empty cell to an agent, an agent or a wall to empty). A packed
    content 3 never occurs; it is taken as blocked."""
    m = np.arange(8)[:, None, None]
    e = np.arange(16)[None, :, None]
    b = np.arange(256)[None, None, :]
    code = np.zeros((8, 16, 256), dtype=np.int64)
    for k in range(4):
        c = np.minimum((b >> (2 * k)) & 3, 2)
        flip = ((e >> k) & 1 & (m >> c)) == 1
        code += np.where(flip, (c == 0).astype(np.int64), c) * 3**k
    return code.astype(np.uint8).ravel()


_READ4 = _read_table()


@njit(cache=True, inline="always")
def below53(p):
    """The threshold ``t`` on a draw's top 53 bits ``x >> 11`` such that ``x >> 11 < t`` iff
    ``uniform01 < p`` (exact: ``uniform01`` is ``(x >> 11) / 2**53``)."""
    return np.uint64(np.ceil(p * _UNIT53)) if p > 0.0 else np.uint64(0)


_FIELD = np.uint64((1 << 21) - 1)
_S21 = np.uint64(21)
_S42 = np.uint64(42)


@njit(cache=True, inline="always")
def below21(p):
    """The threshold ``t`` on a 21-bit field ``f`` such that ``f < t`` has probability
    ``ceil(p 2**21) / 2**21`` (``p`` to within ``2**-21``; exactly 0 and 1 at 0 and 1)."""
    return np.uint64(np.ceil(p * 2097152.0))


@njit(cache=True)
def act_setting(perturb):
    """Step 2's perturbations as ``(stall_below, idle_from, slip_below, stall_steps,
    fields)``: ``below53`` of ``stall``, ``activation`` and ``slip`` (a stall test is drawn
    iff ``stall_below > 0``, an activation test iff ``idle_from < 2**53``, a slip test iff
    ``slip_below > 0``: exactly when ``rules.acts_noise`` says each is on), and
    ``fields``, the same three as ``below21``, for the tests cut from one draw
    (``act_fields``)."""
    stall, activation, slip = perturb[5], perturb[4], perturb[0]
    return (below53(stall), below53(activation), below53(slip), np.int64(perturb[6]),
            (below21(stall), below21(activation), below21(slip)))


@njit(cache=True)
def sensor_setting(perturb, uniform):
    """Step 1's perturbations as ``(reads, fast, lanes, table, thresholds)``: ``reads`` iff
    the agents draw for their readings (sensor errors on, a policy that reads);
    ``thresholds`` ``rules.sensor_thresholds``; ``fast`` iff ``read_fast`` applies (every
    nonzero threshold the same ``T <= 2**15``), ``lanes`` ``T`` in each 16-bit lane and
    ``table`` the offset in ``_READ4`` of the contents (empty, agent, blocked) misread."""
    thresholds = sensor_thresholds(perturb)
    ghost, miss, wall = thresholds
    top = max(ghost, max(miss, wall))
    fast = (top <= _FAST_LIMIT and (ghost == 0 or ghost == top) and (miss == 0 or miss == top)
            and (wall == 0 or wall == top))
    table = 4096 * (np.int64(ghost > 0) + 2 * np.int64(miss > 0) + 4 * np.int64(wall > 0))
    return (senses_noise(perturb) and not uniform, fast, np.uint64(top) * _LANES, table,
            thresholds)


@njit(cache=True, forceinline=True)
def read_cells(grid, p, nbr, thresholds, first, second):
    """The observation code an agent at padded cell ``p`` reads with sensor errors: cell
    ``k`` as ``rules.misread`` of its content and its 16-bit number (its 2 draws ``first``
    and ``second``, the first's lowest 16 bits for cell 0)."""
    code = 0
    weight = 1
    bits = first
    for k in range(8):
        if k == 4:
            bits = second
        code += misread(grid[p + nbr[k]], np.int64(bits & _LOW16), thresholds) * weight
        bits >>= _S16
        weight *= 3
    return code


@njit(cache=True)
def sense(grid, p, nbr, perturb, state):
    """``read_cells`` under ``perturb`` (for a kernel that reads one agent at a time)."""
    first = next_u64(state)
    second = next_u64(state)
    return read_cells(grid, p, nbr, sensor_thresholds(perturb), first, second)


@njit(cache=True, inline="always")
def below_lanes(bits, lanes):
    """The 16-bit lanes of ``bits`` below ``lanes``'s (each at most 2**15: then no lane
    borrows from the next), as 4 bits (bit ``k`` for lane ``k``, the lowest 16 bits)."""
    low = ~(((bits | _TOP) - lanes) | bits) & _TOP
    return (((low >> _S15) * _GATHER) >> _S48) & np.uint64(0xF)


@njit(cache=True, forceinline=True)
def observe_packed(grid, p, nbr, first):
    """The contents of 4 observed cells, cells ``first`` to ``first + 3``, 2 bits each (cell
    ``first + k`` at bits ``2k``), as uint64."""
    packed = np.uint64(0)
    for k in range(4):
        # unsigned: no wraparound test
        packed |= np.uint64(grid[np.uint64(p + nbr[first + k])]) << np.uint64(2 * k)
    return packed


@njit(cache=True, forceinline=True)
def read_fast(grid, p, nbr, lanes, table, first, second):
    """``read_cells``'s reading when ``sensor_setting`` says ``fast``: the same 2 draws; the
    cells whose number is below the one threshold, with their contents, index
    ``_READ4`` (``table``: the part for the contents misread), 4 cells a lookup."""
    base = np.uint64(table)
    low = _READ4[base + (below_lanes(first, lanes) << np.uint64(8))
                 + observe_packed(grid, p, nbr, 0)]
    high = _READ4[base + (below_lanes(second, lanes) << np.uint64(8))
                  + observe_packed(grid, p, nbr, 4)]
    return np.int64(low) + 81 * np.int64(high)


READS, FAST, STALLS, IDLES, SLIPS = 1, 2, 4, 8, 16
"""The bits of a *kind* of perturbations (``kind_of``): the agents read with errors; by
``read_fast``; stalls, activation below 1, slips are on. Kind 0: nothing draws."""


@njit(cache=True, inline="always")
def act_kind(acting):
    """The bits of ``act_setting``'s perturbations that draw: ``STALLS``, ``IDLES``,
    ``SLIPS``."""
    return (STALLS * np.int64(acting[0] > 0) + IDLES * np.int64(acting[1] < _ALL53)
            + SLIPS * np.int64(acting[2] > 0))


@njit(cache=True)
def kind_of(sensing, acting):
    """The kind of ``sensor_setting``'s and ``act_setting``'s perturbations: ``READS`` iff
    the agents read with errors, ``FAST`` iff also by ``read_fast``, and ``act_kind``."""
    reads = sensing[0]
    return READS * np.int64(reads) + FAST * np.int64(reads and sensing[1]) + act_kind(acting)


@njit(cache=True, forceinline=True)
def choose_perturbed(grid, pos, nbr, cum, uniform, state, obs, actions, sensing, kind):
    """Step 1 under perturbations (``sensing``: ``sensor_setting``'s; ``kind``:
    ``kind_of``'s, or the constant a loop compiled for one kind passes): ``choose_actions``
    unless the agents read with errors; then agent after agent its reading (2 draws) and
    its action draw."""
    _, _, lanes, table, thresholds = sensing
    reads, fast = kind & READS != 0, kind & FAST != 0
    if reads:
        shared = cum.shape[0] == 1
        s = state[0]
        # the readings first, then the action draws: the same stream (agent i's draws are
        # the stream's 3i+1-th to 3i+3-th after s), and the policy rows the noisy readings
        # pick, scattered over the table, are loaded for all the agents at once
        for i in range(pos.shape[0]):
            first = mix64(s + _GOLDEN3 * np.uint64(i) + _GOLDEN)
            second = mix64(s + _GOLDEN3 * np.uint64(i) + _GOLDEN2)
            if fast:
                obs[i] = read_fast(grid, pos[i], nbr, lanes, table, first, second)
            else:
                obs[i] = read_cells(grid, pos[i], nbr, thresholds, first, second)
        for i in range(pos.shape[0]):
            s = advance(advance(advance(s)))
            actions[i] = sample_action(cum, 0 if shared else i, obs[i], unit(mix64(s)))
        state[0] = s
    else:
        choose_actions(grid, pos, nbr, cum, uniform, state, obs, actions)


@njit(cache=True, inline="always")
def fields_kind(kind):
    """True if step 2 of ``kind`` cuts its tests from one draw an agent (``act_fields``):
    two or more of stalls, activation and slips on."""
    return (np.int64(kind & STALLS != 0) + np.int64(kind & IDLES != 0)
            + np.int64(kind & SLIPS != 0)) >= 2


@njit(cache=True, inline="always")
def move_unless(grid, pos, moves, i, a, wait):
    """``agents.move_agent`` of action ``a`` unless ``wait``: agent ``i`` moves iff its
    target cell is empty and it does not wait. Branch-free, the target worked out whatever
    ``wait`` (a target chosen by ``wait`` was compiled to a branch on it, a random one), the
    cells indexed unsigned (no wraparound test: they are inside the padded grid)."""
    p = pos[i]
    q = p + moves[np.uint64(a)]
    free = np.int8((grid[np.uint64(q)] == 0) & (not wait))
    grid[np.uint64(p)] = 1 - free
    grid[np.uint64(q)] = grid[np.uint64(q)] | free
    pos[i] = p + free * (q - p)


@njit(cache=True, forceinline=True)
def act_fields(grid, pos, actions, moves, frozen, state, acting, kind):
    """``act_agents`` when ``fields_kind``: every agent, frozen or not, draws one 64-bit
    number, its lowest 21 bits the stall test (below ``fields[0]``, ``act_setting``'s: a
    free agent freezes; a frozen one's test is not read), the next 21 the activation test
    (at or above ``fields[1]``: it waits), the next 21 the slip test (below ``fields[2]``:
    its move fails; a stay stays anyway); a test of a perturbation that is off is not
    read."""
    stall_below, idle_from, slip_below = acting[4]
    stall_steps = acting[3]
    stalls, idles, slips = kind & STALLS != 0, kind & IDLES != 0, kind & SLIPS != 0
    s = state[0]
    for i in range(pos.shape[0]):
        s = advance(s)
        x = mix64(s)
        a = actions[i]
        wait = False
        if stalls:
            left = frozen[i]
            hit = (x & _FIELD) < stall_below
            frozen[i] = left - np.int64(left > 0) + np.int64(hit & (left == 0)) * (stall_steps - 1)
            wait = hit | (left > 0)
        if idles:
            wait = wait | (((x >> _S21) & _FIELD) >= idle_from)
        if slips:  # a stay that slips stays
            wait = wait | (((x >> _S42) & _FIELD) < slip_below)
        move_unless(grid, pos, moves, i, a, wait)
    state[0] = s


@njit(cache=True, forceinline=True)
def act_agents(grid, pos, actions, moves, frozen, state, acting, kind):
    """Step 2 under perturbations (``acting``: ``act_setting``'s; ``kind``: ``kind_of``'s,
    or the constant a loop compiled for one kind passes), agent after agent. With two or
    more of stalls, activation and slips on: ``act_fields``. With one: with stalls on, a
    frozen agent waits and counts down, else a stall draw (below: it freezes for
    ``stall_steps`` steps, this one included); with activation below 1, an activation draw
    (at or above: it waits); with slips on, for a move, a slip draw (below: it stays); then
    the contract's move. ``frozen``: int64[n], the stall counters (only stalls set them, so
    with stalls off they are all zero and not read). With nothing on: ``apply_actions``."""
    if fields_kind(kind):
        act_fields(grid, pos, actions, moves, frozen, state, acting, kind)
        return
    stall_below, idle_from, slip_below, stall_steps, _ = acting
    stalls, idles, slips = kind & STALLS != 0, kind & IDLES != 0, kind & SLIPS != 0
    for i in range(pos.shape[0]):
        a = actions[i]
        wait = False
        if stalls:
            left = frozen[i]
            if left > 0:
                frozen[i] = left - 1
                wait = True
            elif (next_u64(state) >> _S11) < stall_below:
                frozen[i] = stall_steps - 1
                wait = True
        if idles and not wait and (next_u64(state) >> _S11) >= idle_from:
            wait = True
        if slips and not wait and a != 4 and (next_u64(state) >> _S11) < slip_below:
            wait = True
        if wait:
            a = 4
        move_agent(grid, pos, i, pos[i] + moves[a])


@njit(cache=True)
def step_agents(grid, pos, actions, moves, perturb, frozen, state):
    """Step 2 under ``perturb`` (for a kernel that steps one group at a time): ``act_agents``
    with ``act_setting(perturb)``, ``apply_actions`` if nothing acts on the moves."""
    acting = act_setting(perturb)
    kind = act_kind(acting)
    if kind != 0:
        act_agents(grid, pos, actions, moves, frozen, state, acting, kind)
    else:
        apply_actions(grid, pos, actions, moves)
