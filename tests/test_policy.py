"""Policy tables and policy files."""

from __future__ import annotations

import numpy as np
import pytest

from shapeform.errors import ShapeformError
from shapeform.policy import (
    MAX_AGENTS,
    UNIFORM_CUM,
    Policy,
    check_policy_fits,
    for_group,
    load_policy,
    save_policy,
    softmax,
    uniform_policy,
)
from shapeform.task import make_task
from shapeform.world import MAX_AGENTS as MAX_SHAPE_AGENTS
from shapeform.world import load_shape, load_world


@pytest.fixture
def task():
    return make_task(load_world("5x5"), load_shape("line2"))


def test_softmax_is_stable_for_huge_parameters():
    p = softmax(np.array([[1e6, 1e6 - 1, 0, -1e6, 3]]))
    assert np.all(np.isfinite(p)) and np.isclose(p.sum(), 1)
    assert np.isclose(p[0, 0] / p[0, 1], np.e)


def test_ones_are_the_uniform_policy(task):
    policy = uniform_policy(task)
    assert np.allclose(policy.probabilities(), 0.2)
    assert np.array_equal(policy.cumulative()[0, 0], UNIFORM_CUM[0, 0])


def test_epsilon_greedy_probabilities():
    q = np.zeros((1, 3**8, 5))
    q[0, 0, 2] = 1.0
    policy = Policy(theta=q, kind="q", epsilon=0.1, method="hql")
    assert np.allclose(policy.probabilities()[0, 0], [0.02, 0.02, 0.92, 0.02, 0.02])
    assert np.allclose(policy.probabilities(greedy=True)[0, 0], [0, 0, 1, 0, 0])
    assert np.allclose(policy.probabilities()[0, 1], 0.2)  # all tied


def test_policy_file_round_trip_records_what_made_it(tmp_path, task):
    theta = np.random.default_rng(0).normal(size=(2, 3**8, 5))
    policy = Policy(theta=theta, method="gpomdp", shape_name="line2", world_name="5x5",
                    world_ascii=task.world.to_ascii())
    save_policy(tmp_path / "p.npz", policy)
    loaded = load_policy(tmp_path / "p.npz")
    assert np.array_equal(loaded.theta, theta)
    assert (loaded.method, loaded.kind, loaded.shape_name, loaded.world_name) == (
        "gpomdp", "softmax", "line2", "5x5")
    assert not list(tmp_path.glob(".*tmp"))


def test_policy_for_another_group_is_refused(tmp_path, task):
    save_policy(tmp_path / "p.npz", Policy(theta=np.ones((4, 3**8, 5))))
    with pytest.raises(ShapeformError, match="4 agents but shape line2 needs 2"):
        check_policy_fits(load_policy(tmp_path / "p.npz"), task, "p.npz")


def test_for_group_gives_a_single_table_to_any_group_and_refuses_tables_of_their_own(task):
    """A shared table plays a group of any size (its agents set to the task's), unchanged
    otherwise; tables of their own play only their own group."""
    table = np.random.default_rng(1).normal(size=(1, 3**8, 5))
    shared = Policy(theta=table, agents=25, method="gpomdp", shape_name="square25")
    two = for_group(shared, task, "p.npz")
    assert two.n_agents == 2 and two.theta is table and two.method == "gpomdp"
    assert two.per_agent().shape == (2, 3**8, 5)
    assert for_group(two, task) is two
    own = Policy(theta=np.ones((4, 3**8, 5)))
    with pytest.raises(ShapeformError, match="4 agents but shape line2 needs 2"):
        for_group(own, task, "p.npz")


def test_a_shared_table_runs_more_agents_than_a_file_holds_tables_for(tmp_path):
    """One shared table for 100 (a 10x10 square) or 256 agents loads; 257 agents (more than
    a shape holds) and 65 tables of their own (more than MAX_AGENTS) are refused."""
    table = np.random.default_rng(0).normal(size=(1, 3**8, 5))
    for agents in (100, MAX_SHAPE_AGENTS):
        save_policy(tmp_path / "p.npz", Policy(theta=table, agents=agents))
        loaded = load_policy(tmp_path / "p.npz")
        assert loaded.n_agents == agents and np.array_equal(loaded.theta, table)
    with np.load(tmp_path / "p.npz") as data:
        fields = {k: data[k] for k in data.files}
    np.savez(tmp_path / "more.npz", **{**fields, "agents": np.array(MAX_SHAPE_AGENTS + 1)})
    with pytest.raises(ShapeformError, match="agents"):
        load_policy(tmp_path / "more.npz")
    own = np.repeat(table, MAX_AGENTS + 1, axis=0) + np.arange(MAX_AGENTS + 1)[:, None, None]
    save_policy(tmp_path / "own.npz", Policy(theta=own))
    with pytest.raises(ShapeformError, match=f"1 to {MAX_AGENTS} agents"):
        load_policy(tmp_path / "own.npz")


