"""Hysteretic Q-learning: the update (ALGORITHMS.md section 5), the kernel against its
twin, epsilon-greedy choice and evaluation, and resume == uninterrupted."""

from __future__ import annotations

import numpy as np
import pytest

from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.evaluate import episode_steps, steps_to_goal
from shapeform.kernels import hql as khql
from shapeform.kernels.rules import NO_PERTURBATIONS, reward_code
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.learn.hql import HQLLearner
from shapeform.policy import Policy, load_policy, save_policy
from shapeform.reference import hql as rhql
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world, parse_world


def Config(**flat) -> TrainConfig:
    """An HQL ``TrainConfig`` of 3,000 steps in chunks of 1,000, but for ``flat`` (flat
    names: ``hql_steps``, ``beta_h``, ...)."""
    return TrainConfig.from_flat({"method": "hql", "hql_steps": 3000, "hql_chunk": 1000,
                                  **flat})


def _task(world="7x7", shape="square4"):
    return make_task(load_world(world), load_shape(shape))


UPDATES = [rhql.hysteretic_update, khql.hysteretic_update]


# --- the update, hand-computed ---------------------------------------------------------

@pytest.mark.parametrize("update", UPDATES, ids=["twin", "kernel"])
def test_positive_delta_uses_alpha(update):
    q = np.zeros((1, 4, 5))
    q[0, 2] = [0.5, 0.2, 0.0, 0.0, 0.0]          # max_a Q[y'=2] = 0.5
    q[0, 1, 3] = 0.3
    delta = update(q, 0, 1, 3, 1.0, 2, 0.1, 0.01, 0.9, False)
    assert delta == pytest.approx(1.0 + 0.9 * 0.5 - 0.3)        # 1.15
    assert q[0, 1, 3] == pytest.approx(0.3 + 0.1 * 1.15)        # 0.415
    assert q[0, 2, 0] == 0.5 and q.sum() == pytest.approx(0.415 + 0.7)


@pytest.mark.parametrize("update", UPDATES, ids=["twin", "kernel"])
def test_negative_delta_uses_beta_h(update):
    q = np.zeros((2, 4, 5))
    q[1, 0, 4] = 0.5
    q[1, 3, 2] = 0.2                                  # max_a Q[y'=3] = 0.2
    delta = update(q, 1, 0, 4, 0.0, 3, 0.1, 0.01, 0.9, False)
    assert delta == pytest.approx(0.9 * 0.2 - 0.5)              # -0.32
    assert q[1, 0, 4] == pytest.approx(0.5 - 0.01 * 0.32)       # 0.4968
    assert not q[0].any()


@pytest.mark.parametrize("update", UPDATES, ids=["twin", "kernel"])
def test_terminal_step_does_not_bootstrap(update):
    q = np.zeros((1, 3, 5))
    q[0, 2] = 7.0
    q[0, 1, 0] = 2.0
    delta = update(q, 0, 1, 0, 1.0, 2, 0.1, 0.01, 0.9, True)
    assert delta == pytest.approx(-1.0)
    assert q[0, 1, 0] == pytest.approx(2.0 - 0.01)


@pytest.mark.parametrize("update", UPDATES, ids=["twin", "kernel"])
def test_zero_delta_changes_nothing(update):
    q = np.zeros((1, 2, 5))
    q[0, 0, 1] = 0.9
    q[0, 1, 0] = 1.0
    assert update(q, 0, 0, 1, 0.0, 1, 0.1, 0.01, 0.9, False) == pytest.approx(0.0)
    assert q[0, 0, 1] == pytest.approx(0.9)


def _two_cell_task():
    # Two agents on the only two cells: every step is rewarded (no one can move).
    return make_task(parse_world("..", "2x1"), load_shape("line2"))


# Values of an agent's nonzero Q entries after two steps in the two-cell world, by
# whether it was on the same cell at both steps. Without ``terminal`` step 2 also
# bootstraps from the next fresh start: back on the first cell (max Q = 0.1) or not (0).
TWO_STEPS = {
    True: {"same": [[0.1 + 0.1 * (1 - 0.1)]], "other": [[0.1, 0.1]]},
    False: {"same": [[0.1 + 0.1 * (1 + 0.9 * 0.1 - 0.1)], [0.1 + 0.1 * (1 - 0.1)]],
            "other": [[0.1, 0.1], [0.1, 0.1 + 0.1 * 0.9 * 0.1]]},
}


