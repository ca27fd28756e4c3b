"""Recorded episodes (``shapeform.episode``): the kernel's frames equal the plain-Python
twin's for the stream of a seed, every frame is a legal configuration reached by legal
moves, and ``reached`` agrees with the goal set enumerated by ``world.placements``."""

from __future__ import annotations

import numpy as np
from conftest import examples, tasks
from hypothesis import given, settings
from hypothesis import strategies as st

from shapeform import reference
from shapeform.episode import Episode, record_episode
from shapeform.policy import UNIFORM_CUM, Policy
from shapeform.seeding import SHOW, stream_state
from shapeform.task import MOVES, N_ACTIONS, N_OBS, Task, make_task
from shapeform.world import load_shape, load_world, placements

PROPERTY = settings(max_examples=examples(100), deadline=None)


def random_policy(task: Task, seed: int) -> Policy:
    theta = np.random.default_rng(seed).normal(0, 2, size=(task.n_agents, N_OBS, N_ACTIONS))
    return Policy(theta=theta, method="gpomdp")


@PROPERTY
@given(task=tasks(), seed=st.integers(0, 2**32 - 1), trained=st.booleans(),
       max_steps=st.integers(0, 60))
def test_frames_equal_the_twins_for_the_seeds_stream(task, seed, trained, max_steps):
    policy = random_policy(task, seed % 1000) if trained else None
    episode = record_episode(task, policy, seed, max_steps)
    cum = policy.cumulative() if policy is not None else UNIFORM_CUM
    twin_actions: list[list[int]] = []
    twin, _ = reference.record_episode(task, cum, policy is None, max_steps,
                                       int(stream_state(seed, SHOW)[0]), twin_actions)
    assert episode.frames() == twin
    assert episode.steps == len(twin) - 1
    assert episode.actions.tolist() == twin_actions


@PROPERTY
@given(task=tasks(), seed=st.integers(0, 2**32 - 1), trained=st.booleans())
def test_frames_are_legal_and_reached_is_the_first_goal(task, seed, trained):
    policy = random_policy(task, seed % 1000) if trained else None
    max_steps = 50
    episode = record_episode(task, policy, seed, max_steps)
    goals = {frozenset(p) for p in placements(task.world, task.shape, task.symmetric)}
    frames = episode.frames()
    assert len(frames) == episode.steps + 1
    for t, frame in enumerate(frames):
        assert len(set(frame)) == task.n_agents, "agents overlap"
        assert all(task.world.is_free(*c) for c in frame), "agent on a blocked cell"
        if t > 0:
            steps = {(r - r0, c - c0) for (r0, c0), (r, c) in zip(frames[t - 1], frame)}
            assert steps <= set(MOVES)
        if t < episode.steps:
            assert frozenset(frame) not in goals, "the episode ran past a goal"
    assert episode.reached == (frozenset(frames[-1]) in goals)
    assert episode.reached or episode.steps == max_steps


def test_episode_arrays_agree_and_are_read_only():
    task = make_task(load_world("7x7"), load_shape("square4"))
    episode = record_episode(task, None, 4, 30)
    assert isinstance(episode, Episode) and episode.max_steps == 30
    assert episode.positions.shape == (episode.steps + 1, 4)
    assert episode.cells.shape == (episode.steps + 1, 4, 2)
    assert episode.positions.dtype == episode.cells.dtype == np.int64
    assert episode.actions.shape == (episode.steps, 4) and episode.actions.dtype == np.int64
    assert [[task.to_cell(p) for p in row] for row in episode.positions] == episode.frames()
    assert not any(a.flags.writeable for a in (episode.positions, episode.cells,
                                               episode.actions))


def test_a_seed_gives_the_same_episode_and_seeds_differ():
    task = make_task(load_world("5x5"), load_shape("line2"))
    runs = [record_episode(task, None, s, 200).frames() for s in (1, 1, 2)]
    assert runs[0] == runs[1] and runs[0] != runs[2]


def test_a_start_that_is_a_goal_is_an_episode_of_no_steps():
    task = make_task(load_world("2x1"), load_shape("line2"))
    episode = record_episode(task, None, 0, 10)
    assert episode.steps == 0 and episode.reached and len(episode.frames()) == 1


def test_greedy_q_policy_acts_on_its_best_action():
    task = make_task(load_world("5x5"), load_shape("line2"))
    q = np.zeros((2, N_OBS, N_ACTIONS))
    q[:, :, 1] = 1.0  # always "right"
    policy = Policy(theta=q, method="hql", kind="q", epsilon=0.5)
    episode = record_episode(task, policy, 3, 10, greedy=True)
    for before, after in zip(episode.frames(), episode.frames()[1:]):
        assert all(c >= c0 and r == r0 for (r0, c0), (r, c) in zip(before, after))
