"""The two linear systems of an absorbing chain: ``(I - Q) v = 1`` and ``(I - Q)' u = mu0``.

Two solvers:

- ``lu``: SuperLU (``scipy.sparse.linalg.splu``), exact up to rounding. ``I - Q`` is
  row diagonally dominant (``Q`` is substochastic) and an M-matrix, so ``(I - Q)'`` is
  column diagonally dominant and Gaussian elimination needs no row pivoting: the factors
  are taken with diagonal pivots and a symmetric fill-reducing ordering, which
  ``build_chain`` has already applied to the state numbering (so none is computed here).
- ``gmres``: restarted GMRES to a relative residual of ``RTOL`` (then checked), for chains
  too big to factor: the factors of 3 agents in 5x5 (13,710 states) fill about 40 % of a
  dense matrix and take minutes, while GMRES converges in tens of iterations. If plain
  GMRES stalls (a near-deterministic policy), it is rerun preconditioned by an incomplete
  LU factorisation.

``auto`` takes ``lu`` up to ``LU_MAX_STATES`` transient states, else ``gmres``.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import LinearOperator, gmres, spilu, splu

from shapeform.errors import ShapeformError

LU_MAX_STATES = 2000
"""Largest number of transient states solved by LU under ``solver="auto"``."""
RTOL = 1e-12
"""GMRES's relative residual target; a result worse than ``CHECK_RTOL`` is refused."""
CHECK_RTOL = 1e-9
SOLVERS = ("auto", "lu", "gmres")


def choose_solver(solver: str, n_states: int) -> str:
    """``lu`` or ``gmres`` for ``solver`` (one of ``SOLVERS``) on ``n_states`` states."""
    if solver not in SOLVERS:
        raise ShapeformError(f"unknown solver {solver!r} (use {', '.join(SOLVERS)})")
    if solver == "auto":
        return "lu" if n_states <= LU_MAX_STATES else "gmres"
    return solver


def solve_lu(transposed: csc_matrix, ones: np.ndarray, start: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """``(v, u)`` from one factorisation of ``transposed = (I - Q)'`` (CSC)."""
    lu = splu(transposed, permc_spec="NATURAL", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    return lu.solve(ones, trans="T"), lu.solve(start)


def krylov(matrix, rhs: np.ndarray, preconditioner=None) -> np.ndarray | None:
    """GMRES on ``matrix x = rhs``; None if the true residual misses ``CHECK_RTOL``."""
    x, _ = gmres(matrix, rhs, rtol=RTOL, atol=0.0, restart=100, maxiter=50,
                 M=preconditioner)
    residual = np.linalg.norm(matrix @ x - rhs)
    return x if residual <= CHECK_RTOL * np.linalg.norm(rhs) else None


def solve_gmres(transposed: csc_matrix, ones: np.ndarray, start: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(v, u)`` by GMRES, with an incomplete-LU preconditioner where plain GMRES stalls."""
    forward = transposed.T.tocsr()
    backward = transposed.tocsr()
    v, u = krylov(forward, ones), krylov(backward, start)
    if v is None or u is None:
        ilu = spilu(transposed.T.tocsc(), drop_tol=1e-5, fill_factor=20)
        shape = forward.shape
        if v is None:
            v = krylov(forward, ones, LinearOperator(shape, ilu.solve))
        if u is None:
            u = krylov(backward, start, LinearOperator(shape, lambda b: ilu.solve(b, "T")))
    if v is None or u is None:
        raise ShapeformError(
            f"GMRES did not reach a relative residual of {CHECK_RTOL:g} on {shape[0]:,} "
            f"states (try solver='lu')")
    return v, u


def solve_systems(transposed: csc_matrix, start: np.ndarray, solver: str = "auto"
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(v, u)``: ``v = (I - Q)^-1 1`` (expected steps from each state) and
    ``u = (I - Q)'^-1 mu0`` (expected visits), ``transposed = (I - Q)'`` in CSC form.

    Raises ShapeformError if ``I - Q`` is singular (a policy that never reaches the goal
    from some state) or the solution is not finite."""
    ones = np.ones(transposed.shape[0])
    try:
        if choose_solver(solver, transposed.shape[0]) == "lu":
            v, u = solve_lu(transposed, ones, start)
        else:
            v, u = solve_gmres(transposed, ones, start)
    except RuntimeError as exc:
        raise ShapeformError(
            f"the policy never reaches the shape from some placements ({exc})") from None
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(u)) and np.all(v >= 1.0 - 1e-6)):
        raise ShapeformError(
            "the chain is numerically singular under this policy (expected steps not "
            "finite: some placements almost never reach the shape)")
    return v, u
