"""``shapeform.soften`` and ``shapeform soften``: the uniform policy mixed into a table's
rows off the shape's views (docs/requirements/hold.md, square16's deadlocks)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shapeform import reference
from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_hold
from shapeform.policy import Policy, load_policy, save_policy, softmax, task_metadata
from shapeform.soften import goal_views, soften
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world, placements

pytestmark = pytest.mark.unit
WAIT = N_ACTIONS - 1


def _views_by_the_contract(world, shape, symmetric: bool) -> set[int]:
    """Every agent's code in every placement, read by the reference simulator."""
    return {code for cells in placements(world, shape, symmetric)
            for code in reference.simulator.observe(world, list(cells))}


@pytest.mark.parametrize("shape, world, symmetric", [
    ("square4", "5x5", False), ("plus5", "7x7", False), ("line4", "6x5", True),
    ("square4", "center-block", False)])
def test_goal_views_are_the_codes_of_every_placement(shape, world, symmetric):
    task = make_task(load_world(world), load_shape(shape), symmetric)
    views = goal_views(task)
    assert list(views) == sorted(_views_by_the_contract(task.world, task.shape, symmetric))
    assert views.dtype == np.int64


def _waiting_policy(task, tables: int = 1, seed: int = 0) -> Policy:
    """A group certain to wait (a table that never leaves a deadlock), with noise on top."""
    theta = np.random.default_rng(seed).normal(size=(tables, N_OBS, N_ACTIONS))
    theta[..., WAIT] = 60.0
    return Policy(theta=theta, method="gpomdp", agents=task.n_agents, reward="per-step",
                  **task_metadata(task))


@pytest.mark.parametrize("tables", [1, 4])
def test_soften_mixes_the_rows_off_the_views_and_keeps_the_views(tables):
    task = make_task(load_world("5x5"), load_shape("square4"))
    policy = _waiting_policy(task, tables)
    off = np.ones(N_OBS, dtype=bool)
    off[goal_views(task)] = False
    softened = soften(policy, task, 0.2)
    assert np.array_equal(softened.theta[:, ~off], policy.theta[:, ~off])  # bit for bit
    expected = 0.8 * softmax(policy.theta[:, off]) + 0.2 / N_ACTIONS
    assert np.allclose(softmax(softened.theta[:, off]), expected, rtol=0, atol=1e-12)
    assert (softened.off_goal_mix, softened.goal_mix) == (0.2, 0.0)
    assert softened.reward == "per-step" and softened.n_agents == 4
    both = soften(softened, task, 0.5, goal_mix=0.1)
    assert both.off_goal_mix == pytest.approx(1 - 0.8 * 0.5) and both.goal_mix == 0.1
    on_views = 0.9 * softmax(policy.theta[:, ~off]) + 0.1 / N_ACTIONS
    assert np.allclose(softmax(both.theta[:, ~off]), on_views, rtol=0, atol=1e-12)


def test_a_softened_waiting_group_forms_and_holds():
    """The deadlock the soften command is for: a group that always waits never forms its
    shape from a start that is not the goal; softened off the views it forms, and holds
    every formation (its goal rows still wait)."""
    task = make_task(load_world("4x4"), load_shape("square4"))
    policy = _waiting_policy(task)
    stuck = steps_to_hold(task, policy, 40, 1, hold=20, max_steps=300)
    assert stuck.steps.censored >= 30
    held = steps_to_hold(task, soften(policy, task, 0.3), 40, 1, hold=20, max_steps=20_000)
    assert held.steps.censored == 0 and held.formations == 40 and held.first_held == 40


def test_softened_mixes_are_saved_and_old_files_read_none(tmp_path):
    task = make_task(load_world("5x5"), load_shape("square4"))
    path = tmp_path / "p.npz"
    save_policy(path, soften(_waiting_policy(task), task, 0.05, goal_mix=1e-5))
    back = load_policy(path)
    assert (back.off_goal_mix, back.goal_mix) == (0.05, 1e-5)
    plain = load_policy("docs/square4-policy.npz")
    assert (plain.off_goal_mix, plain.goal_mix) == (0.0, 0.0)


def test_soften_refuses_a_q_table_and_mixes_outside_the_unit_interval():
    task = make_task(load_world("5x5"), load_shape("line2"))
    q = load_policy("docs/requirements/hql-line2-goal.npz")
    with pytest.raises(ShapeformError, match="softmax"):
        soften(q, task, 0.1)
    policy = _waiting_policy(task)
    for mix, goal_mix in ((-0.1, 0.0), (1.5, 0.0), (0.1, 2.0)):
        with pytest.raises(ShapeformError, match="must be in"):
            soften(policy, task, mix, goal_mix)


@pytest.mark.integration
def test_the_soften_command_writes_a_policy_that_eval_names(tmp_path, capsys):
    task = make_task(load_world("5x5"), load_shape("square4"))
    source, out = tmp_path / "in.npz", tmp_path / "out.npz"
    save_policy(source, _waiting_policy(task))
    assert main(["soften", "--policy", str(source), "--out", str(out), "--mix", "0.1"]) == 0
    printed = capsys.readouterr().out
    assert f"mixed into the {N_OBS - len(goal_views(task))} rows" in printed
    assert main(["eval", "--policy", str(out), "--episodes", "20", "--max-steps", "2000"]) == 0
    assert "softened: 0.1 uniform off the shape's views, 0 on them" in capsys.readouterr().out
    assert main(["eval", "--policy", str(out), "--episodes", "20", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["off_goal_mix"] == 0.1
    for bad in (["--mix", "1.5"], ["--mix", "0.1", "--goal-mix", "-1"]):
        assert main(["soften", "--policy", str(source), "--out", str(out), *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "must be in [0, 1]" in err
