"""GMAA* and GMAA*-ICE (planners/gmaa.py), their Bayesian-game solvers and heuristics:
against brute force on random small Dec-POMDPs, against optimal-values.txt on the shared
benchmarks, and on the shape-formation model."""

from __future__ import annotations

import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shapeform.cli import main
from shapeform.decpomdp.dpomdp_file import read_dpomdp, write_dpomdp
from shapeform.decpomdp.model import DecPOMDP, coo_sorted, dectiger, shape_formation_model
from shapeform.decpomdp.planners import brute_force, evaluate_policy, gmaa
from shapeform.decpomdp.planners.bayesian_game import (
    BayesianGame,
    components,
    ranked_policies,
    solve_am,
    solve_exact,
)
from shapeform.decpomdp.planners.forward import Clock, Forward, OutOfTime
from shapeform.decpomdp.planners.gmaa import _Search
from shapeform.decpomdp.planners.heuristics import Heuristic
from shapeform.decpomdp.planners.partial_policy import Node
from shapeform.errors import ShapeformError
from shapeform.world import load_shape, load_world

SHARED = Path(__file__).resolve().parents[2] / "shared" / "decpomdp"
needs_shared = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"the shared benchmark files are not at {SHARED}"
)


def optimal_value(problem: str, discount: str, horizon: int) -> float:
    """The row of optimal-values.txt (discount compared as written in the file)."""
    for line in (SHARED / "optimal-values.txt").read_text().splitlines()[1:]:
        name, d, h, v = line.split()
        if name == problem and d == discount and int(h) == horizon:
            return float(v)
    raise KeyError((problem, discount, horizon))


# -- random models ----------------------------------------------------------------------


def random_model(seed: int, n_states: int, n_act: tuple[int, int],
                 n_obs: tuple[int, int], sparse: bool) -> DecPOMDP:
    """A random two-agent Dec-POMDP; ``sparse``: some T and O entries are zero (so some
    histories never occur and clustering has work to do)."""
    rng = np.random.default_rng(seed)
    JA, JO = n_act[0] * n_act[1], n_obs[0] * n_obs[1]

    def dist(shape):
        x = rng.random(shape)
        if sparse:
            x *= rng.random(shape) < 0.5
            x[..., 0] += 1e-3 * (x.sum(axis=-1) == 0)
        return x / x.sum(axis=-1, keepdims=True)

    T, O = dist((JA, n_states, n_states)), dist((JA, n_states, JO))
    reward = rng.integers(-5, 6, size=(JA, n_states)).astype(float)
    ti, tj, tk = np.nonzero(T)
    oi, oj, ok = np.nonzero(O)
    start = dist((n_states,))
    return DecPOMDP(
        agents=("0", "1"), states=tuple(f"s{k}" for k in range(n_states)),
        actions=tuple(tuple(f"a{k}" for k in range(n)) for n in n_act),
        observations=tuple(tuple(f"o{k}" for k in range(n)) for n in n_obs),
        discount=float(rng.choice([1.0, 0.9])), start=start,
        trans=coo_sorted(ti, tj, tk, T[ti, tj, tk]), obs=coo_sorted(oi, oj, ok, O[oi, oj, ok]),
        reward=reward, name=f"random{seed}")


@st.composite
def small_problems(draw):
    h = draw(st.integers(1, 3))
    n_states = draw(st.integers(2, 3))
    max_obs = 2 if h == 3 else 3
    n_act = (draw(st.integers(2, 3)), draw(st.integers(2, 3)))
    n_obs = (draw(st.integers(2, max_obs)), draw(st.integers(2, max_obs)))
    model = random_model(draw(st.integers(0, 2**31)), n_states, n_act, n_obs,
                         draw(st.booleans()))
    return model, h


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_problems(), st.sampled_from(["qmdp", "qpomdp", "qbg"]),
       st.sampled_from(["gmaa", "gmaa-ice"]))
