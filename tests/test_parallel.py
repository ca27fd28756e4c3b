"""Executors: every backend returns ``[fn(x) for x in items]`` in order, and a training run
gives the same policy table and history with any backend and any number of workers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import run_numbers

from shapeform.errors import ShapeformError
from shapeform.evaluate import episode_steps
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.learn.gpomdp import chain_plan
from shapeform.learn.run import Run, train
from shapeform.parallel import (
    ProcessExecutor,
    SerialExecutor,
    make_executor,
    split,
)
from shapeform.task import make_task
from shapeform.world import load_shape, load_world


@pytest.fixture(scope="module")
def local_ray():
    """A real local Ray instance for this module (started once: it takes ~10 s). Only the
    tests that use it need Ray installed."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def processes():
    with ProcessExecutor(2) as executor:
        yield executor


def test_split_keeps_order_and_covers_everything():
    for n in range(12):
        for parts in range(1, 6):
            pieces = split(list(range(n)), parts)
            assert [x for p in pieces for x in p] == list(range(n))
            assert len(pieces) == max(1, min(parts, n))
            assert all(pieces) or n == 0


def test_make_executor_refuses_unknown_backends():
    assert isinstance(make_executor("serial"), SerialExecutor)
    with pytest.raises(ShapeformError):
        make_executor("threads")
    with pytest.raises(ShapeformError):
        make_executor("processes", -1)
    with pytest.raises(ShapeformError):
        TrainConfig(backend="gpu")


@pytest.mark.ray
def test_every_backend_maps_in_order(processes, local_ray):
    items = [3, -1, 4, -1, -5, 9, -2]  # fn must be importable by every worker: a builtin
    seen: list[int] = []
    for executor in (SerialExecutor(), processes, make_executor("ray")):
        seen.clear()
        assert executor.map(abs, items, on_result=lambda i, r: seen.append(i)) == \
            [abs(x) for x in items]
        assert sorted(seen) == list(range(len(items)))
        assert executor.map(abs, []) == []


def test_evaluation_blocks_do_not_depend_on_the_workers(processes):
    task = make_task(load_world("5x5"), load_shape("line2"))
    serial = episode_steps(task, None, 1100, seed=5)
    assert np.array_equal(serial, episode_steps(task, None, 1100, seed=5, executor=processes))


def _short_run(tmp_path, name, executor=None, **exec_settings):
    config = TrainConfig.from_flat(dict(
        shape="line2", world="5x5", seed=3, iterations=2, chains=3, eval_episodes=600,
        final_eval_episodes=600, eval_max_steps=100_000, **exec_settings))
    folder = tmp_path / name
    train(config, folder, executor=executor)
    return (*run_numbers(folder), rundir.read_summary(folder))


@pytest.mark.ray
def test_serial_processes_and_ray_train_the_same_run(tmp_path, processes, local_ray):
    theta, history, _ = _short_run(tmp_path, "serial")
    assert len(history) == 2
    for name, executor, settings in [
            ("processes", processes, {"backend": "processes", "workers": 2}),
            ("processes-own-pool", None, {"backend": "processes", "workers": 2}),
            ("ray", None, {"backend": "ray", "workers": 2})]:
        other_theta, other_history, _ = _short_run(tmp_path, name, executor, **settings)
        assert np.array_equal(theta, other_theta), name
        assert other_history == history, name
    assert local_ray.is_initialized()  # a Ray instance the run did not start stays up


def test_execution_settings_are_recorded_but_not_compared(tmp_path):
    a = TrainConfig(backend="processes", workers=2)
    assert a == TrainConfig() and a.to_json()["backend"] == "processes"
    config = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "iterations": 1,
                                    "eval_episodes": 50, "final_eval_episodes": 50})
    train(config, tmp_path / "run")
    run = Run.resume(tmp_path / "run", {"iterations": 2, "backend": "processes", "workers": 2})
    assert run.config.backend == "processes" and run.executor.workers == 2
    run.close()


@pytest.mark.ray
def test_a_world_set_run_is_the_same_on_every_backend(tmp_path, processes, local_ray):
    """Training over a random world set, with give-ups: serial, processes and Ray agree."""
    def run(name, executor=None, **settings):
        config = TrainConfig.from_flat(dict(
            shape="square4", world="6x6", worlds="random:size=5-7,count=25,seed=3",
            reset_after=400, seed=2, iterations=3, chains=3, t_min=20_000, t_max=200_000,
            eval_episodes=50, final_eval_episodes=50, **settings))
        train(config, tmp_path / name, executor=executor)
        return run_numbers(tmp_path / name)

    theta, history = run("serial")
    for name, executor, settings in [
            ("processes", processes, {"backend": "processes", "workers": 2}),
            ("ray", None, {"backend": "ray", "workers": 2})]:
        other_theta, other_history = run(name, executor, **settings)
        assert np.array_equal(theta, other_theta), name
        assert other_history == history, name


def test_the_default_cuts_long_estimates_into_enough_chains_for_8_workers():
    """32 chains of at least ``chain_min`` steps: each worker count up to 8 gets fewer
    chains per worker than the count below it; short estimates stay whole."""
    g = TrainConfig().gpomdp
    plan = chain_plan((0,), 10_000_000, g.chains, g.chain_min)
    assert len(plan) == 32 and sum(n for _, n in plan) == 10_000_000
    per_worker = [max(len(piece) for piece in split(plan, w)) for w in range(1, 9)]
    assert all(a > b for a, b in itertools.pairwise(per_worker))
    assert len(chain_plan((0,), g.chain_min * 3 + 7, g.chains, g.chain_min)) == 3
    assert len(chain_plan((0,), g.chain_min - 1, g.chains, g.chain_min)) == 1
    assert len(chain_plan((0,), 5, 3)) == 3     # chain_min 1: exactly the chains asked for


def test_the_default_configuration_trains_the_same_run_on_processes(tmp_path, processes):
    """No --chains: the default's chains run on the workers, with the serial numbers."""
    def run(name, executor=None):
        config = TrainConfig.from_flat({
            "shape": "square4", "world": "5x5", "seed": 1, "iterations": 2,
            "t_min": 400_000, "eval_episodes": 50, "final_eval_episodes": 50})
        train(config, tmp_path / name, executor=executor)
        return run_numbers(tmp_path / name)

    theta, history = run("serial")
    other_theta, other_history = run("processes", processes)
    assert np.array_equal(theta, other_theta) and other_history == history