@pytest.mark.parametrize("terminal", [True, False])
def test_kernel_run_hand_computed(terminal):
    """Greedy learners in a world where every step is rewarded (two agents on the only two
    cells). Step 1 takes a random action (all Q tied at 0) and sets its Q to alpha. After
    the reset an agent is either on the same cell again and repeats that action (the
    unique maximum), or on the other cell, where step 1 repeats."""
    task = _two_cell_task()
    seen = set()
    for seed in range(1, 30):
        for n_steps in (1, 2):
            q = np.zeros((2, N_OBS, N_ACTIONS))
            goals = khql.hysteretic_q(
                task.kernel(), q, n_steps, 0, 0, khql.HqlParams(0.1, 0.01, 0.9, 0.0, terminal, False),
                (task.grid0.copy(), np.full(2, -1, dtype=np.int64), np.zeros(1, np.int64),
                 np.array([seed], dtype=np.uint64), np.zeros(2, np.int64)),
                (np.zeros(2, np.int64), np.zeros(2, np.int64)), NO_PERTURBATIONS)
            assert goals == n_steps
            for i in range(2):
                values = sorted(q[i][q[i] != 0].tolist())
                if n_steps == 1:
                    assert values == pytest.approx([0.1])
                    continue
                case = "same" if len(values) == 1 else "other"
                assert any(values == pytest.approx(v) for v in TWO_STEPS[terminal][case])
                seen.add(case)
    assert seen == {"same", "other"}


def test_kernel_beta_h_on_optimistic_start():
    """Q starting at 5 everywhere, reward 1, terminal: delta = -4, so Q = 5 - 0.04."""
    task = _two_cell_task()
    q = np.full((2, N_OBS, N_ACTIONS), 5.0)
    khql.hysteretic_q(
        task.kernel(), q, 1, 0, 0, khql.HqlParams(0.1, 0.01, 0.9, 0.0, True, False),
        (task.grid0.copy(), np.full(2, -1, dtype=np.int64), np.zeros(1, np.int64),
         np.array([7], dtype=np.uint64), np.zeros(2, np.int64)),
        (np.zeros(2, np.int64), np.zeros(2, np.int64)), NO_PERTURBATIONS)
    for i in range(2):
        assert np.sort(q[i].ravel())[0] == pytest.approx(4.96)
        assert np.count_nonzero(q[i] != 5.0) == 1


# --- epsilon-greedy ----------------------------------------------------------------------

@pytest.mark.parametrize("row", [[0, 0, 0, 0, 0], [0.3, 0.1, 0.3, 0.0, -1.0],
                                 [0.0, 0.0, 0.0, 0.0, 2.0]])
def test_epsilon_greedy_matches_policy_probabilities(row):
    """The kernel's one-draw choice samples exactly ``Policy.probabilities`` (ties split
    evenly); with u on a fine grid the frequencies equal the probabilities."""
    row = np.array(row, dtype=np.float64)
    eps = 0.1
    theta = np.tile(row, (1, 1, 1))
    expected = Policy(theta=theta, kind="q", epsilon=eps).probabilities()[0, 0]
    us = (np.arange(100_000) + 0.5) / 100_000
    q = theta.copy()
    kernel = np.bincount([khql.epsilon_greedy(q, 0, 0, eps, u, False) for u in us],
                         minlength=5)
    twin = np.bincount([rhql.epsilon_greedy(row, eps, u) for u in us], minlength=5)
    assert np.array_equal(kernel, twin)
    assert np.allclose(kernel / len(us), expected, atol=2e-5)


def test_greedy_evaluation_of_a_q_policy_is_deterministic_where_untied():
    q = np.zeros((4, N_OBS, N_ACTIONS))
    q[..., 1] = 1.0                                   # everyone always goes right
    policy = Policy(theta=q, method="hql", kind="q", epsilon=0.1)
    greedy = policy.probabilities(greedy=True)
    assert np.all(greedy[..., 1] == 1.0)
    eps = policy.probabilities()
    assert np.allclose(eps[..., 1], 0.9 + 0.02) and np.allclose(eps[..., 0], 0.02)


