"""The explicit Dec-POMDP models: DecTiger and the shape-formation model (ALGORITHMS.md 6)."""

from __future__ import annotations

import numpy as np
import pytest

from shapeform import reference
from shapeform.decpomdp.model import dectiger, shape_formation_model
from shapeform.world import load_shape, load_world


@pytest.fixture(scope="module")
def line2_3x3():
    world, shape = load_world("3x3"), load_shape("line2")
    return world, shape, shape_formation_model(world, shape)


@pytest.mark.parametrize("world, states, transitions", [("3x3", 72, 1800), ("5x5", 600, 15000)])
def test_sizes_as_in_the_paper(world, states, transitions):
    model = shape_formation_model(load_world(world), load_shape("line2"))
    summary = model.summary()
    assert summary["states"] == states
    assert summary["joint_actions"] == 25
    assert summary["transitions"] == transitions
    model.validate()


def test_5x5_has_the_49_codes_the_paper_reports():
    model = shape_formation_model(load_world("5x5"), load_shape("line2"))
    assert model.n_observations == (49, 49)


def test_model_agrees_with_the_simulator(line2_3x3):
    world, shape, model = line2_3x3
    rng = np.random.default_rng(1)
    t_ja, t_s, t_next, _ = model.trans
    o_ja, o_next, o_jo, _ = model.obs
    for k in rng.choice(t_ja.size, size=200, replace=False):
        ja, s, s2 = int(t_ja[k]), int(t_s[k]), int(t_next[k])
        positions = _positions(model.states[s])
        actions = [int(a) for a in model.split_action(np.array(ja))]
        assert actions == [ja // 5, ja % 5]               # last agent fastest
        new = reference.step(world, positions, actions)
        assert _positions(model.states[s2]) == [tuple(p) for p in new]
        codes = reference.observe(world, new)
        jo = int(o_jo[(o_ja == ja) & (o_next == s2)][0])
        parts = model.split_observation(np.array(jo))
        assert [int(model.observation_codes[i][parts[i]]) for i in range(2)] == codes
        assert model.reward[ja, s] == float(reference.is_goal(world, shape, new))


def test_deterministic_one_entry_per_row(line2_3x3):
    _, _, model = line2_3x3
    succ = model.successors
    assert np.all(np.diff(succ.ptr) == 1) and np.all(succ.prob == 1)
    assert model.state_observations.shape == (72, 2)


def test_observations_are_the_codes_that_occur(line2_3x3):
    world, _, model = line2_3x3
    seen = [set(), set()]
    for name in model.states:
        for i, code in enumerate(reference.observe(world, _positions(name))):
            seen[i].add(code)
    assert [sorted(s) for s in seen] == [c.tolist() for c in model.observation_codes]
    assert model.observations[0][0] == f"y{model.observation_codes[0][0]}"


def test_start_is_uniform_and_discount_one(line2_3x3):
    _, _, model = line2_3x3
    assert np.allclose(model.start, 1 / 72) and model.discount == 1.0


def test_dectiger_is_a_valid_model():
    model = dectiger()
    model.validate()
    assert model.n_joint_actions == 9 and model.n_joint_observations == 4
    assert model.reward[0].tolist() == [-2, -2]
    listen = model.dense_observations()[0]
    assert listen[0].tolist() == pytest.approx([0.7225, 0.1275, 0.1275, 0.0225])


def _positions(name: str) -> list[tuple[int, int]]:
    out = []
    for part in name.split("_"):
        r, c = part[1:].split("c")
        out.append((int(r), int(c)))
    return out
