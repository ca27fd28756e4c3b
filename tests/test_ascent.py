"""MAGRADASCENT's parts: the ascent state, the T schedule and the restart controller, each
with its own checkpoint arrays; and the learner built from them."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from shapeform.learn import run as runmod
from shapeform.learn.ascent import MaGradAscent
from shapeform.learn.config import TrainConfig
from shapeform.learn.conjpomdp import (
    SEARCH_KEYS,
    AscentState,
    Search,
    conjpomdp_step,
    held,
    point,
)
from shapeform.learn.gpomdp import GpomdpEstimator
from shapeform.learn.restarts import RestartController
from shapeform.learn.tschedule import TSchedule


def _config(**flat) -> TrainConfig:
    return TrainConfig.from_flat({"shape": "line2", "world": "3x3", "seed": 1, **flat})


def test_an_ascent_state_round_trips_through_its_arrays():
    rng = np.random.default_rng(0)
    state = AscentState(*(rng.normal(size=(2, 4, 5)) for _ in range(3)),
                        np.array([1.0, 0.5]), np.array([3.0, 4.0]), 12.5, True)
    arrays = state.arrays()
    assert sorted(arrays) == sorted(SEARCH_KEYS)
    back = AscentState.from_arrays({f"x_{k}": v for k, v in arrays.items()}, prefix="x_")
    for k in SEARCH_KEYS:
        assert np.array_equal(getattr(back, k), getattr(state, k))
    arrays["theta"][0, 0, 0] = 99.0                      # copies, not views
    assert state.theta[0, 0, 0] != 99.0
    fresh = AscentState.fresh(np.ones((3, 4, 5)), 0.5)
    assert not fresh.started and math.isnan(fresh.steps_per_goal)
    assert np.all(fresh.step_len == 0.5) and np.all(np.isinf(fresh.last_gg))


def test_a_point_keeps_every_row_within_the_range_of_its_largest():
    theta0 = np.zeros((1, 2, 5))
    d = np.zeros((1, 2, 5))
    d[0, 0, 0], d[0, 1, 3] = 10.0, -10.0
    p = point(theta0, 1.0, d, 4.0)
    assert p[0, 0, 0] == 10.0 and np.all(p[0, 0, 1:] == 6.0)   # lifted to 10 - 4
    assert p[0, 1, 3] == -4.0 and np.all(p[0, 1, [0, 1, 2, 4]] == 0.0)
    assert np.array_equal(point(theta0, 1.0, d, 0.0), d)        # 0: no range


def test_the_t_schedule_aims_for_growing_goals_between_its_floor_and_cap():
    g = _config(goals_start=5, goals_growth=2, goals_per_estimate=40, t_min=1000,
                t_max=50_000, polish_t=4).gpomdp
    t = TSchedule(g)
    assert [t.goals(n) for n in (-1, 0, 1, 2, 3, 9)] == [5, 5, 10, 20, 40, 40]
    assert t.t(math.nan, 0, False) == 50_000                  # no goal seen yet: t_max
    assert t.t(10.0, 0, False) == 1000                        # 50 steps: the floor
    assert t.t(1000.0, 1, False) == 10_000 and t.t(1e6, 3, False) == 50_000
    t.t_scale = 4.0
    assert t.floor(True) == 4000 and t.floor(False) == 1000
    assert TSchedule(_config(estimate_steps=777).gpomdp).t(math.nan, 0, True) == 777
    flat = TSchedule(_config(goals_start=0, goals_per_estimate=40).gpomdp)
    assert flat.goals(0) == flat.goals(50) == 40
    fresh = TSchedule(g)
    fresh.load(t.arrays())
    assert fresh.t_scale == 4.0
    fresh.load({})                                            # a checkpoint from before
    assert fresh.t_scale == 1.0


def _ascent(spg: float) -> AscentState:
    state = AscentState.fresh(np.full((1, 2, 5), spg), 1.0)
    state.steps_per_goal, state.started = spg, True
    return state


def test_the_restart_controller_explores_then_polishes_the_best_stalled_ascent():
    """polish_after 2: the first two stalls restart (keeping the lower one), the third,
    worse than the kept one, goes back to it and polishes it; a polished stall restarts."""
    c = RestartController(_config(restart_patience=2, restart_tol=0.1, polish_after=2,
                                  polish_range=8.0).gpomdp)
    events: list[str] = []
    fresh = lambda: AscentState.fresh(np.ones((1, 2, 5)), 1.0)
    assert not c.due(5, started=False)
    c.progress(1, 100.0)
    c.progress(2, 95.0)                  # not 10 % better: no progress
    assert c.epoch_best_iteration == 1 and c.due(3, True) and not c.due(2, True)
    out = c.stalled(3, _ascent(100.0), fresh, events)
    assert not out.started and c.restarts == 1 and c.saved.steps_per_goal == 100.0
    assert c.epoch_start == 3 and c.into_ascent(4) == 0
    c.progress(5, 200.0)
    c.stalled(7, _ascent(200.0), fresh, events)          # worse: the saved one stays
    assert c.restarts == 2 and c.saved.steps_per_goal == 100.0
    c.progress(9, 300.0)
    back = c.stalled(11, _ascent(300.0), fresh, events)  # back to the kept ascent
    assert back.steps_per_goal == 100.0 and back.started and c.polishing and c.saved is None
    assert "back to the best stalled ascent" in events[-2] and "polish" in events[-1]
    restored = RestartController(c.config)
    restored.load(c.arrays())
    assert restored == c
    c.progress(12, 50.0)
    assert not c.stalled(14, back, fresh, events).started and not c.polishing
    assert c.restarts == 3 and c.best_stall == 50.0


def test_polish_again_polishes_each_new_lowest_unpolished_stall():
    """polish_again (issue 25): after the polished ascent stalls, a later ascent that
    stalls within restart_tol of the lowest unpolished stall is polished too, one above it
    restarts; the bar survives the checkpoint. Off, the polished stall is the bar and a
    later unpolished ascent never reaches it (the run polishes once), and the checkpoint
    has no ``best_rough``."""
    fresh = lambda: AscentState.fresh(np.ones((1, 2, 5)), 1.0)
    runs = {}
    for again in (False, True):
        c = RestartController(_config(restart_patience=1, restart_tol=0.01, polish_after=1,
                                      polish_range=12.0, polish_again=again).gpomdp)
        events: list[str] = []
        polished = []
        for k, spg in enumerate((10.0, 9.0, 8.0, 9.5, 8.5, 8.9)):  # 9.0 polished to 8.0
            if not c.polishing:
                c.epoch_best = math.inf
            c.progress(2 * k, spg)
            out = c.stalled(2 * k + 1, _ascent(spg), fresh, events)
            polished.append(c.polishing)
            if again and k == 4:
                restored = RestartController(c.config)
                restored.load(c.arrays())
                assert restored == c and restored.best_rough == 8.5
        runs[again] = polished, c
        assert out is not None
    assert runs[False][0] == [False, True, False, False, False, False]
    assert runs[True][0] == [False, True, False, False, True, False]
    assert runs[True][1].best_rough == 8.5 and runs[True][1].best_stall == 8.0
    assert "best_rough" not in runs[False][1].arrays()
    assert "best_rough" in runs[True][1].arrays()


def test_a_saved_ascent_survives_the_checkpoint():
    c = RestartController(_config(restart_patience=1, polish_after=1).gpomdp)
    c.progress(1, 10.0)
    c.stalled(2, _ascent(10.0), lambda: _ascent(math.nan), [])
    arrays = c.arrays()
    assert {f"saved_{k}" for k in SEARCH_KEYS} <= set(arrays)
    restored = RestartController(c.config)
    restored.load(arrays)
    assert restored.saved.steps_per_goal == 10.0 and restored.restarts == 1
    empty = RestartController(c.config)
    empty.load({})                      # version 0.1: no restarts
    assert empty == RestartController(c.config)


def test_the_projected_direction_leaves_out_what_the_floor_holds():
    """floor_mask: a row's largest entries lose a positive direction, entries at the floor
    (range 4 under the largest) a negative one; every other entry keeps its own. Along
    what is left, a point moves every entry the floor lets move, as far as the
    direction says, and never one it holds."""
    theta = np.array([[[3.0, -1.0, 0.5, 3.0, 2.0], [0.0, 0.0, 0.0, 0.0, 0.0]]])
    d = np.array([[[1.0, -2.0, 0.5, -1.0, 1.5], [1.0, -1.0, 2.0, -0.5, 0.0]]])
    kept = held(d, theta, 4.0)
    assert kept[0, 0].tolist() == [0.0, 0.0, 0.5, -1.0, 1.5]  # largest up, floor down: out
    assert kept[0, 1].tolist() == [0.0, -1.0, 0.0, -0.5, 0.0]  # a flat row: only down
    assert np.array_equal(held(-d, theta, 4.0)[0, 0], [-1.0, 2.0, -0.5, 0.0, -1.5])
    moved = point(theta, 0.5, kept, 4.0)
    assert np.array_equal(moved - theta, 0.5 * kept)          # nothing lifted or clipped
    full = point(theta, 0.5, d, 4.0)
    assert full[0, 0, 1] == full[0, 0, 0] - 4.0 and full[0, 0, 0] == 3.5   # d: all lifted


def test_floor_mask_changes_only_the_search_direction_and_is_off_by_default():
    """Off (the default), a seeded ascent is the plain one; on, the same seed's first
    search moves along the projected direction: from the flat tables of ones it only
    lowers entries (every entry is a row's largest), where the plain search raises some."""
    assert TrainConfig().gpomdp.floor_mask is False
    runs = {}
    for mask in (False, True):
        config = _config(anneal_start=0.5, theta_range=8.0, estimate_steps=5_000,
                         floor_mask=mask)
        learner = MaGradAscent(runmod.task_of(config), config)
        learner.iterate()
        runs[mask] = learner.theta.copy()
    plain = _config(anneal_start=0.5, theta_range=8.0, estimate_steps=5_000)
    again = MaGradAscent(runmod.task_of(plain), plain)
    again.iterate()
    assert np.array_equal(again.theta, runs[False])
    assert np.any(runs[False] > 1.0) and np.all(runs[True] <= 1.0)
    assert np.any(runs[True] < 1.0)


def test_an_annealed_floor_widens_from_its_start_and_from_the_initial_tables(tmp_path):
    """anneal_start: an ascent's range widens by anneal_rate per iteration up to
    theta_range, never from under the initial tables' widest row; the polished ascent's
    widens from theta_range to polish_range, from its first polished iteration (kept by
    the checkpoint); off (0), the ranges are fixed."""
    from shapeform.policy import Policy, save_policy

    config = _config(anneal_start=0.5, anneal_rate=0.25, theta_range=4.0, polish_range=8.0)
    task = runmod.task_of(config)
    learner = MaGradAscent(task, config)
    assert [learner.theta_range(n) for n in (0, 2, 14, 50)] == [0.5, 1.0, 4.0, 4.0]
    learner.iteration, learner.restarts.polish_start = 7, 4
    assert learner.polish_range() == 4.5
    learner.iteration = 100
    assert learner.polish_range() == 8.0
    restored = RestartController(learner.restarts.config)
    restored.load(learner.restarts.arrays())
    assert restored.polish_start == 4
    theta = np.ones((1, 6561, 5))
    theta[0, 3, 2] = 3.0                                  # a row 2 wide
    save_policy(tmp_path / "init.npz", Policy(theta=np.repeat(theta, 2, axis=0)))
    wide = MaGradAscent(task, config.replace(init_policy=str(tmp_path / "init.npz")))
    assert wide.theta_range(0) == 2.0 and wide.theta_range(4) == 3.0
    fixed = MaGradAscent(task, _config(anneal_start=0.0, theta_range=5.0))
    assert fixed.theta_range(0) == 5.0 and fixed.polish_range() == 8.0


def test_a_slow_zone_widens_the_annealed_floor_slowly_between_its_ranges():
    """anneal_slow_from/to: the annealed range widens by anneal_slow_rate between them and
    by anneal_rate elsewhere; off (the default), the ranges are the plain anneal's."""
    zone = _config(anneal_start=0.5, anneal_rate=0.5, anneal_slow_from=2.0,
                   anneal_slow_to=3.0, anneal_slow_rate=0.25, theta_range=5.0)
    learner = MaGradAscent(runmod.task_of(zone), zone)
    assert [learner.theta_range(n) for n in (0, 3, 4, 7, 8, 11, 50)] == \
        [0.5, 2.0, 2.25, 3.0, 3.5, 5.0, 5.0]
    plain = _config(anneal_start=0.5, anneal_rate=0.5, theta_range=5.0)
    off = MaGradAscent(runmod.task_of(plain), plain)
    assert TrainConfig().gpomdp.anneal_slow_from == 0.0
    assert [off.theta_range(n) for n in range(12)] == [min(5.0, 0.5 + 0.5 * n)
                                                      for n in range(12)]


def test_restart_range_restarts_from_the_first_ascents_point_at_that_range():
    """restart_range: the first ascent's state is kept at the end of its first iteration
    at that range; a restart goes on from it (and from its range schedule), and the
    checkpoint keeps it; off (the default), restarts start at the initial tables."""
    config = _config(anneal_start=0.5, anneal_rate=0.5, theta_range=3.0, restart_range=1.4,
                     estimate_steps=2_000, polish_range=0.0, restart_patience=5)
    task = runmod.task_of(config)
    learner = MaGradAscent(task, config)
    for _ in range(3):
        learner.iterate()
    arrays, n = learner.snapshot
    assert n == 2 and learner.theta_range(n) == 1.5        # iterations 0, 1, 2: 0.5, 1, 1.5
    learner.iterate()
    learner.restarts.epoch_start = learner.iteration
    again = learner._fresh()
    assert np.array_equal(again.theta, arrays["theta"]) and again.started
    assert learner.restarts.into_ascent(learner.iteration + 1) == 3
    back = MaGradAscent(task, config)
    back.load_state_arrays(learner.state_arrays())
    assert back.snapshot[1] == 2 and np.array_equal(back.snapshot[0]["h"], arrays["h"])
    assert back.restarts.offset == 3
    back.restarts.epoch_best_iteration = -5             # stalled, but at range 1.5
    assert back.restarts.due(back.iteration, True) and not back._widened()
    assert back.theta_range(back.restarts.into_ascent(back.iteration + 3)) == 3.0
    plain = MaGradAscent(task, config.replace(restart_range=0.0))
    for _ in range(3):
        plain.iterate()
    assert TrainConfig().gpomdp.restart_range == 0.0 and plain.snapshot is None
    assert np.array_equal(plain._fresh().theta, np.ones_like(plain.theta))
    assert plain.restarts.offset == 0 and "snapshot_n" not in plain.state_arrays()


def test_one_conjpomdp_step_moves_the_block_and_updates_its_direction():
    config = _config(shape="line2", world="3x3", estimate_steps=20_000)
    task = runmod.task_of(config)
    learner = MaGradAscent(task, config)
    learner.iterate()                  # started: g = h = the first estimate
    a = learner.ascent
    theta0, g0, h0 = a.theta.copy(), a.g.copy(), a.h.copy()
    est = GpomdpEstimator(task, 0.9, 1, shared=True)
    tally: Counter = Counter()
    search = Search(config.gpomdp, lambda th, n, k, d: est.estimate(th, n, k, d), (7, 1),
                    5.0, 1000, 5.0, [[0]])
    step = conjpomdp_step(a, [0], 20_000, search, tally, [])
    assert tally["probes"] == len(step.result.probes) >= 1
    assert step.result.step > 0 and not np.array_equal(a.theta, theta0)
    assert np.array_equal(a.g, step.estimate.grad) and not np.array_equal(a.g, g0)
    assert step.length == step.result.step * np.abs(h0).max()   # along the old h
    assert not np.array_equal(a.h, h0)


def test_replace_changes_leaves_without_the_flat_round_trip():
    from shapeform.errors import ShapeformError

    base = TrainConfig.from_flat({"shape": "ring8", "world": "5x5", "beta_h": 0.02})
    changes = {"iterations": 7, "beta": 0.5, "beta_h": 0.03, "eval_episodes": 9,
               "method": "magradascent", "workers": 2}
    new = base.replace(**changes)
    assert new == TrainConfig.from_flat({**base.flat(), **changes})
    assert new.gpomdp.beta == 0.5 and new.hql.beta == 0.03 and new.method == "gpomdp"
    assert new.workers == 2 and base.replace() == base and base.hql.beta == 0.02
    for bad, message in (({"beta": 1.5}, "beta must be in"), ({"nope": 1}, "nope"),
                         ({"iterations": "1e3"}, "iterations: '1e3' is not a whole")):
        with pytest.raises(ShapeformError, match=message):
            base.replace(**bad)