@pytest.mark.parametrize("content, problem", [
    (b"not a zip", "not a shapeform policy"),
    (None, "no 'shapeform-policy' marker"),
    ("table", "expected agents x 6561 x 5"),
    ("version", "version 99 is not supported"),
    ("pickle", "not a shapeform policy"),
])
def test_foreign_policy_files_are_refused(tmp_path, content, problem):
    path = tmp_path / "bad.npz"
    if content is None:
        np.savez(path, theta=np.ones((2, 3**8, 5)))
    elif content == "table":
        np.savez(path, format=np.array("shapeform-policy"), version=np.array(1),
                 theta=np.ones((2, 49, 5)), kind=np.array("softmax"))
    elif content == "version":
        np.savez(path, format=np.array("shapeform-policy"), version=np.array(99),
                 theta=np.ones((2, 3**8, 5)))
    elif content == "pickle":
        np.savez(path, format=np.array("shapeform-policy"), version=np.array(1),
                 theta=np.array([{"evil": 1}], dtype=object), kind=np.array("softmax"))
    else:
        path.write_bytes(content)
    with pytest.raises(ShapeformError, match=problem):
        load_policy(path)


def test_files_are_written_with_the_usual_permissions(tmp_path, task):
    import os
    import stat

    save_policy(tmp_path / "p.npz", uniform_policy(task))
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE((tmp_path / "p.npz").stat().st_mode) == 0o666 & ~mask


def _version1_file(path, theta):
    """A policy file as version 1 wrote it: one table per agent, uncompressed."""
    np.savez(path, format=np.array("shapeform-policy"), version=np.array(1), theta=theta,
             method=np.array("gpomdp"), kind=np.array("softmax"), shape_name=np.array("line2"),
             shape_ascii=np.array("XX"), world_name=np.array("5x5"),
             world_ascii=np.array(".....\n" * 5), epsilon=np.array(0.0),
             symmetric=np.array(False))


def test_version1_files_still_load_and_round_trip(tmp_path):
    theta = np.random.default_rng(1).normal(size=(2, 3**8, 5))
    _version1_file(tmp_path / "old.npz", theta)
    old = load_policy(tmp_path / "old.npz")
    assert np.array_equal(old.theta, theta) and old.shape_name == "line2"
    save_policy(tmp_path / "new.npz", old)
    assert np.array_equal(load_policy(tmp_path / "new.npz").theta, theta)


def test_a_shared_table_is_stored_once_compressed_and_without_pickle(tmp_path):
    rng = np.random.default_rng(2)
    table = np.ones((3**8, 5))
    table[rng.integers(0, 3**8, 500)] += rng.normal(size=(500, 5))
    theta = np.repeat(table[None], 8, axis=0)
    _version1_file(tmp_path / "old.npz", theta)
    save_policy(tmp_path / "new.npz", Policy(theta=theta, method="gpomdp"))
    old_size, new_size = ((tmp_path / n).stat().st_size for n in ("old.npz", "new.npz"))
    assert new_size < old_size / 8
    with np.load(tmp_path / "new.npz", allow_pickle=False) as data:
        assert data["theta"].shape == (1, 3**8, 5) and bool(data["shared"])
        assert int(data["agents"]) == 8
    loaded = load_policy(tmp_path / "new.npz")
    assert loaded.n_agents == 8 and loaded.shared and loaded.theta.shape == (1, 3**8, 5)
    assert np.array_equal(loaded.per_agent(), theta)      # a row per agent only on request
    assert np.array_equal(loaded.probabilities(), softmax(theta))


def test_a_shared_table_flows_once_and_gives_the_numbers_of_its_repeated_copies(tmp_path):
    """A shared policy held as one table (as the learner makes it and a file loads it) is
    saved as the same file as its table repeated per agent, and the kernels sample the
    same episodes from its one cumulative table."""
    from shapeform.evaluate import episode_steps

    task = make_task(load_world("5x5"), load_shape("square4"))
    table = np.random.default_rng(3).normal(size=(1, 3**8, 5))
    one = Policy(theta=table, method="gpomdp", agents=4)
    repeated = Policy(theta=np.repeat(table, 4, axis=0), method="gpomdp")
    assert one.shared and not repeated.shared and one.cumulative().shape[0] == 1
    save_policy(tmp_path / "one.npz", one)
    save_policy(tmp_path / "rep.npz", repeated)
    with np.load(tmp_path / "one.npz") as a, np.load(tmp_path / "rep.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        assert all(np.array_equal(a[k], b[k]) for k in a.files)
    assert np.array_equal(episode_steps(task, one, 300, seed=4, max_steps=5000),
                          episode_steps(task, repeated, 300, seed=4, max_steps=5000))
    with pytest.raises(ShapeformError, match="holds 2 tables"):
        Policy(theta=np.ones((2, 3**8, 5)), agents=4)


def test_distinct_tables_are_kept_apart(tmp_path):
    theta = np.ones((3, 3**8, 5))
    theta[2, 7, 1] = 2.0
    save_policy(tmp_path / "p.npz", Policy(theta=theta))
    with np.load(tmp_path / "p.npz", allow_pickle=False) as data:
        assert data["theta"].shape == (3, 3**8, 5) and not bool(data["shared"])
    assert np.array_equal(load_policy(tmp_path / "p.npz").theta, theta)
