"""Formations that hold (issue 23): the hold evaluation's kernel against its twin and
against steps to goal, and the per-step training reward (section III's Dec-POMDP reward)
in the training run, the GPOMDP counts and their files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import examples, random_cum, tasks, world_sets
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform import kernels, reference
from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal, steps_to_hold
from shapeform.kernels import gpomdp as kgpomdp
from shapeform.kernels.rules import REWARD_GOAL, REWARD_PER_STEP, Training
from shapeform.learn.config import TrainConfig
from shapeform.policy import UNIFORM_CUM, Policy, cumulative, load_policy, save_policy
from shapeform.reference import gpomdp as rgpomdp
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world

PROPERTY = settings(max_examples=examples(60), deadline=None)
ANY_TASK = st.one_of(tasks(max_agents=4), world_sets())


def state(seed: int) -> np.ndarray:
    return np.array([seed], dtype=np.uint64)


def _policy(task, seed: int, uniform: bool) -> np.ndarray:
    if uniform:
        return UNIFORM_CUM
    return random_cum(np.random.default_rng(seed % 991), task.n_agents)


def _waiting(n_agents: int) -> np.ndarray:
    """A group that always waits: every row's cumulative probability reaches 1 at action 4."""
    probs = np.zeros((n_agents, N_OBS, N_ACTIONS))
    probs[..., 4] = 1.0
    return cumulative(probs)


# --- evaluation: the hold kernel --------------------------------------------------------

@PROPERTY
@given(task=ANY_TASK, seed=st.integers(0, 2**63), uniform=st.booleans(),
       hold=st.integers(0, 6), cap=st.integers(1, 40))
def test_steps_to_hold_kernel_equals_twin(task, seed, uniform, hold, cap):
    cum = _policy(task, seed, uniform)
    out, first, s = np.zeros(6, np.int64), np.zeros(6, np.int64), state(seed)
    censored = kernels.steps_to_hold(task.kernel(), cum, uniform, 6, cap, hold, s, out, first,
                                     kernels.NO_PERTURBATIONS)
    twin, twin_first, twin_state = reference.steps_to_hold(task, cum, uniform, 6, cap, hold,
                                                           seed)
    assert out.tolist() == twin and first.tolist() == twin_first
    assert int(s[0]) == twin_state and censored == sum(v < 0 for v in twin)


@PROPERTY
@given(task=ANY_TASK, seed=st.integers(0, 2**63), uniform=st.booleans(),
       hold=st.integers(0, 6), cap=st.integers(1, 40))
def test_hold_zero_is_steps_to_goal_and_first_formations_are_its_steps(task, seed, uniform,
                                                                       hold, cap):
    """``hold = 0`` is steps to goal bit for bit (draws included); with any hold the first
    formation comes at the step steps to goal finds (the same starts and draws until
    then), and a held formation never before it nor after the cap."""
    cum = _policy(task, seed, uniform)
    goal, s_goal = np.zeros(6, np.int64), state(seed)
    kernels.steps_to_goal(task.kernel(), cum, uniform, 6, cap, s_goal, goal,
                          np.zeros((0, task.n_agents), np.int64), kernels.NO_PERTURBATIONS)
    zero, first0, s_zero = np.zeros(6, np.int64), np.zeros(6, np.int64), state(seed)
    kernels.steps_to_hold(task.kernel(), cum, uniform, 6, cap, 0, s_zero, zero, first0,
                          kernels.NO_PERTURBATIONS)
    assert zero.tolist() == goal.tolist() and int(s_zero[0]) == int(s_goal[0])
    out, first = np.zeros(6, np.int64), np.zeros(6, np.int64)
    kernels.steps_to_hold(task.kernel(), cum, uniform, 6, cap, hold, state(seed), out, first,
                          kernels.NO_PERTURBATIONS)
    assert first[0] == (goal[0] if goal[0] >= 0 else -1)
    for e in range(6):
        if out[e] >= 0:
            assert first[e] >= 0 and first[e] <= out[e] <= cap
        else:
            assert out[e] == -1 - cap


