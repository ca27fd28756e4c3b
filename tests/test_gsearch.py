"""GSEARCH and CONJPOMDP (ALGORITHMS.md sections 2-3) on functions whose maximiser is known,
and the safeguards the published algorithm lacks."""

from __future__ import annotations

import numpy as np
import pytest

from shapeform.learn.gsearch import Probe, gsearch, polak_ribiere


def noisy_concave(x_star: float, noise: float, seed: int):
    """Probes of f(x) = -(x - x_star)^2 along d = 1 from 0: p = f'(s) + noise."""
    rng = np.random.default_rng(seed)

    def probe(s: float) -> Probe:
        return Probe(s, -2.0 * (s - x_star) + rng.normal(0.0, noise), eps=2 * noise)

    return probe


@pytest.mark.parametrize("x_star,s0", [(3.7, 0.01), (0.05, 1.0), (40.0, 0.5), (1.0, 1.0)])
def test_gsearch_finds_the_maximiser_of_a_noisy_concave_function(x_star, s0):
    for seed in range(20):
        result = gsearch(noisy_concave(x_star, 0.002, seed), s0)
        assert result.step == pytest.approx(x_star, rel=0.02, abs=0.01)
        assert not result.fired


def test_gsearch_is_exact_on_a_quadratic_without_noise():
    result = gsearch(lambda s: Probe(s, -2.0 * (s - 2.5)), 0.01)
    assert result.step == pytest.approx(2.5)
    # doubling 0.01 -> 0.02 -> ... until p < 0, then the secant zero
    assert [p.step for p in result.probes][:3] == [0.01, 0.02, 0.04]


def test_doubling_stops_at_s_max_and_says_so():
    result = gsearch(lambda s: Probe(s, 1.0), 0.1, s_max=10.0)
    assert result.fired == ["s_max"]
    assert result.step == pytest.approx(6.4)  # the largest step tried, still uphill
    result = gsearch(lambda s: Probe(s, 1.0), 0.1, max_brackets=3)
    assert result.fired == ["bracket"] and result.step == pytest.approx(0.8)


def test_halving_stops_at_s_min_and_stays_put():
    result = gsearch(lambda s: Probe(s, -1.0), 1.0, s_min=0.1)
    assert result.fired == ["s_min"]
    assert result.step == 0.0


def test_a_point_without_goals_counts_as_overshot():
    """The known failure: past some step the group never reaches the goal, every estimate
    is exactly 0, and a sign test 'p < eps' with eps = 0 would double forever."""

    def probe(s: float) -> Probe:
        if s > 5.0:
            return Probe(s, 0.0, ok=False)  # dead: no goal, zero gradient
        return Probe(s, 1.0)

    result = gsearch(probe, 0.5)
    assert not result.fired
    assert 4.0 <= result.step <= 8.0 and result.minus.step == 4.0 and not result.plus.ok
    assert result.step == pytest.approx(6.0)  # midpoint: the dead end's p is not used


def test_polak_ribiere_direction():
    g = np.array([1.0, 0.0])
    h = np.array([1.0, 0.5])
    delta = np.array([0.5, 0.5])
    h_new, gamma, reset = polak_ribiere(g, h, delta)
    assert gamma == pytest.approx(((0.5 - 1.0) * 0.5 + 0.5 * 0.5) / 1.0)
    np.testing.assert_allclose(h_new, delta + gamma * h)
    assert not reset


def test_conjpomdp_resets_when_the_direction_turns_downhill():
    g = np.array([1.0, 0.0])
    h = np.array([-10.0, 1.0])          # an old direction pointing far away
    delta = np.array([0.0, 2.0])
    h_new, gamma, reset = polak_ribiere(g, h, delta)
    # gamma = (delta - g) . delta / g . g = 4 > 0 and h_new . delta = 12 > 0: no reset
    assert gamma == pytest.approx(4.0) and not reset
    np.testing.assert_allclose(h_new, delta + 4.0 * h)
    delta = np.array([2.0, 0.1])        # gamma = (1*2 + 0.01) / 1 > 0, h . delta < 0
    h_new, gamma, reset = polak_ribiere(g, h, delta)
    assert np.dot(delta + gamma * h, delta) < 0
    assert reset
    np.testing.assert_allclose(h_new, delta)
    assert np.dot(h_new, delta) > 0


def test_conjpomdp_maximises_a_concave_quadratic():
    """CONJPOMDP with GSEARCH on f(x) = -x'Ax/2 + b'x: conjugate directions reach the
    maximiser in about as many line searches as dimensions."""
    rng = np.random.default_rng(0)
    m = rng.normal(size=(5, 5))
    a = m @ m.T + 5 * np.eye(5)
    b = rng.normal(size=5)
    x_star = np.linalg.solve(a, b)

    def grad(x):
        return b - a @ x

    x = np.zeros(5)
    g = grad(x)
    h = g.copy()
    for _ in range(12):
        if g @ g < 1e-20:
            break
        x0, d = x.copy(), h.copy()
        result = gsearch(lambda s, x0=x0, d=d: Probe(s, float(grad(x0 + s * d) @ d)), 0.01)
        x = x0 + result.step * d
        delta = grad(x)
        h, _, _ = polak_ribiere(g, h, delta)
        g = delta
    np.testing.assert_allclose(x, x_star, atol=1e-6)


def test_the_cg_rules_pr_plus_and_steepest():
    g, h = np.array([1.0, 0.0]), np.array([1.0, 0.0])
    delta = np.array([0.5, 0.1])            # gamma = (delta - g) . delta / g.g = -0.24
    h_pr, gamma, reset = polak_ribiere(g, h, delta, "pr")
    assert gamma < 0 and not reset and np.allclose(h_pr, delta + gamma * h)
    h_plus, _, reset = polak_ribiere(g, h, delta, "pr+")
    assert reset and np.array_equal(h_plus, delta)
    h_st, gamma, reset = polak_ribiere(g, h, np.array([2.0, 1.0]), "steepest")
    assert np.array_equal(h_st, [2.0, 1.0]) and gamma == 0.0 and not reset