def test_gmaa_exact_equals_brute_force_and_am_never_exceeds_it(problem, heuristic, solver):
    model, h = problem
    optimum = brute_force(model, h).value
    exact = gmaa(model, h, solver=solver, heuristic=heuristic)
    assert exact.finished and exact.stats["certified"]
    assert exact.value == pytest.approx(optimum, abs=1e-9)
    assert evaluate_policy(model, exact.policy, h) == pytest.approx(exact.value, abs=1e-9)
    am = gmaa(model, h, solver=solver, heuristic=heuristic, bg_solver="am", restarts=2)
    assert not am.stats["certified"]
    assert am.value <= optimum + 1e-9
    assert evaluate_policy(model, am.policy, h) == pytest.approx(am.value, abs=1e-9)
    # decomposing, without deepening, seeded with the AM policy: the same optimum, from a
    # lower bound at least the seed's value
    seeded = gmaa(model, h, solver=solver, heuristic=heuristic, deepen=False,
                  seeds=[am.policy], decompose=True)
    assert seeded.stats["certified"]
    assert seeded.value == pytest.approx(optimum, abs=1e-9)
    assert seeded.stats["seeded_lower"] >= am.value - 1e-9
    assert evaluate_policy(model, seeded.policy, h) == pytest.approx(optimum, abs=1e-9)


