"""GPOMDP (ALGORITHMS.md section 1): the fast all-agents estimate equals the dense one of
the spec, the kernel equals its twin, and the estimate converges to Baxter & Bartlett's
exact ``grad_beta eta`` on a chain small enough to write down."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from shapeform.kernels import gpomdp as kernel
from shapeform.kernels.rules import Training
from shapeform.learn.gpomdp import GpomdpEstimator, block_length, chain_buffers, chain_plan
from shapeform.policy import cumulative, softmax
from shapeform.reference import gpomdp as ref
from shapeform.reference.simulator import continuing_run, is_goal, observe, step
from shapeform.seeding import TRAIN, stream_state
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world


def _task(world: str, shape: str):
    return make_task(load_world(world), load_shape(shape))


def _theta(seed: int, tables: int, scale: float = 1.0) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, scale, size=(tables, N_OBS, N_ACTIONS))


def _counts(task, cum, n_steps, beta, block, state, dvec=None, dmean=None, batches=1):
    counts = np.zeros((task.n_agents, N_OBS * N_ACTIONS))
    if dvec is None:
        dvec, dmean = np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS))
    sums = np.zeros(batches)
    goals = kernel.gpomdp_counts(
        task.kernel(), cum, n_steps, Training(0, 0, 0), beta, block,
        np.array([state], dtype=np.uint64), counts, (dvec, dmean, sums),
        chain_buffers(task, beta, n_steps))
    return counts, goals, sums


@pytest.mark.parametrize("world,shape,beta", [("3x3", "line2", 0.5), ("3x3", "line2", 0.9),
                                              ("4x4", "square4", 0.5), ("3x1", "line2", 0.0)])
def test_fast_estimate_equals_the_dense_computation(world, shape, beta):
    task = _task(world, shape)
    theta = _theta(1, task.n_agents)
    key = (3, 1)
    n_steps = 600
    fast = GpomdpEstimator(task, beta, seed=11).estimate(theta, n_steps, key)
    state = int(stream_state(11, TRAIN, *key, 0)[0])
    cells, rewards, _ = continuing_run(task, cumulative(softmax(theta)), False, n_steps, state)
    assert sum(rewards) == fast.goals > 0
    dense = ref.naive_gpomdp(theta, beta, cells, rewards)
    np.testing.assert_allclose(fast.grad, dense, rtol=0, atol=1e-12)


def test_kernel_equals_twin_across_block_boundaries():
    task = _task("3x3", "line2")
    theta = _theta(2, 2, 2.0)
    cum = cumulative(softmax(theta))
    state = 987654321
    # beta small enough that 13-step blocks are exact to rounding (0.01**13 = 1e-26)
    counts, goals, _ = _counts(task, cum, 1000, 0.01, 13, state)
    twin, twin_goals, _ = ref.gpomdp_counts(task, cum, 1000, 0.01, state)
    assert goals == twin_goals
    np.testing.assert_allclose(counts, twin, rtol=1e-13, atol=1e-15)
    counts, goals, _ = _counts(task, cum, 1000, 0.6, block_length(0.6), state)
    twin, twin_goals, _ = ref.gpomdp_counts(task, cum, 1000, 0.6, state)
    np.testing.assert_allclose(counts, twin, rtol=1e-13, atol=1e-15)
    grad = np.zeros_like(theta)
    kernel.combine(counts, softmax(theta), False, 1000, grad)
    np.testing.assert_allclose(grad, ref.combine(twin, softmax(theta), False, 1000), atol=1e-15)


def test_shared_table_gradient_is_the_sum_of_the_agents_gradients():
    task = _task("3x3", "line2")
    theta = _theta(3, 1)
    shared = GpomdpEstimator(task, 0.5, seed=4, shared=True).estimate(theta, 500, (0,))
    copies = np.repeat(theta, task.n_agents, axis=0)
    own = GpomdpEstimator(task, 0.5, seed=4).estimate(copies, 500, (0,))
    np.testing.assert_allclose(shared.grad[0], own.grad.sum(axis=0), atol=1e-14)


def test_direction_terms_sum_to_the_dot_product():
    task = _task("4x4", "square4")
    theta = _theta(5, 4)
    direction = _theta(6, 4)
    est = GpomdpEstimator(task, 0.5, seed=1).estimate(theta, 20_000, (0,), direction)
    assert est.p == pytest.approx(float(np.vdot(est.grad, direction)))
    probs = softmax(theta)
    dmean = (probs * direction).sum(axis=-1)
    _, _, sums = _counts(task, cumulative(probs), 20_000, 0.5, block_length(0.5),
                         int(stream_state(1, TRAIN, 0, 0)[0]), direction.reshape(4, -1),
                         dmean, batches=20)
    assert sums.sum() / 20_000 == pytest.approx(est.p, rel=1e-9, abs=1e-15)
    assert np.isfinite(est.p_se) and est.p_se > 0


def test_chains_split_the_length_and_combine_weighted_by_length():
    assert chain_plan((7,), 10, 3) == [((7, 0), 4), ((7, 1), 3), ((7, 2), 3)]
    task = _task("3x3", "line2")
    theta = _theta(8, 2)
    est = GpomdpEstimator(task, 0.5, seed=2, chains=2).estimate(theta, 801, (1,))
    one = GpomdpEstimator(task, 0.5, seed=2)
    a = one.estimate(theta, 401, (1,))  # chain 0 of (1,) is stream (1, 0)
    cum = cumulative(softmax(theta))
    counts_b, goals_b, _ = _counts(task, cum, 400, 0.5, block_length(0.5),
                                   int(stream_state(2, TRAIN, 1, 1)[0]))
    grad_b = np.zeros_like(theta)
    kernel.combine(counts_b, softmax(theta), False, 400, grad_b)
    np.testing.assert_allclose(est.grad, (401 * a.grad + 400 * grad_b) / 801, atol=1e-14)
    assert est.goals == a.goals + goals_b


def test_sparse_chain_counts_add_up_to_the_dense_sum_bit_for_bit():
    """A chain sends back only its nonzero counts; added in chain order they equal the
    chains' dense counts added in chain order, exactly."""
    task = _task("5x5", "square4")
    theta = _theta(9, 4)
    cum = cumulative(softmax(theta))
    dense = np.zeros((4, N_OBS * N_ACTIONS))
    for c, length in enumerate((700, 700, 600)):
        counts, _, _ = _counts(task, cum, length, 0.8, block_length(0.8),
                               int(stream_state(3, TRAIN, 5, c)[0]))
        dense += counts
    grad = np.zeros_like(theta)
    kernel.combine(dense, softmax(theta), False, 2000, grad)
    est = GpomdpEstimator(task, 0.8, seed=3, chains=3).estimate(theta, 2000, (5,))
    assert np.array_equal(est.grad, grad)