def test_a_waiting_group_holds_every_formation_and_never_forms_one():
    """line2 in 3x1 with agents that always wait: a start that is a goal holds forever
    (steps 0), any other never forms (censored); so every first formation holds."""
    task = make_task(load_world("3x1"), load_shape("line2"))
    policy = Policy(theta=np.where(np.arange(N_ACTIONS) == 4, 50.0, 0.0)
                    * np.ones((2, N_OBS, 1)))
    held = steps_to_hold(task, policy, 400, seed=3, hold=50, max_steps=30)
    assert 0 < held.steps.censored < 400
    assert held.formations == held.first_held == 400 - held.steps.censored
    assert held.share_held == 1.0 and held.steps.max == 30
    zero = steps_to_hold(task, None, 300, 5, 0, 50).steps.as_dict()
    same = steps_to_goal(task, None, 300, 5, 50).as_dict()
    assert {**zero, "seconds": 0} == {**same, "seconds": 0}
    with pytest.raises(ShapeformError):
        steps_to_hold(task, None, 10, 5, -1)


def test_uniform_group_rarely_holds_and_the_share_counts_first_formations():
    task = make_task(load_world("4x4"), load_shape("line2"))
    held = steps_to_hold(task, None, 500, seed=1, hold=5, max_steps=10_000)
    assert held.formations == 500 and held.steps.censored == 0
    assert 0 < held.first_held < held.formations
    assert held.as_dict()["share_held"] == held.share_held


# --- training: the per-step reward --------------------------------------------------------

@PROPERTY
@given(task=ANY_TASK, seed=st.integers(0, 2**63), uniform=st.booleans(),
       reset_after=st.integers(0, 12), per_step=st.booleans(), near=st.integers(0, 2))
def test_training_run_kernel_equals_twin_with_either_reward(task, seed, uniform, reset_after,
                                                            per_step, near):
    cum = _policy(task, seed, uniform)
    near = near if len(task.bounds) == 2 or near == 0 else 0
    steps = 60
    cells, rewards, s = np.zeros((steps, task.n_agents), np.int64), np.zeros(steps, np.int8), \
        state(seed)
    code = REWARD_PER_STEP if per_step else REWARD_GOAL
    goals = kernels.continuing_run(task.kernel(), cum, uniform, steps,
                                   Training(reset_after, near, 0, code), s, cells, rewards)
    twin_cells, twin_rewards, twin_state = reference.continuing_run(
        task, cum, uniform, steps, seed, reset_after, near, 0,
        "per-step" if per_step else "goal")
    if not uniform:
        assert cells.tolist() == twin_cells
    assert rewards.tolist() == twin_rewards and goals == sum(twin_rewards)
    assert int(s[0]) == twin_state


def test_per_step_reward_keeps_a_formed_group_where_it_is_until_the_start_ends():
    """Agents that always wait: with the per-step reward a start that is a goal is rewarded
    at each of its ``reset_after`` steps, one that is not at none (no reset at the goal);
    with the goal reward every rewarded step is followed by a fresh start."""
    task = make_task(load_world("3x1"), load_shape("line2"))
    steps, every = 600, 6
    rewards = np.zeros(steps, np.int8)
    kernels.continuing_run(task.kernel(), _waiting(2), False, steps,
                           Training(every, 0, 0, REWARD_PER_STEP), state(9),
                           np.zeros((steps, 2), np.int64), rewards)
    starts = rewards.reshape(-1, every).copy()
    assert np.all((starts.sum(axis=1) == 0) | (starts.sum(axis=1) == every))
    assert 0 < starts.sum() < steps
    kernels.continuing_run(task.kernel(), _waiting(2), False, steps,
                           Training(every, 0, 0, REWARD_GOAL), state(9),
                           np.zeros((steps, 2), np.int64), rewards)
    assert rewards.sum() < starts.sum()