def test_evaluation_is_epsilon_greedy_by_default(tmp_path):
    """A trained HQL policy saved and loaded: its epsilon-greedy evaluation differs from
    the greedy one, and equals the evaluation of the explicit epsilon-greedy table."""
    task = _task("5x5", "line2")
    learner = HQLLearner(task, Config(hql_steps=20_000, hql_chunk=20_000))
    learner.iterate()
    save_policy(tmp_path / "p.npz", learner.policy())
    policy = load_policy(tmp_path / "p.npz")
    assert policy.method == "hql" and policy.kind == "q" and policy.epsilon == 0.1
    eps = episode_steps(task, policy, 50, seed=3, max_steps=20_000)
    greedy = episode_steps(task, policy, 50, seed=3, max_steps=20_000, greedy=True)
    assert not np.array_equal(eps, greedy)
    explicit = Policy(theta=np.log(policy.probabilities()), kind="softmax")
    assert np.array_equal(eps, episode_steps(task, explicit, 50, seed=3, max_steps=20_000))


def test_lowest_ties_take_the_lowest_action():
    q = np.zeros((1, 1, 5))
    q[0, 0, 3] = q[0, 0, 4] = 0.5
    us = np.linspace(0.1, 0.999, 50)
    assert {khql.epsilon_greedy(q, 0, 0, 0.1, u, True) for u in us} == {3}
    assert {rhql.epsilon_greedy(q[0, 0], 0.1, u, True) for u in us} == {3}
    assert {khql.epsilon_greedy(q, 0, 0, 0.1, u, False) for u in us} == {3, 4}
    task = _task("5x5", "line2")
    learner = HQLLearner(task, Config(hql_ties="lowest"))
    probs = learner.policy().probabilities(greedy=True)
    assert np.all(probs[..., 0] == 1.0)               # all rows tied at 0: "up"
    with pytest.raises(ShapeformError, match="hql_ties"):
        Config(hql_ties="sideways")


# --- kernel == twin ----------------------------------------------------------------------

@pytest.mark.parametrize("world, shape, terminal, gamma, lowest, reset_after, reward", [
    ("5x5", "line2", True, 0.9, False, 0, "goal"), ("5x5", "line2", False, 0.9, False, 0, "goal"),
    ("4x4", "square4", True, 0.5, False, 0, "goal"),
    ("corner-block", "line2", False, 0.99, False, 0, "goal"),
    ("5x5", "line2", True, 0.9, True, 0, "goal"), ("5x5", "line2", False, 0.9, False, 7, "goal"),
    ("4x4", "square4", True, 0.5, False, 40, "goal"),
    ("5x5", "line2", True, 0.9, False, 30, "per-step"),
    ("4x4", "square4", False, 0.5, False, 0, "per-step")])
def test_kernel_equals_twin(world, shape, terminal, gamma, lowest, reset_after, reward):
    task = _task(world, shape)
    n = task.n_agents
    seed_state = 987654321
    q_k = np.zeros((n, N_OBS, N_ACTIONS))
    q_r = np.zeros((n, N_OBS, N_ACTIONS))
    grid, pos, free = task.grid0.copy(), np.full(n, -1, dtype=np.int64), task.free_idx.copy()
    state = np.array([seed_state], dtype=np.uint64)
    pos_r = free_r = None
    s_r, since_r = seed_state, 0
    since = np.zeros(1, np.int64)
    for chunk in (700, 1300):           # two calls: the carried state continues the run
        g_k = khql.hysteretic_q(
            task.kernel(free), q_k, chunk, reset_after, reward_code(reward),
            khql.HqlParams(0.1, 0.01, gamma, 0.1, terminal, lowest),
            (grid, pos, since, state, np.zeros(n, np.int64)),
            (np.zeros(n, np.int64), np.zeros(n, np.int64)), NO_PERTURBATIONS)
        g_r, pos_r, free_r, s_r, since_r = rhql.hysteretic_q(
            task, q_r, chunk, 0.1, 0.01, gamma, 0.1, terminal, s_r, pos_r, free_r, lowest,
            reset_after, since_r, reward)
        assert g_k == g_r and int(since[0]) == since_r
        assert list(pos) == pos_r and list(free) == free_r and int(state[0]) == s_r
        assert np.array_equal(q_k, q_r)
    assert g_k > 0 and np.count_nonzero(q_k) > 0


# --- the learner -------------------------------------------------------------------------

def test_learner_protocol_and_convergence():
    task = _task("5x5", "line2")
    learner = HQLLearner(task, Config(hql_steps=2500, hql_chunk=1000))
    rows = []
    while not learner.converged():
        rows.append(learner.iterate())
    assert [r["simulated_steps"] for r in rows] == [1000, 2000, 2500]
    assert sum(r["goals"] for r in rows) == learner.goals > 0
    policy = learner.policy()
    assert policy.method == "hql" and policy.kind == "q"
    assert policy.theta.shape == (2, N_OBS, N_ACTIONS)
    assert policy.shape_name == "line2" and policy.world_name == "5x5"


