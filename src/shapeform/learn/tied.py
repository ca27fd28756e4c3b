"""The tied gradient (``tie_iterations``, off by default): an ascent's first iterations
move the table as an additive model of the view would move.

A table row is indexed by the view ``y = sum_k c_k 3**k`` (cell ``k``'s content ``c_k``:
empty, agent, blocked). The additive tables are those of the form

    theta[y, u] = b[u] + sum_k w[k, c_k(y), u]

(one logit per action for each cell's content, plus a bias): the set of tables ``Phi w``
for the 0/1 feature matrix ``Phi`` (6561 x 25: the 24 features "cell ``k`` holds ``c``"
and a constant). The gradient of ``J(theta0 + Phi w)`` with respect to ``w`` is
``Phi^T grad``, and the table moves along ``Phi Phi^T grad`` (``tie``): a direction
in which every view's row changes as the features it shares with the views the group
visited say, so that a rule learnt in the visited views (an agent at the left wall moves
down) holds in every view with the same feature. ``Phi Phi^T`` is symmetric and positive
semi-definite, so ``grad . tie(grad) >= 0``: an ascent direction of ``J`` itself, which the
line search tests with GPOMDP's own directional estimates (``Estimate.p``, along the
direction taken). After ``tie_iterations`` iterations an ascent goes on with the table's
own gradient. (A policy network over the one-hot view, as the deep-RL peers train,
generalises across views in the same way; the table alone learns only the rows it visits.)
"""

from __future__ import annotations

import numpy as np

from shapeform.task import N_ACTIONS, N_OBS

CELLS = 8
CONTENTS = 3


def tie(grad: np.ndarray) -> np.ndarray:
    """``Phi Phi^T grad`` for each table of ``grad`` (float64[tables, N_OBS, N_ACTIONS]): row
    ``y`` of the result is the sum, over the 25 features of ``y`` (each cell's content and
    the constant), of the feature's total gradient over every view that has it."""
    tables = grad.shape[0]
    # axis j of the cube is cell 7 - j (C order: the last cell varies slowest)
    cube = grad.reshape((tables,) + (CONTENTS,) * CELLS + (N_ACTIONS,))
    out = np.broadcast_to(cube.sum(axis=tuple(range(1, CELLS + 1)), keepdims=True),
                          cube.shape).copy()
    for axis in range(1, CELLS + 1):
        others = tuple(a for a in range(1, CELLS + 1) if a != axis)
        out += cube.sum(axis=others, keepdims=True)
    return out.reshape(tables, N_OBS, N_ACTIONS)


def features(y: int) -> list[int]:
    """The features of view ``y`` as indices ``3 k + c_k`` (0-23), and 24 (the constant):
    ``Phi``'s row ``y`` (for tests and readers: ``tie`` never builds ``Phi``)."""
    return [CONTENTS * k + (y // CONTENTS**k) % CONTENTS for k in range(CELLS)] + [24]
