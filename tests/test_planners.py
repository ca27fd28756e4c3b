"""Dec-POMDP planners (ALGORITHMS.md section 7) on DecTiger, the shared benchmarks and the
shape-formation model."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import pytest

from shapeform import reference
from shapeform.decpomdp.dpomdp_file import read_dpomdp
from shapeform.decpomdp.model import dectiger, shape_formation_model
from shapeform.decpomdp.planners import (
    DicepsConfig,
    all_histories,
    best_response,
    brute_force,
    diceps,
    evaluate_policy,
    jesp,
    memoryless_value,
    solve,
)
from shapeform.errors import ShapeformError
from shapeform.world import load_shape, load_world

SHARED = Path(__file__).resolve().parents[2] / "shared" / "decpomdp"
needs_shared = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"the shared benchmark files are not at {SHARED}"
)
OPTIMUM_TIGER_3 = 5.1908125


def optimal_value(problem: str, discount: float, horizon: int) -> float:
    for line in (SHARED / "optimal-values.txt").read_text().splitlines()[1:]:
        name, d, h, v = line.split()
        if name == problem and float(d) == discount and int(h) == horizon:
            return float(v)
    raise KeyError((problem, discount, horizon))


@pytest.fixture(scope="module")
def tiger():
    return dectiger()


@pytest.fixture(scope="module")
def line2_3x3():
    world, shape = load_world("3x3"), load_shape("line2")
    return world, shape, shape_formation_model(world, shape)


def test_always_listen_is_minus_two_per_step(tiger):
    policy = [{key: 0 for key in all_histories(2, 3)} for _ in range(2)]
    assert evaluate_policy(tiger, policy, 3) == pytest.approx(-6)


def test_brute_force_equals_naive_enumeration(tiger):
    keys = all_histories(2, 2)
    best = max(
        evaluate_policy(tiger, [dict(zip(keys, p0)), dict(zip(keys, p1))], 2)
        for p0 in itertools.product(range(3), repeat=3)
        for p1 in itertools.product(range(3), repeat=3)
    )
    assert brute_force(tiger, 2).value == pytest.approx(best, abs=1e-12)


@pytest.mark.parametrize("horizon, value", [(1, -2), (2, -4), (3, OPTIMUM_TIGER_3)])
def test_brute_force_dectiger(tiger, horizon, value):
    result = brute_force(tiger, horizon)
    assert result.finished and result.value == pytest.approx(value, abs=1e-6)
    assert evaluate_policy(tiger, result.policy, horizon) == pytest.approx(result.value)


@needs_shared
@pytest.mark.parametrize("problem, file, discount, horizon", [
    ("DecTiger", "dectiger", 1, 2),
    ("DecTiger", "dectiger", 1, 3),
    ("GridSmall", "GridSmall", 1, 2),
    ("GridSmall", "GridSmall", 0.9, 2),
    ("recycling", "recycling", 1, 2),
    ("recycling", "recycling", 1, 3),
    ("recycling", "recycling", 0.9, 2),
])
def test_brute_force_reproduces_the_published_optima(problem, file, discount, horizon):
    model = read_dpomdp(SHARED / f"{file}.dpomdp")
    result = brute_force(model, horizon, discount=discount)
    assert result.value == pytest.approx(optimal_value(problem, discount, horizon), abs=1e-6)


@needs_shared
def test_brute_force_broadcast_channel():
    model = read_dpomdp(SHARED / "broadcastChannel.dpomdp")
    assert brute_force(model, 2).value == pytest.approx(2, abs=1e-6)
    assert brute_force(model, 3).value == pytest.approx(2.99, abs=1e-6)


@needs_shared
@pytest.mark.slow
def test_brute_force_grid3x3corners_h2():
    """About 5 minutes on one core: 9,765,625 candidates for agent 0."""
    model = read_dpomdp(SHARED / "Grid3x3corners.dpomdp")
    result = brute_force(model, 2)
    assert result.finished
    assert result.value == pytest.approx(optimal_value("Grid3x3corners", 1, 2), abs=1e-6)


def test_jesp_stops_at_a_local_optimum_on_dectiger(tiger):
    result = jesp(tiger, 3, seed=0, restarts=1)
    assert result.finished and result.value < OPTIMUM_TIGER_3 - 1
    for agent in range(2):
        value, _ = best_response(tiger, result.policy, agent, 3)
        assert value <= result.value + 1e-9      # no single-agent deviation improves it


def test_jesp_keeps_the_optimum(tiger):
    optimum = brute_force(tiger, 3)
    result = jesp(tiger, 3, seed=0, restarts=1, initial=optimum.policy)
    assert result.value == pytest.approx(OPTIMUM_TIGER_3)


def test_jesp_exhaustive_and_dp_best_responses_agree(tiger):
    dp = jesp(tiger, 2, seed=3, restarts=3, response="dp")
    ex = jesp(tiger, 2, seed=3, restarts=3, response="exhaustive")
    assert [r["value"] for r in dp.stats["restarts"]] == pytest.approx(
        [r["value"] for r in ex.stats["restarts"]])


def test_diceps_defaults_reach_the_dectiger_optimum(tiger):
    assert DicepsConfig() == DicepsConfig(50, 10, 0.3, 50, 10, "exact", 100)
    result = diceps(tiger, 3, seed=0)
    assert len(result.stats["restart_best"]) == 10
    assert max(result.stats["restart_best"]) == pytest.approx(OPTIMUM_TIGER_3, abs=1e-6)
    assert evaluate_policy(tiger, result.policy, 3) == pytest.approx(result.value)


def test_diceps_sampled_evaluation_reports_an_exact_value(tiger):
    config = DicepsConfig(n_samples=20, n_best=5, iterations=10, restarts=1,
                          evaluation="sampled", n_eval=50)
    result = diceps(tiger, 2, seed=1, config=config)
    assert evaluate_policy(tiger, result.policy, 2) == pytest.approx(result.value)
    assert result.value <= -4 + 1e-9


def test_approximate_planners_pass_one_on_line2_3x3_h2(line2_3x3):
    _, _, model = line2_3x3
    result = jesp(model, 2, seed=0)
    assert result.value > 1
    assert evaluate_policy(model, result.policy, 2) == pytest.approx(result.value)


def test_planners_respect_the_time_limit(line2_3x3):
    _, _, model = line2_3x3
    for solver in ("brute", "jesp", "diceps"):
        start = time.perf_counter()
        result = solve(model, solver, 6, time_limit=0.5)
        assert time.perf_counter() - start < 5
        assert not result.finished


def test_memoryless_value_matches_the_simulator(line2_3x3):
    world, shape, model = line2_3x3
    rng = np.random.default_rng(0)
    probs = rng.dirichlet(np.ones(5), size=(2, 6561))
    horizon = 2

    def expected(positions, t):
        if t == horizon:
            return 0.0
        codes = reference.observe(world, positions)
        total = 0.0
        for a0, a1 in itertools.product(range(5), repeat=2):
            p = probs[0, codes[0], a0] * probs[1, codes[1], a1]
            new = reference.step(world, positions, [a0, a1])
            total += p * (float(reference.is_goal(world, shape, new)) + expected(new, t + 1))
        return total

    starts = list(itertools.permutations(world.free_cells(), 2))
    truth = np.mean([expected(list(s), 0) for s in starts])
    assert memoryless_value(model, probs, horizon) == pytest.approx(truth, abs=1e-12)


def test_memoryless_value_of_a_deterministic_policy_equals_its_history_form(tiger):
    rule = {0: 0, 1: 2}                 # listen after hear-left?? no: hear-left -> listen,
    probs = np.zeros((2, 2, 3))         # hear-right -> open-right
    for o, a in rule.items():
        probs[:, o, a] = 1
    first = np.zeros((2, 3))
    first[:, 0] = 1                     # listen first
    policy = [{(t, c): (0 if t == 0 else rule[c % 2]) for t, c in all_histories(2, 3)}
              for _ in range(2)]
    assert memoryless_value(tiger, probs, 3, initial_probs=first) == pytest.approx(
        evaluate_policy(tiger, policy, 3))


def test_uniform_random_policy_on_line2_3x3(line2_3x3):
    _, _, model = line2_3x3
    uniform = np.full((2, 6561, 5), 0.2)
    assert memoryless_value(model, uniform, 1) == pytest.approx(1 / 6)


def test_bad_inputs_are_user_errors(tiger):
    with pytest.raises(ShapeformError, match="horizon"):
        brute_force(tiger, 0)
    with pytest.raises(ShapeformError, match="unknown solver"):
        solve(tiger, "maa-star", 2)
    with pytest.raises(ShapeformError, match="observation rows"):
        memoryless_value(tiger, np.full((2, 5, 3), 1 / 3), 2)


def test_exact_evaluation_matches_the_simulator_on_5x5():
    world, shape = load_world("5x5"), load_shape("line2")
    model = shape_formation_model(world, shape)
    rng = np.random.default_rng(0)
    table: list[dict] = [{}, {}]

    def fill(key):  # a lazily drawn uniform random policy
        return int(rng.integers(5))

    horizon = 3
    value = evaluate_policy(model, table, horizon, fills=[fill, fill])
    index = [{int(c): k for k, c in enumerate(codes)} for codes in model.observation_codes]
    total = 0.0
    starts = list(itertools.permutations(world.free_cells(), 2))
    for start in starts:
        positions, hist = list(start), [0, 0]
        for t in range(horizon):
            positions = reference.step(world, positions, [table[i][(t, hist[i])] for i in (0, 1)])
            total += float(reference.is_goal(world, shape, positions))
            codes = reference.observe(world, positions)
            hist = [hist[i] * 49 + index[i][codes[i]] for i in (0, 1)]
    assert value == pytest.approx(total / len(starts), abs=1e-12)
