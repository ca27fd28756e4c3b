"""The exact gradient of the expected steps to goal with respect to the softmax tables.

Adjoint method: with ``v = (I - Q)^-1 1`` and ``u' = mu0' (I - Q)^-1`` (``Solution.v``,
``Solution.u``),

    dE/dtheta = u' (dQ/dtheta) v = sum_s u_s sum_ja dP(ja|s)/dtheta v(succ(s, ja)),

``v`` being 0 at a goal (absorbed). ``P(ja|s) = prod_i mu(u_i | y_i(s))`` and the softmax
score (SEMANTICS.md, paper eq. 5) give, for agent ``i``'s table at code ``y``,

    dP(ja|s)/dtheta_i[y, a] = P(ja|s) [y_i(s) = y] ([u_i = a] - mu_a(y)).

A shared table's gradient is the sum of its agents' terms.
"""

from __future__ import annotations

import numpy as np

from shapeform.exact.chain import MAX_SIZE, Chain, build_chain
from shapeform.exact.value import Solution, check_tables, solve
from shapeform.policy import softmax
from shapeform.task import N_ACTIONS, N_OBS, Task


def table_gradient(chain: Chain, probs: np.ndarray, solution: Solution) -> np.ndarray:
    """float64[T, K, 5]: ``dE/dtheta`` at the compact tables ``probs`` (T = 1 or n)."""
    st, n = chain.n_transient, chain.n_agents
    tables, k = probs.shape[0], chain.codes.size
    grad = np.zeros((tables, k, N_ACTIONS))
    if st == 0:
        return grad
    v_next = np.where(chain.successor >= 0, solution.v[np.maximum(chain.successor, 0)], 0.0)
    weight = (solution.u[:, None] * solution.joint * v_next).reshape((st,) + (N_ACTIONS,) * n)
    for i in range(n):
        table = 0 if tables == 1 else i
        other = tuple(a for a in range(1, n + 1) if a != i + 1)
        by_action = weight.sum(axis=other) if other else weight
        rows = chain.obs_index[:, i]
        total = np.bincount(rows, weights=by_action.sum(axis=1), minlength=k)
        for a in range(N_ACTIONS):
            grad[table, :, a] += np.bincount(rows, weights=by_action[:, a], minlength=k)
        grad[table] -= total[:, None] * probs[table]
    return grad


def value_and_gradient(chain: Chain, theta: np.ndarray, solver: str = "auto"
                       ) -> tuple[float, np.ndarray]:
    """``(E, dE/dtheta)`` at compact softmax tables ``theta`` (float64[T, K, 5])."""
    probs = softmax(theta)
    solution = solve(chain, probs, solver)
    return solution.value, table_gradient(chain, probs, solution)


def exact_gradient(task: Task, theta: np.ndarray, *, chain: Chain | None = None,
                   solver: str = "auto", max_size: int = MAX_SIZE
                   ) -> tuple[float, np.ndarray]:
    """``(E, dE/dtheta)`` for full softmax tables ``theta`` (float64[T, 6561, 5], T = 1
    for a shared table or ``n`` for one per agent). ``E`` in steps; the gradient is zero
    at codes no agent observes in a non-goal placement."""
    chain = build_chain(task, max_size) if chain is None else chain
    check_tables(chain, theta.shape[0])
    value, compact = value_and_gradient(chain, theta[:, chain.codes, :], solver)
    grad = np.zeros((theta.shape[0], N_OBS, N_ACTIONS))
    grad[:, chain.codes, :] = compact
    return value, grad