def test_gpomdp_counts_with_the_per_step_reward_equal_twin():
    task = make_task(load_world("4x4"), load_shape("square4"))
    cum = random_cum(np.random.default_rng(4), 1)
    n_steps, beta, seed = 3000, 0.6, 123456789
    counts = np.zeros((task.n_agents, N_OBS * N_ACTIONS))
    scratch = (np.zeros((2, 400, task.n_agents), np.int32), np.zeros((2, 400), np.int8))
    goals = kgpomdp.gpomdp_counts(
        task.kernel(), cum, n_steps, Training(40, 0, 0, REWARD_PER_STEP), beta, 400,
        state(seed), counts, (np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS)),
                              np.zeros(1)), scratch)
    twin, twin_goals, _ = rgpomdp.gpomdp_counts(task, cum, n_steps, beta, seed, 40,
                                                reward="per-step")
    assert goals == twin_goals > 0
    np.testing.assert_allclose(counts, twin, rtol=1e-12, atol=1e-14)


# --- records and refusals ---------------------------------------------------------------------

def test_reward_is_recorded_and_old_records_read_as_the_goal_reward(tmp_path):
    config = TrainConfig(shape="line2", reward="per-step", reset_after=50)
    saved = json.loads(json.dumps(config.to_json()))
    assert saved["reward"] == "per-step" and TrainConfig.from_json(saved) == config
    del saved["reward"]
    assert TrainConfig.from_json(saved).reward == "goal"
    with pytest.raises(ShapeformError, match="reset_after"):
        TrainConfig(shape="line2", reward="per-step")
    with pytest.raises(ShapeformError, match="reward"):
        TrainConfig(shape="line2", reward="sometimes")
    path = tmp_path / "p.npz"
    save_policy(path, Policy(theta=np.ones((2, N_OBS, N_ACTIONS)), reward="per-step"))
    assert load_policy(path).reward == "per-step"
    arrays = dict(np.load(path))
    del arrays["reward"]
    np.savez(path, **arrays)
    assert load_policy(path).reward == "goal"


@pytest.mark.parametrize("args, words", [
    (["eval", "--shape", "line2", "--hold", "-1"], "--hold"),
    (["train", "--shape", "line2", "--reward", "always", "--out", "OUT"], "--reward"),
    (["train", "--shape", "line2", "--reward", "per-step", "--out", "OUT"], "reset_after")])
def test_bad_hold_and_reward_are_one_line_and_exit_2(tmp_path, capsys, args, words):
    args = [str(tmp_path / "run") if a == "OUT" else a for a in args]
    with pytest.raises(SystemExit) as stop:
        code = main(args)
        raise SystemExit(code)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1


def test_eval_hold_prints_the_held_steps_and_the_share(capsys):
    assert main(["eval", "--shape", "line2", "--world", "4x4", "--episodes", "300",
                 "--hold", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["hold"] == 3 and 0 < result["first_held"] <= result["formations"] == 300
    assert main(["eval", "--shape", "line2", "--world", "4x4", "--episodes", "300",
                 "--hold", "3"]) == 0
    out = capsys.readouterr().out
    assert "held for 3 steps" in out and "first formations that held for 3 steps" in out


def test_eval_hold_makes_the_per_iteration_evaluation_count_held_formations(tmp_path, capsys):
    """The same run (one iteration, so the same policy) evaluated per iteration as steps to
    goal and as steps to a formation held 5 steps: the latter can only be longer, and is
    recorded in config.json."""
    means = []
    for hold in (0, 5):
        out = tmp_path / f"run{hold}"
        assert main(["train", "--shape", "line2", "--world", "4x4", "--out", str(out),
                     "--iterations", "1", "--estimate-steps", "2000", "--eval-hold", str(hold),
                     "--eval-max-steps", "5000", "--final-eval-episodes", "10",
                     "--quiet"]) == 0
        rows = (out / "history.csv").read_text().splitlines()
        header, last = rows[0].split(","), rows[-1].split(",")
        means.append(float(last[header.index("eval_steps_mean")]))
        assert json.loads((out / "config.json").read_text())["eval"]["hold"] == hold
    assert means[1] > means[0]
