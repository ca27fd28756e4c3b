"""The corner report: where a group's final formations lie."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shapeform.cli import main
from shapeform.corner import (
    REGIONS,
    classify,
    corner_report,
    formation_episodes,
    preferred_corner,
)
from shapeform.evaluate import episode_steps
from shapeform.kernels.rules import NO_PERTURBATIONS
from shapeform.kernels.simulator import steps_to_goal
from shapeform.policy import Policy, cumulative, policy_task, save_policy, softmax, task_metadata
from shapeform.reference.simulator import steps_to_goal as steps_to_goal_twin
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3


def _task(world="7x7", shape="square4"):
    return make_task(load_world(world), load_shape(shape))


def drift_policy(task, actions, kind="softmax", strength=3.0) -> Policy:
    """Every agent, whatever it sees, favours ``actions`` (e.g. down and right)."""
    theta = np.zeros((task.n_agents, N_OBS, N_ACTIONS))
    theta[..., list(actions)] = strength
    return Policy(theta=theta, method="constructed", kind=kind, epsilon=0.2,
                  **task_metadata(task))


def test_classify():
    world = load_world("7x7")
    assert classify([(5, 5), (5, 6), (6, 5), (6, 6)], world) == "br"
    assert classify([(0, 0), (0, 1), (1, 0), (1, 1)], world) == "tl"
    assert classify([(0, 5), (0, 6), (1, 5), (1, 6)], world) == "tr"
    assert classify([(5, 0), (5, 1), (6, 0), (6, 1)], world) == "bl"
    assert classify([(0, 3), (0, 4), (1, 3), (1, 4)], world) == "top"
    assert classify([(6, 3), (6, 4), (5, 3), (5, 4)], world) == "bottom"
    assert classify([(3, 0), (3, 1), (4, 0), (4, 1)], world) == "left"
    assert classify([(3, 5), (3, 6), (4, 5), (4, 6)], world) == "right"
    assert classify([(2, 2), (2, 3), (3, 2), (3, 3)], world) == "elsewhere"
    # A shape as tall as the grid touches top and bottom: named by the first corner.
    assert classify([(0, 0), (1, 0)], load_world("3x2")) == "tl"
    assert classify([(0, 1), (1, 1)], load_world("3x2")) == "top"


def test_preferred_corner_rules():
    counts = dict.fromkeys(REGIONS, 0)
    assert preferred_corner(counts) == ("tl", "none")
    counts.update(bottom=30, right=10, left=5)
    assert preferred_corner(counts) == ("br", "walls")
    counts.update(tr=2, bl=2)
    assert preferred_corner(counts) == ("tr", "corner")     # tie: first of tl tr bl br


@pytest.mark.parametrize("actions, corner", [((DOWN, RIGHT), "br"), ((UP, LEFT), "tl"),
                                             ((UP, RIGHT), "tr"), ((DOWN, LEFT), "bl")])
def test_a_drifting_group_forms_in_its_corner(actions, corner):
    task = _task()
    report = corner_report(task, drift_policy(task, actions), episodes=200, seed=1)
    assert report.preferred == corner and report.basis == "corner"
    assert report.counts[corner] > 0.8 * 200
    assert sum(report.counts.values()) == 200 and report.counts["unfinished"] == 0


def test_a_q_policy_is_epsilon_greedy_unless_greedy():
    task = _task()
    policy = drift_policy(task, (DOWN, RIGHT), kind="q", strength=1.0)
    report = corner_report(task, policy, episodes=100, seed=2, max_steps=2000)
    assert report.preferred == "br" and report.counts["br"] > 90
    # Greedily, ties between down and right split evenly: the group still reaches br.
    greedy = corner_report(task, policy, episodes=100, seed=2, max_steps=2000, greedy=True)
    assert greedy.greedy and greedy.preferred == "br"


def test_censored_episodes_are_unfinished():
    task = _task()
    report = corner_report(task, None, episodes=20, seed=0, max_steps=3)
    assert report.counts["unfinished"] >= 15
    assert sum(report.counts.values()) == 20


def test_steps_equal_evaluation_with_the_same_seed():
    task = _task()
    policy = drift_policy(task, (DOWN, LEFT))
    raw, cells = formation_episodes(task, policy, 600, seed=5)   # three blocks
    assert np.array_equal(raw, episode_steps(task, policy, 600, seed=5, max_steps=1_000_000))
    assert cells.shape == (600, 4, 2)


def test_final_positions_kernel_equals_twin():
    task = _task("corner-block:br", "square4")
    # 12 episodes capped at 300 steps (3,321 steps of the Python twin): one finishes
    cum = cumulative(softmax(np.random.default_rng(0).normal(0, 0.5, (4, N_OBS, N_ACTIONS))))
    steps = np.zeros(12, dtype=np.int64)
    pos = np.zeros((12, 4), dtype=np.int64)
    state = np.array([2024], dtype=np.uint64)
    steps_to_goal(task.kernel(), cum, False, 12, 300, state, steps, pos, NO_PERTURBATIONS)
    t_steps, t_pos, t_state = steps_to_goal_twin(task, cum, False, 12, 300, 2024)
    assert steps.tolist() == t_steps and pos.tolist() == t_pos and int(state[0]) == t_state
    assert min(t_steps) < 0 <= max(t_steps)          # both censored and finished ones


def test_policy_task_uses_the_policy_world_or_another():
    task = _task()
    policy = drift_policy(task, (DOWN,))
    assert policy_task(policy).world.name == "7x7"
    assert policy_task(policy, "corner-block:br").world.blocked[6, 6]


def test_cli_corner(tmp_path, capsys):
    task = _task()
    save_policy(tmp_path / "br.npz", drift_policy(task, (DOWN, RIGHT)))
    assert main(["corner", "--policy", str(tmp_path / "br.npz"), "--episodes", "50",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["preferred"] == "br" and report["episodes"] == 50
    assert main(["corner", "--policy", str(tmp_path / "br.npz"), "--episodes", "30"]) == 0
    out = capsys.readouterr().out
    assert "preferred corner: br" in out and "elsewhere" in out


def test_cli_corner_bad_input(tmp_path, capsys):
    (tmp_path / "junk.npz").write_bytes(b"not a policy")
    assert main(["corner", "--policy", str(tmp_path / "junk.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "junk.npz" in err
    task = _task()
    save_policy(tmp_path / "p.npz", drift_policy(task, (DOWN,)))
    assert main(["corner", "--policy", str(tmp_path / "p.npz"), "--world", "nowhere"]) == 2
    assert main(["corner", "--policy", str(tmp_path / "p.npz"), "--episodes", "0"]) == 2
    assert main(["corner", "--policy", str(tmp_path / "p.npz"), "--world", "2x1"]) == 2
