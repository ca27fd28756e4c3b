"""The Ray backend on a real two-node cluster (``ray.cluster_utils.Cluster``: a head node
and a second node, each a separate raylet with one CPU, on this machine): the work of a
training run and of the 64- and 100-agent curricula (cut to a tiny budget) lands on both
nodes, and the numbers are the serial run's."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from conftest import run_numbers

from shapeform.cli import main
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.learn.curriculum import load_curriculum, run_curriculum
from shapeform.learn.replay import toml_value
from shapeform.learn.run import train
from shapeform.parallel import RayExecutor

pytestmark = [pytest.mark.ray, pytest.mark.usefixtures("every_estimate_on_the_workers")]

ROOT = Path(__file__).resolve().parents[1]
HOLD = 0.1
"""Seconds every recorded Ray task holds its CPU at least: two tasks at once cannot then
share a one-CPU node, so the work of each map is spread over both nodes."""
TINY = {"iterations": 1, "time_limit": 0, "t_min": 10_000, "t_max": 10_000,
        "chain_min": 2_500, "eval_episodes": 20, "final_eval_episodes": 20,
        "eval_max_steps": 2_000}
"""A curriculum's budget cut to a few seconds: one iteration per stage, estimates of
10,000 steps in 4 chains (two pieces, one per CPU), 20 evaluation starts of at most 2,000
steps (the evaluations on the workers are the line2 run's)."""


@pytest.fixture(scope="module")
def two_nodes():
    """A head node and a worker node, one CPU each; the driver joins the head."""
    ray = pytest.importorskip("ray")
    cluster_utils = pytest.importorskip("ray.cluster_utils")
    if ray.is_initialized():
        ray.shutdown()
    cluster = cluster_utils.Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 1, "include_dashboard": False})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False)
    yield ray, cluster
    ray.shutdown()
    cluster.shutdown()


@pytest.fixture
def nodes_used(monkeypatch) -> list[str]:
    """The node of every task the Ray executors run from now on (``RayExecutor.map``
    wrapped: each item's function also returns where it ran, after holding its CPU for
    at least ``HOLD`` seconds; the caller gets the function's results alone)."""
    used: list[str] = []
    plain_map = RayExecutor.map

    def located(fn):
        def run(item):
            """Defined here, so Ray ships it by value (the workers cannot import tests)."""
            import ray as worker_ray

            began = time.perf_counter()
            result = fn(item)
            time.sleep(max(0.0, HOLD - (time.perf_counter() - began)))
            return worker_ray.get_runtime_context().get_node_id(), result
        return run

    def recording_map(self, fn, items, on_result=None):
        report = None if on_result is None else (lambda i, pair: on_result(i, pair[1]))
        pairs = plain_map(self, located(fn), items, report)
        used.extend(node for node, _ in pairs)
        return [result for _, result in pairs]

    monkeypatch.setattr(RayExecutor, "map", recording_map)
    return used


def _alive(ray) -> set[str]:
    return {n["NodeID"] for n in ray.nodes() if n["Alive"]}


def test_work_lands_on_both_nodes(two_nodes):
    ray, _ = two_nodes
    nodes = _alive(ray)
    assert len(nodes) == 2
    def where(seconds: float) -> str:
        """Which node ran this task, after holding its CPU for ``seconds`` (defined here,
        so that Ray ships it by value: the workers cannot import this test module)."""
        import ray as worker_ray

        time.sleep(seconds)
        return worker_ray.get_runtime_context().get_node_id()

    executor = RayExecutor()
    assert executor.workers == 2                      # one CPU on each node
    ran_on = executor.map(where, [0.5] * 6)
    assert set(ran_on) == nodes


def _run(tmp_path, name, **settings):
    config = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "iterations": 2,
                                    "chains": 4, "chain_min": 5_000, "t_min": 20_000,
                                    "t_max": 200_000,
                                    "eval_episodes": 250, "final_eval_episodes": 500,
                                    "seed": 3, **settings})
    folder = tmp_path / name
    train(config, folder)
    return run_numbers(folder)


def test_a_run_on_the_cluster_is_the_serial_run(tmp_path, two_nodes, nodes_used):
    """Its estimates' chains and its final evaluation's second block go to the nodes."""
    ray, _ = two_nodes
    theta, history = _run(tmp_path, "serial")
    assert nodes_used == []
    cluster_theta, cluster_history = _run(tmp_path, "cluster", backend="ray")
    assert set(nodes_used) == _alive(ray)
    assert np.array_equal(theta, cluster_theta)
    assert cluster_history == history


def tiny_curriculum(path: Path, stages: int, folder: Path) -> Path:
    """``path``'s first ``stages`` stages with the budget ``TINY`` (every other setting
    the file's own), written to ``folder/tiny.toml``."""
    curriculum = load_curriculum(path)
    lines = ["[config]"] + [f"{k} = {toml_value(v)}"
                            for k, v in {**curriculum.fixed, **TINY}.items()]
    for name, own in curriculum.stages[:stages]:
        lines += ["", "[[stage]]", f"name = {toml_value(name)}"]
        lines += [f"{k} = {toml_value(v)}" for k, v in own.items() if k not in TINY]
    tiny = folder / "tiny.toml"
    tiny.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return tiny


@pytest.mark.parametrize("name, stages", [("square64", 2), ("square100", 2)])
def test_a_large_group_curriculum_on_the_cluster_is_the_serial_one(
        tmp_path, monkeypatch, two_nodes, nodes_used, name, stages):
    """``train --curriculum docs/large-groups/<name>.toml --backend ray`` (cut to ``TINY``,
    its first stages): every stage's estimates run on both nodes, and its tables, history
    rows and final evaluations are the serial run's; each stage's ``config.json`` records
    the backend and the workers (the second stage starts from the first's policy: at 100
    agents, a shared table for more agents than a file holds tables for)."""
    ray, _ = two_nodes
    monkeypatch.chdir(ROOT)                  # the files name their paths from the checkout
    tiny = tiny_curriculum(ROOT / "docs" / "large-groups" / f"{name}.toml", stages, tmp_path)
    curriculum = load_curriculum(tiny)
    run_curriculum(curriculum, tmp_path / "serial", log=lambda *_: None)
    assert nodes_used == []
    assert main(["train", "--curriculum", str(tiny), "--out", str(tmp_path / "cluster"),
                 "--backend", "ray", "--workers", "2", "--quiet"]) == 0
    assert set(nodes_used) == _alive(ray)
    keys = ("steps_to_goal_mean", "steps_to_goal_sem", "censored", "simulated_steps")
    for folder in curriculum.folders():
        serial, cluster = tmp_path / "serial" / folder, tmp_path / "cluster" / folder
        (theta, history), (cluster_theta, cluster_history) = (run_numbers(serial),
                                                              run_numbers(cluster))
        assert np.array_equal(theta, cluster_theta) and cluster_history == history, folder
        assert ([rundir.read_summary(cluster)[k] for k in keys]
                == [rundir.read_summary(serial)[k] for k in keys]), folder
        recorded = rundir.read_config(cluster)
        assert (recorded.backend, recorded.workers) == ("ray", 2)
        assert rundir.read_config(serial).backend == "serial"
