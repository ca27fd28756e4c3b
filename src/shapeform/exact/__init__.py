"""Ground truth for small tasks: exact expected steps to goal, its gradient, the optimum.

An episode under a memoryless policy (each agent's action drawn from its observation
alone) is an absorbing Markov chain over ordered agent placements, goals absorbing.
From the uniformly random start ``mu0`` the expected number of steps to goal is

    E = mu0' (I - Q)^-1 1,

``Q`` the transitions among non-goal placements: the exact value that
``shapeform.evaluate.steps_to_goal`` estimates by Monte Carlo.

- ``chain``: the policy-independent structure, built once per task (refused over
  ``MAX_SIZE`` placements x joint actions; ``chain_size`` tells without building).
- ``linear``: the two sparse solves (LU; GMRES for chains too big to factor).
- ``value``: ``exact_steps``, the exact value of a policy.
- ``gradient``: ``exact_gradient``, ``dE/dtheta`` by the adjoint method.
- ``optimize``: ``optimize``, the best memoryless softmax policy by L-BFGS-B restarts.

Example::

    task = make_task(load_world("5x5"), load_shape("line2"))
    chain = build_chain(task)
    exact_steps(task, chain=chain)            # 27.2658 (uniform policy)
    result = optimize(task, restarts=20, seed=0, chain=chain)
    result.value, result.values               # best and every restart's value
    save_policy("best.npz", result.policy)
"""

from shapeform.exact.chain import MAX_SIZE, Chain, ChainSize, build_chain, chain_size, check_size
from shapeform.exact.gradient import exact_gradient, value_and_gradient
from shapeform.exact.optimize import OptimizeResult, optimize
from shapeform.exact.value import Solution, compact_probabilities, exact_steps, solve

__all__ = [
    "MAX_SIZE", "Chain", "ChainSize", "OptimizeResult", "Solution", "build_chain",
    "chain_size", "check_size", "compact_probabilities", "exact_gradient", "exact_steps",
    "optimize", "solve", "value_and_gradient",
]
