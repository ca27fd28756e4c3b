"""Perturbations (issue 23): slips, sensor errors, asynchrony and stalls. Every kernel that
steps agents is held to its twin in ``shapeform.reference`` draw for draw with
perturbations on; the contract's invariants hold under them (property tests over random
worlds); each perturbation's rate is measured against its parameter; all off, the runs are
today's, bit for bit; and the options travel through the command line, the run's
config.json and the policy file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import examples, random_cum, tasks, world_sets
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform import kernels, reference
from shapeform.cli import main
from shapeform.env import ShapeFormationEnv
from shapeform.errors import ShapeformError
from shapeform.evaluate import evaluate_policy, steps_to_goal, table_act
from shapeform.kernels import gpomdp as kgpomdp
from shapeform.kernels import hql as khql
from shapeform.kernels import noise
from shapeform.learn import rundir
from shapeform.learn.gpomdp import chain_buffers
from shapeform.perturbations import Perturbations, parse_stall
from shapeform.policy import UNIFORM_CUM, load_policy
from shapeform.reference import gpomdp as rgpomdp
from shapeform.reference import hql as rhql
from shapeform.reference import lockstep as rlockstep
from shapeform.reference import vector as rvector
from shapeform.seeding import EVAL, stream_state
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.vector import SharedPolicyVectorEnv, VectorEnv
from shapeform.world import load_shape, load_world

ROOT = Path(__file__).resolve().parents[1]
PROPERTY = settings(max_examples=examples(40), deadline=None)
LEVELS = st.sampled_from([0.0, 0.0, 0.1, 0.5, 1.0])
NOISE = st.builds(Perturbations, slip=LEVELS, sensor_miss=LEVELS, sensor_ghost=LEVELS,
                  wall_miss=LEVELS, activation=st.sampled_from([1.0, 1.0, 0.7, 0.2]),
                  stall=st.sampled_from([0.0, 0.0, 0.1, 0.4]),
                  stall_steps=st.integers(1, 4))
ALL_ON = Perturbations(slip=0.2, sensor_miss=0.15, sensor_ghost=0.1, wall_miss=0.1,
                       activation=0.8, stall=0.1, stall_steps=3)


def state(seed: int) -> np.ndarray:
    return np.array([seed], dtype=np.uint64)


def square4(world: str = "7x7"):
    return make_task(load_world(world), load_shape("square4")).perturbed(ALL_ON)


# --- kernels against their twins, perturbations on ---------------------------------------

@PROPERTY
@given(task=st.one_of(tasks(), world_sets()), noise=NOISE, seed=st.integers(0, 2**63),
       uniform=st.booleans())
def test_rollouts_under_perturbations_equal_twin(task, noise, seed, uniform):
    task = task.perturbed(noise)
    cum = UNIFORM_CUM if uniform else random_cum(np.random.default_rng(seed % 991),
                                                 task.n_agents)
    out = np.zeros(4, dtype=np.int64)
    finals = np.zeros((4, task.n_agents), dtype=np.int64)
    s = state(seed)
    noise = task.perturbations.kernel()
    kernels.steps_to_goal(task.kernel(), cum, uniform, 4, 30, s, out, finals, noise)
    twin, twin_finals, twin_state = reference.steps_to_goal(task, cum, uniform, 4, 30, seed)
    assert out.tolist() == twin and finals.tolist() == twin_finals
    assert int(s[0]) == twin_state

    cells = np.zeros((50, task.n_agents), dtype=np.int64)
    rewards = np.zeros(50, dtype=np.int8)
    s = state(seed)
    goals = kernels.continuing_run(task.kernel(), cum, uniform, 50,
                                   kernels.Training(7, 0, 0, 0, noise), s, cells, rewards)
    t_cells, t_rewards, t_state = reference.continuing_run(task, cum, uniform, 50, seed, 7)
    assert rewards.tolist() == t_rewards and goals == sum(t_rewards)
    assert int(s[0]) == t_state
    if not uniform:
        assert cells.tolist() == t_cells

    frames = np.zeros((31, task.n_agents), dtype=np.int64)
    drawn = np.zeros((30, task.n_agents), dtype=np.int64)
    steps = kernels.record_episode(task.kernel(), cum, uniform, 30, state(seed), frames, drawn,
                                   noise)
    twin_actions: list[list[int]] = []
    twin_frames, _ = reference.record_episode(task, cum, uniform, 30, seed, twin_actions)
    assert [[task.to_cell(p) for p in f] for f in frames[: steps + 1]] == twin_frames
    assert drawn[:steps].tolist() == twin_actions


KINDS = {  # a run's perturbations, and the kind of loop training_steps runs them in
    "off": (Perturbations(), 0),
    "slip": (Perturbations(slip=0.2), noise.SLIPS),
    "stall": (Perturbations(stall=0.2, stall_steps=3), noise.STALLS),
    "activation": (Perturbations(activation=0.7), noise.IDLES),
    "sensor, one rate": (Perturbations(sensor_miss=0.1, sensor_ghost=0.1, wall_miss=0.1),
                         noise.READS + noise.FAST),
    "sensor, two rates": (Perturbations(sensor_miss=0.2, sensor_ghost=0.1), noise.READS),
    "slip and stall": (Perturbations(slip=0.1, stall=0.1, stall_steps=2),
                       noise.SLIPS + noise.STALLS),
    "activation and slip": (Perturbations(activation=0.8, slip=0.3), noise.IDLES + noise.SLIPS),
    "all": (ALL_ON, noise.READS + noise.STALLS + noise.IDLES + noise.SLIPS),
}


@pytest.mark.parametrize("uniform", [False, True])
@pytest.mark.parametrize("name", list(KINDS))
def test_every_kind_of_loop_is_the_twins_run(name, uniform):
    """``training_steps`` runs each kind of perturbations in a loop compiled for it
    (``simulator._training_loop``; any other kind in the loop for all): the kind is the
    perturbations that draw (a uniform policy reads nothing), and each loop gives the twin's
    run, draw for draw, also across calls."""
    noise_on, kind = KINDS[name]
    task = make_task(load_world("7x7"), load_shape("square4")).perturbed(noise_on)
    perturb = task.perturbations.kernel()
    reads = bool(kind & noise.READS) and not uniform
    expected = kind if reads else kind & ~(noise.READS | noise.FAST)
    assert noise.kind_of(noise.sensor_setting(perturb, uniform),
                         noise.act_setting(perturb)) == expected
    cum = UNIFORM_CUM if uniform else random_cum(np.random.default_rng(3), task.n_agents)
    cells = np.zeros((120, task.n_agents), dtype=np.int64)
    rewards = np.zeros(120, dtype=np.int8)
    s = state(21)
    k = task.kernel()
    walk = kernels.training_walk(k, task.n_agents, 0, s)
    training = kernels.Training(7, 0, 0, 0, perturb)
    since = 0
    for lo, hi in ((0, 50), (50, 120)):  # two calls: the stall counters carry over
        _, since = kernels.training_steps(k, walk, since, cum, uniform, training, s, hi - lo,
                                          cells[lo:hi], rewards[lo:hi])
    t_cells, t_rewards, t_state = reference.continuing_run(task, cum, uniform, 120, 21, 7)
    assert rewards.tolist() == t_rewards and int(s[0]) == t_state
    if not uniform:
        assert cells.tolist() == t_cells


def test_gpomdp_counts_under_perturbations_equal_twin():
    task = square4()
    cum = random_cum(np.random.default_rng(3), 1)
    counts = np.zeros((4, N_OBS * N_ACTIONS))
    goals = kgpomdp.gpomdp_counts(task.kernel(), cum, 3000,
                                  kernels.Training(0, 0, 0, 0, task.perturbations.kernel()), 0.5, 64,
                                  state(19), counts,
                                  (np.zeros((0, N_OBS * N_ACTIONS)), np.zeros((0, N_OBS)),
                                   np.zeros(1)), chain_buffers(task, 0.5, 3000))
    twin, twin_goals, _ = rgpomdp.gpomdp_counts(task, cum, 3000, 0.5, 19)
    assert goals == twin_goals > 0
    np.testing.assert_allclose(counts, twin, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("terminal", [True, False])
def test_hql_under_perturbations_equals_twin_across_calls(terminal):
    task = square4("3x3")
    n = task.n_agents
    q_k, q_r = np.zeros((n, N_OBS, N_ACTIONS)), np.zeros((n, N_OBS, N_ACTIONS))
    grid, pos, free = task.grid0.copy(), np.full(n, -1, dtype=np.int64), task.free_idx.copy()
    since, s, frozen = np.zeros(1, np.int64), state(9), np.zeros(n, np.int64)
    pos_r = free_r = None
    s_r, since_r, frozen_r = 9, 0, [0] * n
    for chunk in (400, 900):  # the stall counters carry over between calls
        g_k = khql.hysteretic_q(task.kernel(free), q_k, chunk, 25, 0,
                                khql.HqlParams(0.1, 0.01, 0.9, 0.1, terminal, False),
                                (grid, pos, since, s, frozen),
                                (np.zeros(n, np.int64), np.zeros(n, np.int64)),
                                task.perturbations.kernel())
        g_r, pos_r, free_r, s_r, since_r = rhql.hysteretic_q(
            task, q_r, chunk, 0.1, 0.01, 0.9, 0.1, terminal, s_r, pos_r, free_r, False, 25,
            since_r, frozen=frozen_r)
        assert g_k == g_r and list(pos) == pos_r and list(free) == free_r
        assert int(s[0]) == s_r and int(since[0]) == since_r and frozen.tolist() == frozen_r
        assert np.array_equal(q_k, q_r)
    assert np.count_nonzero(q_k) > 0


def test_vector_env_under_perturbations_equals_twin_and_the_single_env():
    shape, world = load_shape("square4"), load_world("5x5")
    venv = VectorEnv("square4", "5x5", num_envs=3, seed=4, max_cycles=9, perturbations=ALL_ON)
    single = ShapeFormationEnv("square4", "5x5", max_cycles=9, perturbations=ALL_ON.as_dict())
    twins = [rvector.seeded_instance(world, int(stream_state(4 + g)[0]), ALL_ON)
             for g in range(3)]
    obs, _ = venv.reset()
    first, _ = single.reset(seed=4)
    assert obs.tolist() == [rvector.start(world, shape, False, t) for t in twins]
    assert list(first.values()) == obs[0].tolist()
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(60):
        actions = rng.integers(0, 5, size=(3, 4))
        obs, rewards, term, trunc, _ = venv.step(actions)
        steps = rvector.step_instances(world, shape, False, 9, twins, actions.tolist())
        assert obs.tolist() == [s.obs for s in steps]
        assert rewards.tolist() == [s.reward for s in steps]
        assert term.tolist() == [s.terminated for s in steps]
        assert trunc.tolist() == [s.truncated for s in steps]
        live = single.step({f"agent_{i}": int(a) for i, a in enumerate(actions[0])})
        if steps[0].final_obs is None:
            assert list(live[0].values()) == obs[0].tolist()
        else:
            assert list(live[0].values()) == steps[0].final_obs
            ended += 1
            assert list(single.reset()[0].values()) == obs[0].tolist()
    assert ended > 0


def test_the_shared_policy_vector_env_takes_the_perturbations():
    envs = SharedPolicyVectorEnv("square4", "5x5", instances=2, seed=1, perturbations=ALL_ON)
    assert envs.vector.perturbations == ALL_ON
    assert SharedPolicyVectorEnv("square4", "5x5").vector.perturbations.off


def test_the_sb3_adapter_passes_the_perturbations_on(monkeypatch):
    """``sb3_vec_env(perturbations=...)`` builds its ``SharedPolicyVectorEnv`` with them
    (the adapter class itself needs Stable-Baselines3, which ``tests/deeprl_check.py``
    runs in the deep-RL venv; here it is replaced by the environment it wraps)."""
    from shapeform.vector import sb3

    monkeypatch.setattr(sb3, "_adapter", lambda: lambda envs: envs)
    envs = sb3.sb3_vec_env("square4", "5x5", 2, seed=1, perturbations={"slip": 0.3})
    assert envs.vector.perturbations == Perturbations(slip=0.3)
    assert sb3.sb3_vec_env("square4", "5x5").vector.perturbations.off
    twin = SharedPolicyVectorEnv("square4", "5x5", 2, seed=1, observation="onehot",
                                 perturbations={"slip": 0.3})
    first, _ = envs.reset()
    assert np.array_equal(first, twin.reset()[0])
    rng = np.random.default_rng(2)
    for _ in range(20):
        actions = rng.integers(0, 5, size=envs.num_envs)
        assert np.array_equal(envs.step(actions)[0], twin.step(actions)[0])


def hashed(codes: list[int], uniforms: list[float]) -> list[int]:
    """A policy of the observation and the draw (deterministic given both)."""
    return [(7 * c + int(5 * u)) % 5 for c, u in zip(codes, uniforms)]


@settings(max_examples=examples(15), deadline=None)
@given(task=st.one_of(tasks(max_side=5, max_agents=4), world_sets(max_side=5)), noise=NOISE,
       seed=st.integers(0, 2**32 - 1), episodes=st.integers(1, 12),
       max_steps=st.integers(1, 30))
def test_lockstep_evaluation_under_perturbations_equals_twin(task, noise, seed, episodes,
                                                             max_steps):
    """``evaluate_policy`` (the lockstep blocks) carries the task's perturbations: its
    blocks equal ``reference.lockstep`` under them, reading for reading, draw for draw."""
    task = task.perturbed(noise)
    raw = rlockstep.block_steps(task, hashed, episodes, max_steps,
                                int(stream_state(seed, EVAL, 0)[0]))
    stats = evaluate_policy(task, lambda c, u: (7 * c + (5 * u).astype(np.int64)) % 5,
                            episodes, seed, max_steps, uniforms=True)
    steps = [-1 - r if r < 0 else r for r in raw]
    assert stats.episodes == len(raw) and stats.censored == sum(r < 0 for r in raw)
    assert stats.mean == pytest.approx(np.mean(steps)) and stats.max == max(steps)


def test_a_table_through_the_lockstep_blocks_is_steps_to_goal_under_perturbations():
    """A table sampled from the handed-out draws gives ``steps_to_goal``'s numbers, also
    with every perturbation on (its readings and moves are the kernel's)."""
    task = make_task(load_world("5x5"), load_shape("square4")).perturbed(ALL_ON)
    policy = load_policy(ROOT / "docs" / "square4-policy.npz")
    direct = steps_to_goal(task, policy, 40, seed=3, max_steps=300)
    lock = evaluate_policy(task, table_act(policy, task.n_agents), 40, seed=3, max_steps=300,
                           uniforms=True)
    assert (lock.mean, lock.censored, lock.max) == (direct.mean, direct.censored, direct.max)


# --- the contract's invariants under perturbations ---------------------------------------

@PROPERTY
@given(task=tasks(), noise=NOISE, seed=st.integers(0, 2**63))
def test_perturbed_steps_keep_agents_apart_on_free_cells(task, noise, seed):
    task = task.perturbed(noise)
    k = task.kernel()
    cum = random_cum(np.random.default_rng(seed % 997), task.n_agents)
    s = state(seed)
    walk = kernels.training_walk(k, task.n_agents, 0, s)
    training = kernels.Training(0, 0, 0, 0, task.perturbations.kernel())
    grid, pos = walk[0], walk[1]
    since = 0
    none = (np.zeros((0, task.n_agents), np.int32), np.zeros(0, np.int8))
    for _ in range(25):
        _, since = kernels.training_steps(k, walk, since, cum, False, training, s, 1, *none)
        assert len(set(pos.tolist())) == task.n_agents, "agents overlap"
        assert all(task.world.is_free(*task.to_cell(p)) for p in pos), "a blocked cell"
        assert np.flatnonzero(grid == 1).tolist() == sorted(pos.tolist()), "occupancy"
        assert np.array_equal(grid[grid != 1], task.grid0[grid != 1])
        assert (walk[4] >= 0).all() and (walk[4] < noise.stall_steps).all()


# --- each perturbation's rate against its parameter --------------------------------------

def open_floor(noise: Perturbations):
    """Four agents far apart in an empty 30x30 world: no move is ever blocked."""
    task = make_task(load_world("30x30"), load_shape("square4")).perturbed(noise)
    grid = task.grid0.copy()
    pos = np.array([task.to_flat((r, c)) for r, c in [(5, 5), (5, 20), (20, 5), (20, 20)]])
    grid[pos] = 1
    return task, grid, pos


def moved_fraction(noise: Perturbations, steps: int) -> tuple[float, list[int]]:
    """Every agent chooses "right" at every step (and is put back home after it): the share
    of agent-steps in which it moved, and the lengths of its runs of consecutive waits."""
    task, grid, home = open_floor(noise)
    pos = home.copy()
    frozen = np.zeros(4, np.int64)
    s = state(5)
    moved, runs, current = 0, [], [0] * 4
    for _ in range(steps):
        kernels.step_agents(grid, pos, np.ones(4, np.int64), task.moves,
                            task.perturbations.kernel(), frozen, s)
        for i in range(4):
            if pos[i] != home[i]:
                moved += 1
                if current[i]:
                    runs.append(current[i])
                current[i] = 0
            else:
                current[i] += 1
        grid[pos] = 0
        grid[home] = 1
        pos[:] = home
    return moved / (4 * steps), runs


def test_slip_fails_the_measured_share_of_moves():
    share, _ = moved_fraction(Perturbations(slip=0.3), 40_000)
    assert abs((1 - share) - 0.3) < 0.01  # 160,000 moves: sd 0.0011


def test_activation_lets_the_measured_share_of_agents_act():
    share, _ = moved_fraction(Perturbations(activation=0.6), 40_000)
    assert abs(share - 0.6) < 0.01


def test_stalls_freeze_at_the_measured_rate_for_exactly_d_steps():
    share, runs = moved_fraction(Perturbations(stall=0.05, stall_steps=4), 40_000)
    # between freezes an agent moves 1/0.05 - 1 = 19 steps on average, then waits 4
    assert abs(share - 19 / 23) < 0.01
    lengths = np.bincount(runs)
    assert set(np.flatnonzero(lengths)) <= {4, 8, 12, 16, 20}  # back-to-back freezes add up
    assert lengths[4] > 0.9 * len(runs)


def agent_steps(noise: Perturbations, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As ``moved_fraction``, for every agent-step: its stall counter before and after the
    step, and whether it moved."""
    task, grid, home = open_floor(noise)
    pos = home.copy()
    frozen = np.zeros(4, np.int64)
    s = state(6)
    before, after, moved = (np.zeros((steps, 4), np.int64) for _ in range(3))
    for t in range(steps):
        before[t] = frozen
        kernels.step_agents(grid, pos, np.ones(4, np.int64), task.moves,
                            task.perturbations.kernel(), frozen, s)
        after[t] = frozen
        moved[t] = pos != home
        grid[pos] = 0
        grid[home] = 1
        pos[:] = home
    return before, after, moved.astype(bool)


@pytest.mark.parametrize("noise", [
    Perturbations(stall=0.1, stall_steps=3, activation=0.6),
    Perturbations(stall=0.1, stall_steps=3, slip=0.3),
    Perturbations(activation=0.6, slip=0.3),
    Perturbations(stall=0.1, stall_steps=3, activation=0.6, slip=0.3)], ids=str)
def test_two_or_more_act_perturbations_each_at_its_measured_rate(noise):
    """With two or more of stalls, activation and slips on, their tests are fields of one
    draw an agent (``noise.act_fields``): each still strikes at its own rate. A free agent
    (stall counter 0) freezes (counter ``D - 1``) at rate ``stall``; a free agent that did
    not freeze moves with probability ``activation * (1 - slip)``; a frozen one never."""
    before, after, moved = agent_steps(noise, 40_000)
    free = before == 0
    if noise.stall > 0:
        froze = after == noise.stall_steps - 1
        assert abs(froze[free].mean() - noise.stall) < 0.005  # >= 100,000 tests: sd 0.001
        assert not moved[~free].any() and (after[~free] == before[~free] - 1).all()
        acting = free & ~froze
    else:
        assert (after == 0).all()
        acting = free
    assert not moved[free & ~acting].any()
    assert abs(moved[acting].mean() - noise.activation * (1 - noise.slip)) < 0.01


@pytest.mark.parametrize("content, field, read_as", [
    (1, "sensor_miss", 0), (0, "sensor_ghost", 1), (2, "wall_miss", 0)])
def test_sensor_errors_misread_the_measured_share_of_cells(content, field, read_as):
    """An agent amid 8 other agents, in an empty neighbourhood, or in a corner (5 walls):
    the share of its cells of that kind read wrongly, over 20,000 readings."""
    task = make_task(load_world("5x5"), load_shape("square4")).perturbed(
        Perturbations(**{field: 0.2}))
    grid = task.grid0.copy()
    p = task.to_flat((0, 0) if content == 2 else (2, 2))
    grid[p] = 1
    if content == 1:
        grid[p + task.nbr] = 1
    truth = grid[p + task.nbr].tolist()
    s = state(8)
    hits = trials = 0
    for _ in range(20_000):
        code = kernels.sense(grid, p, task.nbr, task.perturbations.kernel(), s)
        for k, true in enumerate(truth):
            got = (code // 3**k) % 3
            if true == content:
                trials += 1
                hits += got == read_as
            else:
                assert got == true  # the other kinds of cell are read correctly
    assert trials >= 20_000 * 5
    assert abs(hits / trials - 0.2) < 0.008  # >= 100,000 cells: sd 0.0013


def test_the_fast_reading_table_is_the_contracts_misreading():
    """``noise._READ4`` (4 cells' code from their contents and error bits) is
    ``rules.misread`` cell by cell, for every choice of the contents that are misread."""
    from shapeform.kernels.noise import _READ4
    from shapeform.kernels.rules import misread

    for m in range(8):
        limits = tuple(1 if (m >> c) & 1 else 0 for c in range(3))  # number 0 < 1: misread
        for e in range(16):
            for b in range(256):
                cells = [(b >> (2 * k)) & 3 for k in range(4)]
                if 3 in cells:
                    continue  # no cell holds content 3
                want = sum(misread(c, 0 if (e >> k) & 1 else 1, limits) * 3**k
                           for k, c in enumerate(cells))
                assert _READ4[4096 * m + 256 * e + b] == want


# --- all off: today's runs, bit for bit --------------------------------------------------

def test_all_off_is_todays_run():
    """Golden numbers of the kernels before perturbations existed (main at 58bfc7c)."""
    policy = load_policy(ROOT / "docs" / "square4-policy.npz")
    task = make_task(load_world("7x7"), load_shape("square4"))
    assert task.perturbations.kernel() == kernels.NO_PERTURBATIONS
    assert steps_to_goal(task, policy, 500, 7).mean == 8.264
    rec = np.zeros((300, 4), np.int32)
    s = state(11)
    goals = kernels.continuing_run(task.kernel(), policy.cumulative(), False, 300,
                                   kernels.Training(0, 0, 0), s, rec, np.zeros(300, np.int8))
    assert (goals, int(s[0]), int(rec.astype(np.int64).sum())) == (
        37, 10735134177488752371, 4085622)


def test_one_act_perturbation_draws_as_before_the_fields():
    """A run with at most one of stalls, activation and slips on draws as before step 2
    could cut its tests from one draw (main at 874c71e): every committed perturbed figure
    stands, bit for bit."""
    policy = load_policy(ROOT / "docs" / "square4-policy.npz")
    runs = {Perturbations(slip=0.2, sensor_miss=0.1, sensor_ghost=0.1): (15, 558142319247447762, 6064564),
            Perturbations(activation=0.7): (26, 539452612776795591, 3515631),
            Perturbations(stall=0.2, stall_steps=3, sensor_miss=0.05): (16, 9082123717642485900, 4448475)}
    for noise_on, golden in runs.items():
        task = make_task(load_world("7x7"), load_shape("square4")).perturbed(noise_on)
        rec = np.zeros((300, 4), np.int32)
        s = state(11)
        goals = kernels.continuing_run(task.kernel(), policy.cumulative(), False, 300,
                                       kernels.Training(0, 0, 0, 0, task.perturbations.kernel()),
                                       s, rec, np.zeros(300, np.int8))
        assert (goals, int(s[0]), int(rec.astype(np.int64).sum())) == golden, noise_on.spec()


def test_off_values_take_no_draw():
    task, grid, pos = open_floor(Perturbations(stall=0.0, stall_steps=5))
    s = state(3)
    kernels.step_agents(grid, pos, np.ones(4, np.int64), task.moves,
                        task.perturbations.kernel(), np.zeros(4, np.int64), s)
    assert int(s[0]) == 3 and task.perturbations.off


# --- the options: values, files, the command line ----------------------------------------

@pytest.mark.parametrize("bad", [{"slip": 1.5}, {"sensor_miss": -0.1},
                                 {"activation": float("nan")}, {"stall": 0.1, "stall_steps": 0}])
def test_bad_values_are_refused_in_one_line(bad):
    with pytest.raises(ShapeformError, match="^--"):
        Perturbations(**bad)


@pytest.mark.parametrize("text", ["0.1", "0.1,2,3", "0.1,x", "2,3", "0.1,0"])
def test_bad_stall_is_refused(text):
    with pytest.raises(ShapeformError, match="--stall"):
        parse_stall(text)


def test_saved_forms_read_back():
    assert Perturbations.from_spec(ALL_ON.spec()) == ALL_ON
    assert Perturbations.from_dict(ALL_ON.as_dict()) == ALL_ON
    assert Perturbations().spec() == "" and Perturbations().label() == "none"
    assert ALL_ON.label().startswith("slip 0.2, sensor-miss 0.15")
    with pytest.raises(ShapeformError, match="unknown perturbations"):
        Perturbations.from_dict({"slipp": 0.1})


def test_old_files_load_without_perturbations():
    for name in ("v0.1-gpomdp", "v0.1-hql"):
        folder = ROOT / "tests" / "fixtures" / name
        assert rundir.read_config(folder).perturbations.value().off
        assert load_policy(folder / "policy.npz").perturbations.off


def test_train_eval_and_show_cli_carry_the_perturbations(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--shape", "line2", "--out", str(out), "--iterations", "1",
                 "--quiet", "--slip", "0.2", "--stall", "0.05,3", "--sensor-ghost", "0.1",
                 "--final-eval-episodes", "50"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["perturbations"]["slip"] == 0.2
    assert saved["perturbations"]["stall"] == "0.05,3"
    trained = Perturbations(slip=0.2, sensor_ghost=0.1, stall=0.05, stall_steps=3)
    assert rundir.read_config(out).perturbations.value() == trained
    assert load_policy(out / rundir.POLICY).perturbations == trained
    capsys.readouterr()
    assert main(["eval", "--policy", str(out / rundir.POLICY), "--episodes", "50",
                 "--activation", "0.5", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["trained_with"] == trained.as_dict()
    assert result["perturbations"] == Perturbations(activation=0.5).as_dict()
    assert main(["show", "--policy", str(out / rundir.POLICY), "--slip", "0.5"]) == 0
    assert "t = 0" in capsys.readouterr().out


@pytest.mark.parametrize("flags", [["--slip", "2"], ["--stall", "0.1"], ["--wall-miss", "x"],
                                   ["--stall", "0.1,0"]])
def test_bad_values_on_the_command_line_exit_2_in_one_line(flags, capsys):
    assert main(["eval", "--shape", "line2", "--world", "5x5", "--episodes", "5",
                 *flags]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("shapeform: error: --")
    assert main(["train", "--shape", "line2", "--out", "unused", *flags]) == 2


def test_the_command_line_refuses_a_bad_value_with_status_2():
    result = subprocess.run([sys.executable, "-m", "shapeform.cli", "show", "--shape",
                             "line2", "--world", "5x5", "--sensor-miss", "1.01"],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2
    assert result.stderr.strip() == ("shapeform: error: --sensor-miss: 1.01 is above the most "
                                     "allowed, 1.0")
