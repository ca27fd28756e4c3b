"""The PettingZoo environment."""

from __future__ import annotations

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import parallel_api_test

from shapeform import reference
from shapeform.env import ENV_ID, ShapeFormationEnv
from shapeform.world import load_shape


@pytest.mark.parametrize("shape, world", [("line2", "5x5"), ("square4", "corner-block:br")])
def test_passes_pettingzoos_parallel_api_test(shape, world):
    parallel_api_test(ShapeFormationEnv(shape=shape, world=world), num_cycles=500)


def test_is_registered_with_pettingzoo():
    import shapeform.env  # noqa: F401

    env = pettingzoo.make("parallel", ENV_ID, shape="square4", world="7x7")
    assert env.possible_agents == [f"agent_{i}" for i in range(4)]
    assert env.max_cycles == 1000


def play(env, seed):
    """A whole episode with actions drawn from a generator seeded alike: its record."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    record = [(dict(obs), env.state().tolist())]
    while env.agents:
        actions = {a: int(rng.integers(5)) for a in env.agents}
        obs, rewards, terms, truncs, _ = env.step(actions)
        record.append((dict(obs), dict(rewards), dict(terms), dict(truncs),
                       env.state().tolist()))
    return record


def test_full_episodes_are_deterministic_for_a_seed():
    kwargs = {"shape": "line2", "world": "5x5", "max_cycles": 500}
    a = play(ShapeFormationEnv(**kwargs), 5)
    b = play(ShapeFormationEnv(**kwargs), 5)
    assert a == b and len(a) > 2
    assert a != play(ShapeFormationEnv(**kwargs), 6)


def test_episode_follows_the_simulator_contract():
    env = ShapeFormationEnv(shape="line2", world="4x4", max_cycles=10_000)
    obs, _ = env.reset(seed=1)
    shape = load_shape("line2")
    rng = np.random.default_rng(0)
    while env.agents:
        before = [tuple(p) for p in env.state().tolist()]
        assert [obs[a] for a in env.possible_agents] == reference.observe(env.world, before)
        actions = {a: int(rng.integers(5)) for a in env.agents}
        obs, rewards, terms, _, _ = env.step(actions)
        after = [tuple(p) for p in env.state().tolist()]
        assert after == reference.step(env.world, before, [actions[a] for a in
                                                          env.possible_agents])
        goal = reference.is_goal(env.world, shape, after)
        assert all(r == float(goal) for r in rewards.values())
        assert all(t == goal for t in terms.values())


def test_renders_text_and_images():
    env = ShapeFormationEnv(shape="square4", world="center-block", render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert len(text.splitlines()) == 7 and text.count("#") == 9
    assert sorted(c for c in text if c.isdigit()) == ["0", "1", "2", "3"]
    env = ShapeFormationEnv(shape="square4", world="7x7", render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (7 * 16, 7 * 16, 3) and image.dtype == np.uint8


def test_truncates_at_max_cycles():
    env = ShapeFormationEnv(shape="ring8", world="5x5", max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, terms, truncs, _ = env.step({a: 4 for a in env.agents})
    assert all(truncs.values()) and not any(terms.values()) and env.agents == []
