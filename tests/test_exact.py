"""The exact chain (shapeform.exact): its value against Monte Carlo, against a brute-force
chain built from the contract's own ``reference`` functions and against a hand-solved
case; the adjoint gradient against finite differences; the optimum; the size refusal."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from shapeform import reference
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.exact import (
    build_chain,
    chain_size,
    check_size,
    exact_gradient,
    exact_steps,
    optimize,
)
from shapeform.exact.optimize import descend, descend_from, parametrisation, widening
from shapeform.policy import Policy, load_policy, save_policy, softmax
from shapeform.task import N_ACTIONS, N_OBS, Task, make_task
from shapeform.world import load_shape, load_world, parse_shape, parse_world

L_TROMINO = parse_shape("o.\noo", source="L-tromino")
LINE3 = parse_shape("ooo", source="line3")
RING_WORLD = parse_world("...\n.#.\n...", source="ring-3x3")


def task_of(world: str, shape: str = "line2") -> Task:
    return make_task(load_world(world), load_shape(shape))


def random_policy(task: Task, seed: int, tables: int, scale: float = 1.0) -> Policy:
    theta = np.random.default_rng(seed).normal(0.0, scale, (tables, N_OBS, N_ACTIONS))
    if tables == 1:
        theta = np.repeat(theta, task.n_agents, axis=0)
    return Policy(theta=theta, method="test")


def assert_matches_simulation(task: Task, exact: float, policy: Policy | None,
                              episodes: int, seed: int = 7) -> None:
    mc = steps_to_goal(task, policy, episodes, seed)
    assert mc.censored == 0
    assert abs(mc.mean - exact) < 4 * mc.sem, (exact, mc.mean, mc.sem)


# --- independent computations ----------------------------------------------------------

def brute_force_steps(task: Task, probs: np.ndarray) -> float:
    """E[steps] from a dense chain enumerated with ``reference.observe/step/is_goal`` (the
    plain reading of SEMANTICS.md); ``probs[i]`` is agent ``i``'s float[6561, 5] table."""
    world, shape, n = task.world, task.shape, task.n_agents
    states = list(itertools.permutations(world.free_cells(), n))
    index = {s: k for k, s in enumerate(states)}
    size = len(states)
    goal = np.array([reference.is_goal(world, shape, list(s)) for s in states])
    matrix = np.zeros((size, size))
    for k, s in enumerate(states):
        if goal[k]:
            continue
        codes = reference.observe(world, list(s))
        for acts in itertools.product(range(N_ACTIONS), repeat=n):
            p = math.prod(probs[i][codes[i], a] for i, a in enumerate(acts))
            matrix[k, index[tuple(reference.step(world, list(s), list(acts)))]] += p
    assert np.allclose(matrix[~goal].sum(axis=1), 1.0)
    q = matrix[np.ix_(~goal, ~goal)]
    v = np.linalg.solve(np.eye(q.shape[0]) - q, np.ones(q.shape[0]))
    return float(v.sum() / size)


def test_hand_solved_corridor():
    """line2 in a 1x3 corridor: only the two placements with the middle cell empty are not
    goals. From (left, right), agent 0 moving right forms the pair; else agent 1 moving
    left does (in that order), so P(goal in one step) = a + (1 - a) b with a, b the
    probabilities of those two moves. Uniform: 9/25 per step, E = (2/6)(25/9) = 25/27."""
    task = task_of("3x1")
    assert exact_steps(task) == pytest.approx(25 / 27, rel=1e-12)
    policy = random_policy(task, seed=3, tables=2, scale=2.0)
    probs = softmax(policy.theta)
    at_left = sum(2 * 3**k for k in (0, 1, 2, 4, 5, 6, 7))  # all blocked but E
    at_right = sum(2 * 3**k for k in (0, 1, 2, 3, 4, 5, 6))  # all blocked but W
    first = probs[0, at_left, 1] + (1 - probs[0, at_left, 1]) * probs[1, at_right, 3]
    second = probs[0, at_right, 3] + (1 - probs[0, at_right, 3]) * probs[1, at_left, 1]
    assert exact_steps(task, policy) == pytest.approx((1 / first + 1 / second) / 6, rel=1e-12)


def test_every_placement_a_goal_takes_no_step():
    task = task_of("2x1")
    assert exact_steps(task) == 0.0
    assert not np.any(exact_gradient(task, np.ones((1, N_OBS, N_ACTIONS)))[1])


@pytest.mark.parametrize("world, shape, tables", [
    (RING_WORLD, load_shape("line2"), 1),
    (load_world("3x3"), load_shape("line2"), 2),
    (load_world("3x3"), L_TROMINO, 3),
])
def test_agrees_with_brute_force_chain(world, shape, tables):
    task = make_task(world, shape)
    policy = random_policy(task, seed=5, tables=tables, scale=1.5)
    expected = brute_force_steps(task, softmax(policy.theta))
    assert exact_steps(task, policy) == pytest.approx(expected, rel=1e-10)
    assert exact_steps(task) == pytest.approx(
        brute_force_steps(task, np.full((task.n_agents, N_OBS, N_ACTIONS), 0.2)), rel=1e-10)


