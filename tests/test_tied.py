"""The tied gradient (``learn.tied``, ``tie_iterations``): ``Phi Phi^T grad`` against the
feature matrix built by brute force, an ascent direction, and an ascent whose first
iterations keep the table additive in the view's cells, then leave it."""

from __future__ import annotations

import numpy as np
import pytest

from shapeform.learn import run as runmod
from shapeform.learn.ascent import MaGradAscent
from shapeform.learn.config import TrainConfig
from shapeform.learn.tied import features, tie
from shapeform.task import N_ACTIONS, N_OBS


def _phi() -> np.ndarray:
    """``Phi`` by brute force: view ``y``'s cells read digit by digit."""
    phi = np.zeros((N_OBS, 25))
    for y in range(N_OBS):
        digits, rest = [], y
        for _ in range(8):
            digits.append(rest % 3)
            rest //= 3
        phi[y, [3 * k + c for k, c in enumerate(digits)]] = 1.0
        phi[y, 24] = 1.0
    return phi


def _residual(delta: np.ndarray, phi: np.ndarray) -> float:
    """How far ``delta`` (N_OBS x N_ACTIONS) is from the additive tables ``Phi w``."""
    w, *_ = np.linalg.lstsq(phi, delta, rcond=None)
    return float(np.abs(phi @ w - delta).max())


@pytest.mark.unit
def test_tie_is_phi_phi_transposed_and_an_ascent_direction():
    phi = _phi()
    assert all(list(np.flatnonzero(phi[y])) == sorted(features(y)) for y in (0, 1, 80, 6560))
    rng = np.random.default_rng(3)
    g = rng.normal(size=(2, N_OBS, N_ACTIONS))
    x = rng.normal(size=(2, N_OBS, N_ACTIONS))
    tied = tie(g)
    for t in range(2):
        np.testing.assert_allclose(tied[t], phi @ (phi.T @ g[t]), rtol=1e-12, atol=1e-9)
    assert float(np.sum(x * tie(g))) == pytest.approx(float(np.sum(g * tie(x))), rel=1e-9)
    assert float(np.sum(g * tied)) > 0.0
    sparse = np.zeros((1, N_OBS, N_ACTIONS))
    sparse[0, 4, 2] = 1.0    # one visited view: every view sharing a feature with it moves
    assert np.count_nonzero(tie(sparse)[0, :, 2]) == N_OBS
    assert np.count_nonzero(tie(sparse)[0, :, [0, 1, 3, 4]]) == 0


@pytest.mark.unit
def test_an_ascent_is_additive_while_tied_then_not():
    """With ``tie_iterations = 3`` and no floor, the table's change after 3 iterations is
    an additive table; after more it is not (the table's own gradient took over); without
    the option it is not additive after 3."""
    flat = {"shape": "line2", "world": "3x3", "seed": 1, "theta_range": 0.0,
            "restart_patience": 0, "estimate_steps": 20_000, "chains": 1}
    phi = _phi()

    def change_after(iterations: int, **more) -> np.ndarray:
        config = TrainConfig.from_flat({**flat, **more})
        learner = MaGradAscent(runmod.task_of(config), config)
        theta0 = learner.theta.copy()
        for _ in range(iterations):
            learner.iterate()
        return (learner.theta - theta0)[0]

    assert _residual(change_after(3, tie_iterations=3), phi) < 1e-8
    assert _residual(change_after(6, tie_iterations=3), phi) > 1e-3
    assert _residual(change_after(3), phi) > 1e-3