def test_resume_equals_uninterrupted(tmp_path):
    task = _task()
    config = Config(hql_steps=6000, hql_chunk=1500, seed=11)
    straight = HQLLearner(task, config)
    while not straight.converged():
        straight.iterate()
    first = HQLLearner(task, config)
    first.iterate()
    first.iterate()
    np.savez(tmp_path / "state.npz", **first.state_arrays())
    del first
    with np.load(tmp_path / "state.npz") as data:
        arrays = {k: data[k] for k in data.files}
    resumed = HQLLearner(task, config)
    resumed.load_state_arrays(arrays)
    while not resumed.converged():
        resumed.iterate()
    a, b = straight.state_arrays(), resumed.state_arrays()
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    assert np.array_equal(resumed.grid, straight.grid)


def test_learning_beats_random_on_line2():
    """A short run already makes line2 in 5x5 far faster than the random 27 steps."""
    task = _task("5x5", "line2")
    learner = HQLLearner(task, Config(hql_steps=200_000, hql_chunk=200_000, seed=2))
    learner.iterate()
    trained = steps_to_goal(task, learner.policy(), 400, seed=1, max_steps=10_000)
    untrained = steps_to_goal(task, None, 400, seed=1, max_steps=10_000)
    assert trained.mean < 0.5 * untrained.mean


def test_train_cli_hql_resume_equals_uninterrupted(tmp_path, capsys):
    """``shapeform train --method hql``: a run stopped after 2 of 4 chunks and resumed
    ends with the same Q tables, history and policy as one run straight through."""

    common = ["train", "--method", "hql", "--shape", "line2", "--world", "5x5", "--steps",
              "20000", "--hql-chunk", "5000", "--seed", "4", "--eval-episodes", "50",
              "--final-eval-episodes", "50", "--quiet"]
    assert main(common + ["--out", str(tmp_path / "a")]) == 0
    assert main(common + ["--out", str(tmp_path / "b"), "--iterations", "2"]) == 0
    assert main(["train", "--out", str(tmp_path / "b"), "--resume", "--iterations", "0",
                 "--quiet"]) == 0
    capsys.readouterr()
    with np.load(tmp_path / "a" / rundir.CHECKPOINT) as a, \
            np.load(tmp_path / "b" / rundir.CHECKPOINT) as b:
        for key in ("learner_q", "learner_rng", "learner_pos", "learner_free_idx",
                    "learner_steps_done", "learner_goals"):
            assert np.array_equal(a[key], b[key]), key
        assert int(a["learner_steps_done"]) == 20_000
    pa = load_policy(tmp_path / "a" / rundir.POLICY)
    pb = load_policy(tmp_path / "b" / rundir.POLICY)
    assert np.array_equal(pa.theta, pb.theta) and pa.method == "hql" and pa.kind == "q"
    ha = rundir.read_history(tmp_path / "a")
    hb = rundir.read_history(tmp_path / "b")
    assert [r["simulated_steps"] for r in ha] == [r["simulated_steps"] for r in hb]
    assert [r["eval_steps_mean"] for r in ha] == [r["eval_steps_mean"] for r in hb]


def test_train_cli_hql_ties_flag(tmp_path, capsys):
    """``--hql-ties lowest`` is a configuration field: saved in config.json, it changes
    the run (an unseen observation means "up", not a random action); a bad value is one
    line and exit status 2."""

    common = ["train", "--method", "hql", "--shape", "line2", "--world", "5x5", "--steps",
              "5000", "--hql-chunk", "5000", "--eval-episodes", "20",
              "--final-eval-episodes", "20", "--quiet"]
    assert main(common + ["--out", str(tmp_path / "random")]) == 0
    assert main(common + ["--out", str(tmp_path / "lowest"), "--hql-ties", "lowest"]) == 0
    assert rundir.read_config(tmp_path / "lowest").hql.ties == "lowest"
    q = {}
    for name in ("random", "lowest"):
        with np.load(tmp_path / name / rundir.CHECKPOINT) as checkpoint:
            q[name] = checkpoint["learner_q"]
    assert not np.array_equal(q["random"], q["lowest"])
    capsys.readouterr()
    assert main(common + ["--out", str(tmp_path / "bad"), "--hql-ties", "highest"]) == 2
    assert "hql-ties" in capsys.readouterr().err