def test_transition_rows_are_distributions():
    """Every (placement, joint action) goes somewhere: the slots of a transient row plus
    the joint actions that reach a goal account for all 5**n joint actions."""
    chain = build_chain(make_task(load_world("4x4"), L_TROMINO))
    ja = chain.n_joint_actions
    to_goal = (chain.successor < 0).sum(axis=1)
    in_row = np.bincount(np.repeat(np.arange(chain.n_transient), ja)[chain.slot >= 0],
                         minlength=chain.n_transient)
    assert np.all(in_row + to_goal == ja)
    assert chain.n_states == math.perm(16, 3)
    assert chain.goal.sum() == 3 * 3 * math.factorial(3)  # 3x3 anchors, 3! orders


# --- against Monte Carlo -----------------------------------------------------------------

@pytest.mark.parametrize("world, shape, episodes", [
    (load_world("3x3"), load_shape("line2"), 20_000),
    (load_world("5x5"), load_shape("line2"), 20_000),
    (load_world("4x4"), L_TROMINO, 4_000),
    (load_world("center-block"), load_shape("line2"), 4_000),
])
def test_uniform_value_matches_simulation(world, shape, episodes):
    task = make_task(world, shape)
    assert_matches_simulation(task, exact_steps(task), None, episodes)


@pytest.mark.parametrize("world, shape, tables", [
    (load_world("5x5"), load_shape("line2"), 1),
    (load_world("5x5"), load_shape("line2"), 2),
    (load_world("4x4"), LINE3, 3),
])
def test_random_softmax_value_matches_simulation(world, shape, tables):
    task = make_task(world, shape)
    policy = random_policy(task, seed=11, tables=tables)
    assert_matches_simulation(task, exact_steps(task, policy), policy, 10_000)


def test_gmres_agrees_with_lu():
    task = make_task(load_world("4x4"), LINE3)
    chain = build_chain(task)
    policy = random_policy(task, seed=2, tables=3)
    lu = exact_steps(task, policy, chain=chain, solver="lu")
    assert exact_steps(task, policy, chain=chain, solver="gmres") == pytest.approx(lu, rel=1e-9)


# --- gradient ----------------------------------------------------------------------------

@pytest.mark.parametrize("world, shape, tables", [
    ("3x3", load_shape("line2"), 1),
    ("5x5", load_shape("line2"), 1),
    ("5x5", load_shape("line2"), 2),
    ("3x3", L_TROMINO, 3),
])
def test_gradient_matches_finite_differences(world, shape, tables):
    task = make_task(load_world(world), shape)
    chain = build_chain(task)
    rng = np.random.default_rng(4)
    theta = rng.normal(0.0, 1.0, (tables, N_OBS, N_ACTIONS))
    value, grad = exact_gradient(task, theta, chain=chain)
    assert value == pytest.approx(exact_steps(task, Policy(theta=theta), chain=chain))
    eps = 1e-5
    for _ in range(12):
        t, a = rng.integers(tables), rng.integers(N_ACTIONS)
        y = chain.codes[rng.integers(chain.codes.size)]
        step = np.zeros_like(theta)
        step[t, y, a] = eps
        up = exact_steps(task, Policy(theta=theta + step), chain=chain)
        down = exact_steps(task, Policy(theta=theta - step), chain=chain)
        assert grad[t, y, a] == pytest.approx((up - down) / (2 * eps), rel=1e-5, abs=1e-8)
    unseen = np.setdiff1d(np.arange(N_OBS), chain.codes)
    assert not np.any(grad[:, unseen])


def test_shared_gradient_is_sum_of_agents():
    task = task_of("5x5")
    theta = np.random.default_rng(8).normal(0.0, 1.0, (1, N_OBS, N_ACTIONS))
    _, shared = exact_gradient(task, theta)
    _, own = exact_gradient(task, np.repeat(theta, 2, axis=0))
    assert np.allclose(shared[0], own.sum(axis=0), rtol=1e-10, atol=1e-14)


# --- optimisation ------------------------------------------------------------------------

@pytest.mark.parametrize("shared", [True, False])
def test_optimised_policy_is_better_and_matches_simulation(shared, tmp_path):
    task = task_of("3x3")
    result = optimize(task, restarts=2, seed=1, shared=shared)
    assert result.values.shape == (2,) and result.value == result.values.min()
    assert result.value < exact_steps(task) / 5
    path = tmp_path / "best.npz"
    save_policy(path, result.policy)
    policy = load_policy(path)
    assert policy.n_agents == task.n_agents
    assert np.all(policy.theta.max(axis=-1) - policy.theta.min(axis=-1) <= 2 * result.bound)
    assert exact_steps(task, policy) == pytest.approx(result.value, rel=1e-9)
    assert_matches_simulation(task, result.value, policy, 20_000)
    again = optimize(task, restarts=2, seed=1, shared=shared)
    assert np.array_equal(again.values, result.values)


