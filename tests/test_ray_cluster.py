"""The Ray backend on a real two-node cluster (``ray.cluster_utils.Cluster``: a head node
and a second node, each a separate raylet with one CPU, on this machine): the work of a
training run lands on both nodes, and the run's numbers are the serial run's."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import run_numbers

from shapeform.learn.config import TrainConfig
from shapeform.learn.run import train
from shapeform.parallel import RayExecutor

pytestmark = pytest.mark.ray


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


def _run(tmp_path, name, **settings):
    config = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "iterations": 2,
                                    "chains": 4, "t_min": 20_000, "t_max": 200_000,
                                    "eval_episodes": 250, "final_eval_episodes": 500,
                                    "seed": 3, **settings})
    folder = tmp_path / name
    train(config, folder)
    return run_numbers(folder)


def test_work_lands_on_both_nodes(two_nodes):
    ray, _ = two_nodes
    nodes = {n["NodeID"] for n in ray.nodes() if n["Alive"]}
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


def test_a_run_on_the_cluster_is_the_serial_run(tmp_path, two_nodes):
    theta, history = _run(tmp_path, "serial")
    cluster_theta, cluster_history = _run(tmp_path, "cluster", backend="ray")
    assert np.array_equal(theta, cluster_theta)
    assert cluster_history == history