# --- the exact gradient on a chain small enough to write down ---------------------------

def exact_grad_beta_eta(world_name: str, theta: np.ndarray, beta: float) -> np.ndarray:
    """Baxter & Bartlett's ``grad_beta eta = pi' (grad P) J_beta`` for the continuing chain.

    The chain's state is the configuration a step reaches (before any reset), its reward
    ``r(x) = [x is a goal]``. From ``x`` the group observes and acts in ``S = x``, or, if
    ``x`` is a goal, in a fresh uniform random start ``S``; then ``x' = step(S, u)``.
    """
    world, shape = load_world(world_name), load_shape("line2")
    n = shape.n
    states = list(itertools.permutations(world.free_cells(), n))
    index = {s: k for k, s in enumerate(states)}
    probs = softmax(theta)
    m = len(states)
    r = np.array([float(is_goal(world, shape, s)) for s in states])

    def successors(x):  # (weight of S given x, S)
        if r[index[x]]:
            return [(1.0 / m, s) for s in states]
        return [(1.0, x)]

    joint = list(itertools.product(range(N_ACTIONS), repeat=n))
    P = np.zeros((m, m))
    for x in states:
        for w, s in successors(x):
            ys = observe(world, s)
            for u in joint:
                pu = np.prod([probs[i, ys[i], u[i]] for i in range(n)])
                P[index[x], index[tuple(step(world, s, u))]] += w * pu
    evals, evecs = np.linalg.eig(P.T)
    pi = np.real(evecs[:, np.argmin(np.abs(evals - 1.0))])
    pi /= pi.sum()
    J = np.linalg.solve(np.eye(m) - beta * P, r)
    grad = np.zeros_like(theta)
    for x in states:
        for w, s in successors(x):
            ys = observe(world, s)
            for u in joint:
                pu = np.prod([probs[i, ys[i], u[i]] for i in range(n)])
                weight = pi[index[x]] * w * pu * J[index[tuple(step(world, s, u))]]
                for i in range(n):
                    score = -probs[i, ys[i]].copy()
                    score[u[i]] += 1.0
                    grad[i, ys[i]] += weight * score
    return grad


@pytest.mark.parametrize("world", ["2x2", "3x1"])
def test_estimate_converges_to_the_exact_gradient(world):
    task = _task(world, "line2")
    theta = _theta(9, 2, 0.7)
    beta = 0.6
    exact = exact_grad_beta_eta(world, theta, beta)
    assert np.abs(exact).max() > 1e-3
    est = GpomdpEstimator(task, beta, seed=3)
    errors = []
    for n_steps in (1_000, 30_000, 1_000_000):
        runs = [est.estimate(theta, n_steps, (n_steps, k)).grad for k in range(4)]
        errors.append(max(np.linalg.norm(g - exact) for g in runs) / np.linalg.norm(exact))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.04  # about 0.02 measured; the error falls as 1/sqrt(T)
