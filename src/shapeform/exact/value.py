"""The exact expected steps to goal of a memoryless policy, by a sparse linear solve.

With ``Q`` the transient-to-transient block of the episode chain (``shapeform.exact.chain``)
and ``mu0`` the start distribution, the expected number of steps to goal is

    E = mu0' (I - Q)^-1 1 = mu0' v,   v = (I - Q)^-1 1   (expected steps from each state).

The adjoint ``u' = mu0' (I - Q)^-1`` (expected visits to each transient state) comes from
the same LU factors and gives the gradient (``shapeform.exact.gradient``). Both systems are
solved by ``shapeform.exact.linear`` (sparse LU; GMRES for chains too big to factor).

Policies are passed around here as *compact* probability tables ``float64[T, K, 5]``:
``T = 1`` (one table shared by all agents) or ``n`` (agent ``i`` uses table ``i``), rows the
chain's ``K`` observation codes ``chain.codes``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csc_matrix

from shapeform.errors import ShapeformError
from shapeform.exact.chain import MAX_SIZE, Chain, build_chain
from shapeform.exact.linear import solve_systems
from shapeform.policy import Policy
from shapeform.task import N_ACTIONS, Task


@dataclass(frozen=True, eq=False)
class Solution:
    """The chain solved for one policy.

    value:  E[steps to goal] from the start distribution (steps).
    v:      float64[St], expected steps to goal from each transient placement.
    u:      float64[St], expected visits to each transient placement from the start.
    joint:  float64[St, 5**n], probability of each joint action in each placement.
    """

    value: float
    v: np.ndarray
    u: np.ndarray
    joint: np.ndarray


def joint_probabilities(chain: Chain, probs: np.ndarray) -> np.ndarray:
    """float64[St, 5**n]: ``prod_i probs[t_i, y_i(s), u_i]`` for each placement ``s`` and
    joint action ``(u_0, ..., u_{n-1})`` (last agent fastest); ``probs`` compact."""
    shared = probs.shape[0] == 1
    joint = np.ones((chain.n_transient, 1))
    for i in range(chain.n_agents):
        row = probs[0 if shared else i][chain.obs_index[:, i]]
        joint = (joint[:, :, None] * row[:, None, :]).reshape(chain.n_transient,
                                                                N_ACTIONS ** (i + 1))
    return joint


def system_matrix(chain: Chain, joint: np.ndarray) -> csc_matrix:
    """``(I - Q)'`` in CSC form (which is ``I - Q`` in CSR form: the same three arrays)."""
    keep = chain.slot >= 0
    data = -np.bincount(chain.slot[keep], weights=joint.ravel()[keep],
                        minlength=chain.indices.size)
    data[chain.diag_slot] += 1.0
    n = chain.n_transient
    return csc_matrix((data, chain.indices, chain.indptr), shape=(n, n))


def solve(chain: Chain, probs: np.ndarray, solver: str = "auto") -> Solution:
    """Solve the chain for compact tables ``probs`` (float64[T, K, 5]); ``solver`` as in
    ``shapeform.exact.linear`` (``auto``: LU for small chains, else GMRES).

    Raises ShapeformError if the policy never reaches the goal from some placement."""
    joint = joint_probabilities(chain, probs)
    if chain.n_transient == 0:
        return Solution(0.0, np.zeros(0), np.zeros(0), joint)
    try:
        v, u = solve_systems(system_matrix(chain, joint), chain.start, solver)
    except ShapeformError as exc:
        raise ShapeformError(
            f"{chain.task.shape.name} in {chain.task.world.name}: {exc}") from None
    return Solution(float(chain.start @ v), v, u, joint)


def compact_probabilities(chain: Chain, policy: Policy | None, greedy: bool = False
                          ) -> np.ndarray:
    """float64[T, K, 5]: the rows of ``policy`` (None: uniform) at ``chain.codes``.

    A policy holds one table (shared) or one per agent; a ``q`` policy acts epsilon-greedy
    (or greedy with ``greedy``), as in evaluation."""
    if policy is None:
        return np.full((1, chain.codes.size, N_ACTIONS), 1.0 / N_ACTIONS)
    check_tables(chain, policy.n_agents)
    return policy.probabilities(greedy)[:, chain.codes, :]


def check_tables(chain: Chain, tables: int) -> None:
    """Refuse a policy of ``tables`` tables that is neither shared (1) nor one per agent."""
    if tables not in (1, chain.n_agents):
        raise ShapeformError(
            f"policy has {tables} tables but shape {chain.task.shape.name} needs "
            f"{chain.n_agents} (or one shared)")


def exact_steps(task: Task, policy: Policy | None = None, *, chain: Chain | None = None,
                greedy: bool = False, solver: str = "auto", max_size: int = MAX_SIZE
                ) -> float:
    """The exact expected steps to goal of ``policy`` (None: uniform random) from a random
    start (SEMANTICS.md, "Evaluation"): what ``steps_to_goal`` estimates by Monte Carlo.

    ``chain``: the task's prebuilt chain (else built here, refused over ``max_size``).
    ``solver``: ``auto``, ``lu`` or ``gmres`` (``shapeform.exact.linear``)."""
    chain = build_chain(task, max_size) if chain is None else chain
    return solve(chain, compact_probabilities(chain, policy, greedy), solver).value
