"""The best memoryless softmax policy of a small task, by exact gradient descent.

Minimises the exact expected steps to goal ``E(theta)`` (``shapeform.exact.value``) with
its exact gradient (``shapeform.exact.gradient``) by L-BFGS-B, from ``restarts`` random
starting tables, and keeps the best.

Parameters: only the rows of observation codes that occur in a non-goal placement (for a
table per agent: that *this* agent observes there); every other row keeps ``theta = 1``.

Floor under every action's probability: each parameter is bounded to ``[-bound, bound]``
(L-BFGS-B box bounds), so every action has probability at least
``1 / (1 + 4 exp(2 bound))`` (``bound = 8``: about 2.8e-8; 4: 8.4e-5). Why: the support
of ``Q`` is then the same for every admissible policy, namely that of the uniform policy, whose chain
``build_chain`` has checked to be absorbing (a goal is reachable from every placement).
So ``I - Q`` stays invertible and ``E`` finite and smooth on the whole box: a line search
can never step into a policy that freezes the group (all agents waiting) or cycles forever.
The optimum over the box approaches the unconstrained infimum as ``bound`` grows.

Continuation (the default): every restart descends in a widening box, ``[-b, b]`` for
``b = 1, 2, 4, ...`` below ``bound`` and then ``bound`` itself, each stage from the last
stage's optimum. A narrow box smooths the landscape (every policy near the uniform one), and
its optimum moves continuously as the box widens, so the descent follows it out of the
near-uniform policies instead of falling into whichever basin the full box's gradient points
at first: on line2 in 5x5, the direct descent from the uniform policy at bound 4 ends at
3.4456 steps, the continuation at 3.1691 (and at bound 8, 3.16334, where 4 of 20 direct
random restarts got).

Restarts: restart 0 starts at the uniform policy (``theta = 0``), restart ``r > 0`` from
``theta ~ Normal(0, init_scale)`` clipped to the box, drawn from
``numpy.random.default_rng(seed)`` in restart order, so a seed gives the same restarts on
any machine.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.exact.chain import MAX_SIZE, Chain, build_chain
from shapeform.exact.gradient import value_and_gradient
from shapeform.policy import Policy, task_metadata
from shapeform.task import N_ACTIONS, N_OBS, Task

DEFAULT_BOUND = 8.0
"""Box ``[-bound, bound]`` on every free parameter (probability floor about 2.8e-8)."""
DEFAULT_INIT_SCALE = 1.0
"""Standard deviation of the random starting tables."""


@dataclass(frozen=True, eq=False)
class OptimizeResult:
    """The best policy found and how every restart ended.

    policy:     the best restart's tables as a Policy (one table per agent; a shared
                table is repeated for every agent, as the learners write it).
    value:      its exact expected steps to goal (steps).
    values:     float64[restarts], each restart's final exact value, in restart order.
    iterations: int64[restarts], L-BFGS-B iterations of each restart.
    shared:     one table for all agents (else one per agent).
    bound:      the box on the free parameters.
    parameters: number of free parameters (rows x 5).
    seconds:    wall time of all restarts (not of building the chain).
    """

    policy: Policy
    value: float
    values: np.ndarray
    iterations: np.ndarray
    shared: bool
    bound: float
    parameters: int
    seconds: float


@dataclass(frozen=True, eq=False)
class Parametrisation:
    """Which compact rows ``(table, code index)`` are free; the rest stay at 1."""

    tables: int
    n_codes: int
    table_of: np.ndarray
    code_of: np.ndarray

    @property
    def size(self) -> int:
        return int(self.table_of.size * N_ACTIONS)

    def theta(self, x: np.ndarray) -> np.ndarray:
        """float64[T, K, 5] compact tables from the free parameters ``x``."""
        out = np.ones((self.tables, self.n_codes, N_ACTIONS))
        out[self.table_of, self.code_of] = x.reshape(-1, N_ACTIONS)
        return out

    def free(self, compact: np.ndarray) -> np.ndarray:
        """The free parameters of compact tables (or of their gradient), flat."""
        return compact[self.table_of, self.code_of].ravel()


def parametrisation(chain: Chain, shared: bool) -> Parametrisation:
    """Free rows: codes seen by some agent (shared), or by each agent (per agent)."""
    seen = chain.seen.any(axis=0, keepdims=True) if shared else chain.seen
    table_of, code_of = np.nonzero(seen)
    return Parametrisation(int(seen.shape[0]), int(chain.codes.size), table_of, code_of)


def full_policy(chain: Chain, compact: np.ndarray) -> Policy:
    """A Policy (one table per agent, 6561 rows of ones but the chain's codes)."""
    theta = np.ones((compact.shape[0], N_OBS, N_ACTIONS))
    theta[:, chain.codes, :] = compact
    return Policy(theta=theta, method="exact", agents=chain.n_agents,
                  **task_metadata(chain.task))


def descend(chain: Chain, param: Parametrisation, x0: np.ndarray, bound: float,
            max_iter: int, tol: float, solver: str) -> tuple[np.ndarray, float, int]:
    """One L-BFGS-B run from ``x0``: ``(x, E(x), iterations)``."""
    # imported here, not with the module: scipy.optimize takes about 0.13 s to import,
    # which every command line call would pay (``shapeform exact`` without --optimize too)
    from scipy.optimize import Bounds, minimize

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        value, grad = value_and_gradient(chain, param.theta(x), solver)
        return value, param.free(grad)

    if x0.size == 0:
        return x0, fun(x0)[0], 0
    result = minimize(fun, x0, jac=True, method="L-BFGS-B", bounds=Bounds(-bound, bound),
                      options={"maxiter": max_iter, "ftol": tol, "gtol": 1e-9})
    return result.x, float(result.fun), int(result.nit)


def descend_from(chain: Chain, policy: Policy, shared: bool = True,
                 bound: float = DEFAULT_BOUND, max_iter: int = 1000, tol: float = 1e-10,
                 solver: str = "auto") -> tuple[Policy, float, int]:
    """L-BFGS-B on the exact value from ``policy``'s tables (each row shifted so that its
    largest entry is ``bound``, then clipped to the box): the optimum of the basin the
    policy is in, ``(policy, value, iterations)``. With ``shared``, agent 0's table."""
    tables = policy.theta[:1] if shared else policy.per_agent()
    compact = tables[:, chain.codes, :]
    compact = np.clip(compact - compact.max(axis=2, keepdims=True) + bound, -bound, bound)
    param = parametrisation(chain, shared)
    x, value, iterations = descend(chain, param, param.free(compact), bound, max_iter, tol,
                                   solver)
    return full_policy(chain, param.theta(x)), value, iterations


def widening(bound: float) -> list[float]:
    """The boxes of a continuation to ``bound``: 1, 2, 4, ... below it, then ``bound``."""
    boxes = []
    b = 1.0
    while b < bound:
        boxes.append(b)
        b *= 2.0
    return [*boxes, float(bound)]


def optimize(task: Task, *, restarts: int = 20, seed: int = 0, shared: bool = True,
             bound: float = DEFAULT_BOUND, init_scale: float = DEFAULT_INIT_SCALE,
             max_iter: int = 1000, tol: float = 1e-10, chain: Chain | None = None,
             solver: str = "auto", max_size: int = MAX_SIZE,
             continuation: bool = True) -> OptimizeResult:
    """The best memoryless policy found by ``restarts`` L-BFGS-B runs on the exact value.

    ``shared``: one table for all agents, else one per agent. ``tol``: L-BFGS-B's relative
    reduction ``ftol``. ``chain``: the task's prebuilt chain (else built, up to
    ``max_size``). ``solver``: as ``exact_steps``. ``continuation``: each restart descends
    in the widening boxes of ``widening(bound)`` (restart 0 from the uniform policy), else
    once in the full box from random tables only (how version 0.2 optimised).
    Deterministic for ``seed``; ``values[r]``, ``iterations[r]``: restart ``r``'s last
    stage's value and every stage's iterations."""
    if restarts < 1:
        raise ShapeformError(f"optimize: restarts must be at least 1, not {restarts}")
    chain = build_chain(task, max_size) if chain is None else chain
    param = parametrisation(chain, shared)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    boxes = widening(bound) if continuation else [float(bound)]
    runs = []
    for r in range(restarts):
        x0 = rng.normal(0.0, init_scale, param.size)
        x = np.zeros(param.size) if continuation and r == 0 else x0
        total = 0
        for b in boxes:
            x, value, iterations = descend(chain, param, np.clip(x, -b, b), b, max_iter, tol,
                                           solver)
            total += iterations
        runs.append((x, value, total))
    values = np.array([r[1] for r in runs])
    best = int(np.argmin(values))
    return OptimizeResult(
        policy=full_policy(chain, param.theta(runs[best][0])), value=float(values[best]),
        values=values, iterations=np.array([r[2] for r in runs], dtype=np.int64),
        shared=shared, bound=bound, parameters=param.size,
        seconds=time.perf_counter() - start)
