"""The agents' step, compiled with numba: the random stream, an observation, an action
drawn from a policy table, a move (SEMANTICS.md, steps 1 and 2).

All randomness comes from one SplitMix64 stream whose 64-bit state lives in a
``uint64[1]`` array that the kernel advances (``next_u64``); the reference runs the same
stream (``shapeform.reference``), so a seeded run gives the same trajectory in both. The
order of the draws is in ``kernels.simulator``'s module docstring.

``choose_actions`` and ``apply_actions`` are the unperturbed step every kernel runs when no
perturbation is on; they are compiled to be inlined into their callers
(``forceinline``), so that the array references they take cost nothing in a hot loop
(``kernels.noise`` explains why that matters).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_S16 = np.uint64(16)
_LOW16 = np.uint64(0xFFFF)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


@njit(cache=True, inline="always")
def mix64(s):
    """SplitMix64's output for the advanced state ``s``."""
    z = (s ^ (s >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")
def advance(s):
    """The SplitMix64 state after ``s``: a draw from a state held in a local variable is
    ``s = advance(s)``, then ``mix64(s)``. (A loop that draws several numbers an agent
    holds the state so, as the stream's array is stored to and read back at every draw
    otherwise: LLVM cannot tell it from the other arrays the loop writes.)"""
    return s + _GOLDEN


@njit(cache=True)
def next_u64(state):
    """Advance the SplitMix64 stream ``state`` (uint64[1]) and return its next output."""
    s = state[0] + _GOLDEN
    state[0] = s
    z = (s ^ (s >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")
def unit(x):
    """A draw ``x`` as a float in [0, 1), its top 53 bits (``uniform01``'s)."""
    return np.float64(np.int64(x >> _S11)) * _TO_UNIT


@njit(cache=True)
def uniform01(state):
    """A float in [0, 1) with 53 random bits (via int64: a cheaper conversion)."""
    return np.float64(np.int64(next_u64(state) >> _S11)) * _TO_UNIT


@njit(cache=True)
def observe(grid, p, nbr):
    """Observation code of an agent at padded cell ``p``: ``sum_k grid[p+nbr[k]] 3**k``."""
    code = 0
    weight = 1
    for k in range(8):
        code += np.int64(grid[p + nbr[k]]) * weight
        weight *= 3
    return code


@njit(cache=True)
def sample_action(cum, table, y, u):
    """The action whose cumulative probability interval in ``cum[table, y]`` holds ``u``:
    the first ``a`` with ``u < cum[table, y, a]``, counted without branches (the rows are
    non-decreasing), since random actions make branches unpredictable."""
    return (np.int64(u >= cum[table, y, 0]) + np.int64(u >= cum[table, y, 1])
            + np.int64(u >= cum[table, y, 2]) + np.int64(u >= cum[table, y, 3]))


@njit(cache=True, inline="always")
def move_agent(grid, pos, i, q):
    """Agent ``i`` moves to padded cell ``q`` iff it is empty (branch-free)."""
    p = pos[i]
    free = np.int8(grid[q] == 0)
    grid[p] = 1 - free
    grid[q] = grid[q] | free
    pos[i] = p + free * (q - p)


@njit(cache=True, forceinline=True)
def apply_actions(grid, pos, actions, moves):
    """Carry out ``actions`` one agent at a time, in agent order (SEMANTICS.md, step 2):
    an agent moves iff its target cell is empty at that moment."""
    for i in range(pos.shape[0]):
        move_agent(grid, pos, i, pos[i] + moves[actions[i]])


@njit(cache=True, forceinline=True)
def choose_actions(grid, pos, nbr, cum, uniform, state, obs, actions):
    """Every agent observes and draws its action from the same state (step 1).

    ``uniform``: the policy ignores observations; ``cum[0, 0]`` is its cumulative row and
    ``obs`` is left as it is. Otherwise agent ``i`` uses table ``i`` of ``cum``
    (``cum[0]`` for all agents when ``cum`` holds a single shared table).
    """
    shared = cum.shape[0] == 1
    for i in range(pos.shape[0]):
        u = uniform01(state)
        if uniform:
            actions[i] = sample_action(cum, 0, 0, u)
        else:
            y = observe(grid, pos[i], nbr)
            obs[i] = y
            actions[i] = sample_action(cum, 0 if shared else i, y, u)