def test_optimised_shared_table_serves_every_agent():
    task = task_of("5x5")
    result = optimize(task, restarts=1, seed=0, shared=True)     # the continuation
    assert result.policy.shared and result.policy.theta.shape[0] == 1   # one table, kept once
    assert result.policy.n_agents == task.n_agents
    assert result.value < 4.0 < exact_steps(task)
    unseen = np.ones(N_OBS, dtype=bool)
    unseen[build_chain(task).codes] = False
    assert np.all(result.policy.theta[:, unseen] == 1.0)


def test_the_continuation_leaves_the_basin_the_direct_descent_falls_into():
    """From the uniform policy, the descent in the full box ends in a worse basin than the
    continuation through widening boxes (restart 0 of ``optimize``), which reaches 10/9
    on line2 in 3x3; ``continuation=False`` is the direct descent from random tables."""
    assert widening(8.0) == [1.0, 2.0, 4.0, 8.0] and widening(3.0) == [1.0, 2.0, 3.0]
    assert widening(0.5) == [0.5]
    task = task_of("3x3")
    chain = build_chain(task)
    param = parametrisation(chain, True)
    direct = descend(chain, param, np.zeros(param.size), 8.0, 1000, 1e-10, "auto")[1]
    found = optimize(task, restarts=1, chain=chain)
    assert found.bound == 8.0 and found.value == pytest.approx(10 / 9, rel=1e-5)
    assert direct > found.value * 1.02
    old = optimize(task, restarts=2, seed=0, chain=chain, continuation=False)
    rng = np.random.default_rng(0)
    x0 = np.clip(rng.normal(0.0, 1.0, param.size), -8.0, 8.0)
    assert old.values[0] == descend(chain, param, x0, 8.0, 1000, 1e-10, "auto")[1]


def test_descending_from_a_policy_finds_its_basins_optimum():
    """From a random softmax table the descent improves on it; from an optimum it stays."""
    task = task_of("3x3")
    chain = build_chain(task)
    rng = np.random.default_rng(4)
    start = Policy(theta=np.repeat(rng.normal(0, 1, (1, N_OBS, N_ACTIONS)), 2, axis=0))
    polished, value, iterations = descend_from(chain, start)
    assert iterations > 0 and value < exact_steps(task, start, chain=chain)
    assert exact_steps(task, polished, chain=chain) == pytest.approx(value, rel=1e-9)
    _, again, _ = descend_from(chain, polished)
    assert again == pytest.approx(value, rel=1e-6)


# --- refusals ----------------------------------------------------------------------------

def test_refuses_chains_over_the_limit():
    task = task_of("7x7", "square4")
    size = chain_size(task)
    assert (size.states, size.joint_actions) == (math.perm(49, 4), 625)
    with pytest.raises(ShapeformError) as err:
        exact_steps(task)
    message = str(err.value)
    assert "\n" not in message and f"{size.size:,}" in message
    with pytest.raises(ShapeformError):
        check_size(task_of("5x5"), max_size=14_999)
    assert check_size(task_of("5x5"), max_size=15_000).size == 15_000


def test_refuses_a_policy_that_never_reaches_the_goal():
    task = task_of("3x3")
    theta = np.zeros((2, N_OBS, N_ACTIONS))
    theta[..., 4] = 1.0
    frozen = Policy(theta=theta, kind="q", epsilon=0.0)
    with pytest.raises(ShapeformError, match="never reaches"):
        exact_steps(task, frozen)
    with pytest.raises(ShapeformError, match="tables"):
        exact_steps(task_of("3x3", "square4"), random_policy(task, 0, tables=2))


# --- the command line --------------------------------------------------------------------

def test_exact_command_values_optimises_and_refuses(tmp_path, capsys):
    """``shapeform exact``: the uniform value as JSON; ``--optimize`` writes a policy that
    ``eval`` scores as its exact value (within sampling error) and ``exact --policy``
    values the same; bad input is one line and exit status 2."""
    from shapeform.cli import main

    assert main(["exact", "--shape", "line2", "--world", "3x3", "--json"]) == 0
    uniform = json.loads(capsys.readouterr().out)
    assert uniform["exact_steps"] == pytest.approx(exact_steps(task_of("3x3")), rel=1e-12)
    assert uniform["states"] == 72 and uniform["joint_actions"] == 25
    best = tmp_path / "best.npz"
    assert main(["exact", "--shape", "line2", "--world", "3x3", "--optimize", "--restarts",
                 "3", "--out", str(best), "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    assert found["best"] <= found["median"] <= found["worst"] and len(found["values"]) == 3
    assert found["best"] < uniform["exact_steps"]
    assert main(["exact", "--policy", str(best), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["exact_steps"] == pytest.approx(found["best"])
    assert main(["eval", "--policy", str(best), "--episodes", "4000", "--seed", "7",
                 "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert abs(sim["mean"] - found["best"]) < 4 * sim["sem"]
    for bad in (["--shape", "square4", "--world", "7x7"],
                ["--shape", "line2", "--world", "3x3", "--optimize"]):
        assert main(["exact", *bad]) == 2
        err = capsys.readouterr().err
        assert err.startswith("shapeform: error:") and err.count("\n") == 1