def block_model(seed: int) -> DecPOMDP:
    """A random two-agent model of two blocks of two states that it never leaves, where
    both agents see which block the new state is in (block 0: observation 0; block 1:
    observation 1 or 2, drawn per agent), so from stage 1 on the type graph splits."""
    rng = np.random.default_rng(seed)
    S, JA, JO = 4, 4, 9
    T = np.zeros((JA, S, S))
    O = np.zeros((JA, S, JO))
    for ja in range(JA):
        for s in range(S):
            block = s // 2
            T[ja, s, 2 * block:2 * block + 2] = rng.dirichlet(np.ones(2))
        for s in range(S):
            if s < 2:
                O[ja, s, 0] = 1.0
            else:
                p0, p1 = rng.dirichlet(np.ones(2)), rng.dirichlet(np.ones(2))
                O[ja, s, [4, 5, 7, 8]] = np.outer(p0, p1).reshape(-1)
    ti, tj, tk = np.nonzero(T)
    oi, oj, ok = np.nonzero(O)
    return DecPOMDP(
        agents=("0", "1"), states=tuple(f"s{k}" for k in range(S)),
        actions=(("a0", "a1"), ("a0", "a1")), observations=(("o0", "o1", "o2"),) * 2,
        discount=1.0, start=rng.dirichlet(np.ones(S)),
        trans=coo_sorted(ti, tj, tk, T[ti, tj, tk]), obs=coo_sorted(oi, oj, ok, O[oi, oj, ok]),
        reward=rng.integers(-5, 6, size=(JA, S)).astype(float), name=f"blocks{seed}")


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("solver", ["gmaa", "gmaa-ice"])
def test_decomposition_into_components_equals_brute_force(seed, solver):
    model = block_model(seed)
    optimum = brute_force(model, 3).value
    for deepen in (True, False):
        result = gmaa(model, 3, solver=solver, heuristic="qbg", deepen=deepen,
                      decompose=True)
        assert result.stats["certified"]
        assert result.value == pytest.approx(optimum, abs=1e-9)
        assert evaluate_policy(model, result.policy, 3) == pytest.approx(optimum, abs=1e-9)
    plain = gmaa(model, 3, solver=solver, heuristic="qmdp", deepen=False, decompose=True)
    assert plain.stats["components_solved"] > 0
    default = gmaa(model, 3, solver=solver, heuristic="qmdp", deepen=False)
    assert default.stats["components_solved"] == 0
    assert default.value == pytest.approx(optimum, abs=1e-9)
    assert plain.value == pytest.approx(optimum, abs=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_a_decomposed_node_gets_its_best_completion(seed):
    """Each stage-1 node (first joint action a) of a block model, decomposed with no lower
    bound, is offered its best completion: a policy worth exactly the offered value, and
    the best over a is the optimum."""
    model = block_model(seed)
    optimum = brute_force(model, 3).value
    best = -math.inf
    for a0, a1 in itertools.product(range(2), repeat=2):
        search = _Search(model, 3, "gmaa-ice", "qbg", "exact", 2, 0, Clock(None), None, None,
                         decompose=True)
        root = Node(0, None, None, 0.0, math.inf)
        search._materialise(root)
        beta = (np.array([a0]), np.array([a1]))
        child = Node(1, root, beta, root.reward_game.value(*beta), math.inf)
        root.pending += 1
        search._materialise(child)
        parts = components(search._heuristic_game(child))
        assert len(parts) == 2
        search._decompose(child, parts)
        value = search.lower
        assert evaluate_policy(model, search._policy(), 3) == pytest.approx(value, abs=1e-9)
        best = max(best, value)
    assert best == pytest.approx(optimum, abs=1e-9)


@settings(max_examples=12, deadline=None)
@given(small_problems())
def test_heuristics_are_ordered_upper_bounds(problem):
    model, h = problem
    optimum = brute_force(model, h).value
    fw = Forward(model, h, None)
    roots = {kind: Heuristic(fw, kind).q(0, model.start[None])[0].max()
             for kind in ("qmdp", "qpomdp", "qbg")}
    assert roots["qmdp"] >= roots["qpomdp"] - 1e-9
    assert roots["qpomdp"] >= roots["qbg"] - 1e-9
    assert roots["qbg"] >= optimum - 1e-9
    # a memo shared with horizon h + 1 (keyed by stages to go) gives the same values
    for kind in ("qpomdp", "qbg"):
        longer = Heuristic(Forward(model, h + 1, None), kind)
        longer.q(0, model.start[None])
        shared = Heuristic(fw, kind, memo=longer.memo)
        fresh = Heuristic(fw, kind)
        for t in range(h):
            beliefs = np.random.default_rng(t).dirichlet(np.ones(model.n_states), size=2)
            assert shared.q(t, beliefs) == pytest.approx(fresh.q(t, beliefs), abs=1e-9)


# -- Bayesian games -------------------------------------------------------------------


def random_game(seed: int) -> BayesianGame:
    rng = np.random.default_rng(seed)
    n0, n1 = rng.integers(1, 4), rng.integers(1, 4)
    a0, a1 = rng.integers(1, 4), rng.integers(1, 4)
    pairs = [(x, y) for x in range(n0) for y in range(n1) if rng.random() < 0.7] or [(0, 0)]
    t0, t1 = (np.array(v, dtype=np.int64) for v in zip(*pairs))
    payoff = rng.normal(size=(len(pairs), a0, a1))
    return BayesianGame((int(n0), int(n1)), t0, t1, payoff)


def all_values(game: BayesianGame) -> list[float]:
    a0, a1 = game.n_actions
    out = []
    for b0 in itertools.product(range(a0), repeat=game.n_types[0]):
        for b1 in itertools.product(range(a1), repeat=game.n_types[1]):
            out.append(game.value(np.array(b0), np.array(b1)))
    return out


@pytest.mark.parametrize("seed", range(30))
def test_bg_solvers_against_enumeration(seed):
    game = random_game(seed)
    values = sorted(all_values(game), reverse=True)
    exact = solve_exact(game)
    assert exact.value == pytest.approx(values[0], abs=1e-12)
    assert game.value(exact.beta0, exact.beta1) == pytest.approx(exact.value, abs=1e-12)
    assert solve_exact(game, lower=values[0] + 1e-6) is None
    am = solve_am(game, np.random.default_rng(seed), restarts=3)
    assert am.value <= values[0] + 1e-12
    assert game.value(am.beta0, am.beta1) == pytest.approx(am.value, abs=1e-12)
    ranked = list(ranked_policies(game, lambda: -math.inf))
    assert [r.value for r in ranked] == pytest.approx(values, abs=1e-9)
    assert all(game.value(r.beta0, r.beta1) == pytest.approx(r.value, abs=1e-9)
               for r in ranked)
    cut = values[len(values) // 2]
    above = list(ranked_policies(game, lambda: cut))
    assert len(above) == sum(v > cut + 1e-12 for v in values)


# -- DecTiger and the shared benchmarks -------------------------------------------------


@pytest.mark.parametrize("solver,heuristic,horizon,value", [
    ("gmaa", "qmdp", 3, 5.190812499999996),   # Q_MDP without ICE is slow from h = 4
    ("gmaa", "qpomdp", 4, 4.802755156249994),
    ("gmaa", "qbg", 4, 4.802755156249994),
    ("gmaa-ice", "qmdp", 4, 4.802755156249994),
    ("gmaa-ice", "qpomdp", 4, 4.802755156249994),
    ("gmaa-ice", "qbg", 4, 4.802755156249994),
])
def test_dectiger(solver, heuristic, horizon, value):
    result = gmaa(dectiger(), horizon, solver=solver, heuristic=heuristic)
    assert result.stats["certified"] and result.stats["gap"] == 0
    assert result.value == pytest.approx(value, abs=1e-6)


def test_clustering_keeps_the_value_and_shrinks_the_games():
    plain = gmaa(dectiger(), 5, solver="gmaa", heuristic="qbg")
    ice = gmaa(dectiger(), 5, solver="gmaa-ice", heuristic="qbg")
    assert ice.value == pytest.approx(plain.value, abs=1e-9)
    assert ice.stats["max_types"] < plain.stats["max_types"]


def test_time_limit_reports_a_certified_gap():
    result = gmaa(dectiger(), 5, solver="gmaa", heuristic="qmdp", time_limit=0.2)
    assert not result.finished and not result.stats["certified"]
    st_ = result.stats
    assert st_["upper_bound"] >= OPTIMUM_TIGER_5 - 1e-9 >= result.value - 1e-9
    assert st_["gap"] == pytest.approx(st_["upper_bound"] - result.value)


OPTIMUM_TIGER_5 = 7.026450983203114
"""DecTiger's optimum at h = 5 (``optimal-values.txt``; ``test_known_optima`` checks it)."""


@pytest.mark.parametrize("solver,heuristic", [("gmaa", "qmdp"), ("gmaa-ice", "qbg")])
def test_a_stop_at_any_point_keeps_the_bounds_around_the_optimum(monkeypatch, solver,
                                                                 heuristic):
    """The deadline passing at the k-th clock check, for k from the root's bounding, its
    seeding (the deepening run) to the search proper: the upper bound is never below the
    optimum, nor the value above it (a stop while the root was being seeded once reported
    the incumbent's value as the upper bound), and the gap is their difference."""
    checks = {"left": 0}

    class Deadline(Clock):
        def check(self) -> None:
            checks["left"] -= 1
            if checks["left"] < 0:
                raise OutOfTime

    monkeypatch.setattr(gmaa_module(), "Clock", Deadline)
    stopped = 0
    for k in (0, 5, 30, 60, 150, 400, 900, 3000):
        checks["left"] = k
        result = gmaa(dectiger(), 5, solver=solver, heuristic=heuristic, time_limit=60)
        st_ = result.stats
        assert st_["upper_bound"] >= OPTIMUM_TIGER_5 - 1e-9, k
        assert result.value <= OPTIMUM_TIGER_5 + 1e-9, k
        assert st_["gap"] == pytest.approx(st_["upper_bound"] - result.value), k
        if result.finished:
            assert result.value == pytest.approx(OPTIMUM_TIGER_5, abs=1e-9)
        stopped += not result.finished
    assert stopped >= 4


def gmaa_module():
    """The module ``gmaa`` lives in (the package's name ``gmaa`` is the function)."""
    return sys.modules[gmaa.__module__]


def test_deepening_seeds_the_lower_bound_with_the_shorter_optimum():
    result = gmaa(dectiger(), 4, solver="gmaa-ice", heuristic="qbg")
    st_ = result.stats
    assert st_["deepen_certified"]
    assert st_["deepen_value"] == pytest.approx(5.190812499999996, abs=1e-9)
    plain = gmaa(dectiger(), 4, solver="gmaa-ice", heuristic="qbg", deepen=False)
    assert "deepen_value" not in plain.stats
    assert result.value == pytest.approx(plain.value, abs=1e-9)
    assert result.stats["certified"] and plain.stats["certified"]


def test_a_table_incumbent_is_returned_at_its_exact_value():
    model, h = dectiger(), 3
    opt = brute_force(model, h)
    search = _Search(model, h, "gmaa-ice", "qbg", "exact", 2, 0, Clock(None), None, None)
    search._offer_table(opt.policy)
    assert search.lower == pytest.approx(opt.value, abs=1e-9)
    policy = search._policy()
    assert evaluate_policy(model, policy, h) == pytest.approx(opt.value, abs=1e-9)
    # a worse policy does not replace it
    search._offer_table([{}, {}])
    assert search._policy() is policy
    # a run seeded with the optimum keeps its value and certifies it
    seeded = gmaa(model, h, deepen=False, seeds=[opt.policy])
    assert seeded.stats["seeded_lower"] == pytest.approx(opt.value, abs=1e-9)
    assert seeded.stats["certified"] and seeded.value == pytest.approx(opt.value, abs=1e-9)


def test_bad_settings_are_user_errors():
    for kwargs in ({"solver": "gmaa*"}, {"heuristic": "qx"}, {"bg_solver": "x"},
                   {"restarts": 0}):
        with pytest.raises(ShapeformError):
            gmaa(dectiger(), 2, **kwargs)


SMALL_TARGETS = [("dectiger", "1", h) for h in (2, 3, 5)] + \
    [("recycling", "0.9", h) for h in (2, 3, 4, 5)] + [("GridSmall", "1", h) for h in (2, 3)]


@needs_shared
@pytest.mark.parametrize("problem,discount,horizon", SMALL_TARGETS)
def test_published_optima(problem, discount, horizon):
    model = read_dpomdp(SHARED / f"{problem}.dpomdp")
    result = gmaa(model, horizon, solver="gmaa-ice", heuristic="qbg", discount=float(discount))
    assert result.stats["certified"]
    assert result.value == pytest.approx(optimal_value(problem, discount, horizon), abs=1e-6)


LONG_TARGETS = [("DecTiger", "dectiger", "1", 6),
                ("recycling", "recycling", "0.8999999761581421", 10),
                ("GridSmall", "GridSmall", "1", 4), ("GridSmall", "GridSmall", "1", 5),
                ("Grid3x3corners", "Grid3x3corners", "1", 2),
                ("Grid3x3corners", "Grid3x3corners", "1", 3),
                ("Grid3x3corners", "Grid3x3corners", "1", 4)]


@pytest.mark.slow
@needs_shared
@pytest.mark.parametrize("problem,file,discount,horizon", LONG_TARGETS)
def test_published_optima_long(problem, file, discount, horizon):
    model = read_dpomdp(SHARED / f"{file}.dpomdp")
    result = gmaa(model, horizon, solver="gmaa-ice", heuristic="qbg", discount=float(discount),
                  time_limit=600)
    assert result.stats["certified"]
    assert result.value == pytest.approx(optimal_value(problem, discount, horizon), abs=1e-6)


# -- shape formation --------------------------------------------------------------------


@pytest.fixture(scope="module")
def line2_3x3():
    return shape_formation_model(load_world("3x3"), load_shape("line2"))


def test_gmaa_am_passes_one_on_line2_3x3_h2(line2_3x3):
    result = gmaa(line2_3x3, 2, solver="gmaa", heuristic="qmdp", bg_solver="am")
    assert result.value > 1
    assert evaluate_policy(line2_3x3, result.policy, 2) == pytest.approx(result.value)


def test_line2_3x3_h4_certified_optimum(line2_3x3):
    """The h = 3 optimum extended by an exact last stage reaches the Q_BG root bound, so
    the h = 4 optimum is certified at once; it beats GMAA-AM (and the h = 3 optimum)."""
    exact = gmaa(line2_3x3, 4, solver="gmaa-ice", heuristic="qbg", time_limit=300)
    assert exact.stats["certified"]
    assert exact.value == pytest.approx(231 / 72, abs=1e-9)
    assert exact.stats["deepen_value"] == pytest.approx(159 / 72, abs=1e-9)
    assert evaluate_policy(line2_3x3, exact.policy, 4) == pytest.approx(exact.value, abs=1e-9)
    am = gmaa(line2_3x3, 4, solver="gmaa", heuristic="qmdp", bg_solver="am")
    assert am.value <= exact.value + 1e-9


def test_line2_3x3_h2_certified_optimum_beats_the_approximations(line2_3x3):
    from shapeform.decpomdp.planners import jesp

    exact = gmaa(line2_3x3, 2, solver="gmaa-ice", heuristic="qpomdp")
    assert exact.stats["certified"]
    assert exact.value == pytest.approx(29 / 24)
    for approx in (jesp(line2_3x3, 2, restarts=2, time_limit=3),
                   gmaa(line2_3x3, 2, solver="gmaa", bg_solver="am")):
        assert approx.value <= exact.value + 1e-9


# -- the command line -------------------------------------------------------------------


@pytest.fixture
def tiger_file(tmp_path):
    path = tmp_path / "tiger.dpomdp"
    write_dpomdp(dectiger(), path)
    return path


def test_cli_solve_writes_a_policy_that_value_evaluates(tiger_file, tmp_path, capsys):
    out = tmp_path / "policy.json"
    assert main(["dpomdp", "solve", str(tiger_file), "--solver", "gmaa-ice", "--heuristic",
                 "qbg", "--horizon", "4", "--json", "--policy-out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["value"] == pytest.approx(4.802755156249994)
    assert data["stats"]["certified"] and data["stats"]["upper_bound"] == data["value"]
    assert {"nodes_expanded", "open", "lower_bound", "gap"} <= set(data["stats"])
    assert main(["dpomdp", "value", str(tiger_file), "--policy", str(out), "--horizon", "4",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["value"] == pytest.approx(4.802755156249994)
    # the policy as an incumbent: the search starts at its value
    assert main(["dpomdp", "solve", str(tiger_file), "--solver", "gmaa", "--horizon", "4",
                 "--no-deepen", "--decompose", "--incumbent", str(out), "--json",
                 "--quiet"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["stats"]["seeded_lower"] == pytest.approx(4.802755156249994)
    assert data["stats"]["certified"] and "deepen_value" not in data["stats"]


def test_cli_am_text(tiger_file, capsys):
    assert main(["dpomdp", "solve", str(tiger_file), "--solver", "gmaa", "--bg-solver", "am",
                 "--heuristic", "qmdp", "--restarts", "3", "--horizon", "3"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("gmaa-am h=3: value") and "not certified" in out


def test_cli_bad_input_exits_2(tiger_file, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "shapeform-history-policy", "agents": 3}')
    cases = [
        ["dpomdp", "solve", str(tiger_file), "--solver", "gmaa", "--horizon", "2",
         "--restarts", "0"],
        ["dpomdp", "solve", str(tiger_file), "--solver", "gmaa", "--horizon", "2",
         "--heuristic", "qx"],
        ["dpomdp", "value", str(tiger_file), "--policy", str(bad), "--horizon", "2"],
        ["dpomdp", "solve", str(tiger_file), "--solver", "jesp", "--horizon", "2",
         "--incumbent", str(tmp_path / "none.json")],
        ["dpomdp", "solve", str(tiger_file), "--solver", "gmaa", "--horizon", "2",
         "--incumbent", str(bad)],
        ["dpomdp", "value", str(tiger_file), "--policy", str(tmp_path / "none.json"),
         "--horizon", "2"],
    ]
    for argv in cases:
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        assert code == 2
        err = capsys.readouterr().err.strip()
        assert err and "\n" not in err
