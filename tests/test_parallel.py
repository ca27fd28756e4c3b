"""Executors: every backend returns ``[fn(x) for x in items]`` in order, and a training run
gives the same policy table and history with any backend and any number of workers."""

from __future__ import annotations

import itertools
import operator
import time

import numpy as np
import pytest
from conftest import run_numbers

from shapeform import parallel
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

pytestmark = pytest.mark.usefixtures("every_estimate_on_the_workers")


@pytest.fixture(scope="module")
def local_ray():
    """A real local Ray instance for this module (started once: it takes ~10 s). Only the
    tests that use it need Ray installed."""
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def processes():
    """A pool of two workers, started and warm."""
    with ProcessExecutor(2) as executor:
        while not executor.ready():
            time.sleep(0.02)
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
        # arrays arrive, and come back, writable: numba compiles every kernel anew for
        # read-only arrays (Ray's own transport hands them over read-only)
        arrays = [np.zeros(3), np.ones((2, 2))]
        assert executor.map(operator.attrgetter("flags.writeable"), arrays) == [True, True]
        assert all(a.flags.writeable for a in executor.map(np.copy, arrays))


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


# --- parallel that pays: shared values, a pool started in the background, the gates ----

def shared_sum(item: tuple) -> float:
    """A worker's view of a shared value (module level: it travels by name)."""
    shared, k = item
    return float(np.sum(shared.value)) + k


def test_a_shared_value_reaches_every_worker_once_and_items_carry_its_token():
    import pickle

    value = np.arange(100_000.0)
    with ProcessExecutor(2) as pool:
        shared = pool.share(value)
        carried = len(pickle.dumps(shared))
        assert carried > value.nbytes          # no pool yet: it would travel with the item
        assert pool.map(shared_sum, [(shared, k) for k in range(4)]) == \
            [float(value.sum()) + k for k in range(4)]
        assert len(pickle.dumps(shared)) < 200  # the pool was started with it: a token
        late = pool.share(value + 1.0)        # shared after the start: travels, and works
        assert len(pickle.dumps(late)) > value.nbytes
        assert pool.map(shared_sum, [(late, 0)]) == [float(value.sum()) + len(value)]
    assert SerialExecutor().share(value).value is value


def test_ready_starts_the_pool_in_the_background_and_close_stops_it_warming():
    pool = ProcessExecutor(2)
    start = time.perf_counter()
    assert pool.ready() is False             # started, not waited for
    assert time.perf_counter() - start < 1.0
    pool.close()                              # still warming: killed at once
    assert pool._pool is None
    with ProcessExecutor(2) as pool:
        while not pool.ready():
            time.sleep(0.02)
        assert pool.map(abs, [-1, -2, 3]) == [1, 2, 3]
        assert pool.ready() is True


class CountingExecutor(SerialExecutor):
    """Serial, but with ``workers`` workers that may be warm or not; counts its maps."""

    def __init__(self, workers: int, warm: bool = True) -> None:
        self.workers, self.warm, self.maps, self.asked = workers, warm, [], 0

    def ready(self, warm=None) -> bool:
        self.asked += 1
        return self.warm

    def map(self, fn, items, on_result=None):
        items = list(items)
        self.maps.append(len(items))
        return super().map(fn, items, on_result)


def test_short_estimates_and_cold_workers_stay_here_with_the_same_numbers(monkeypatch):
    """Below PARALLEL_MIN_STEPS, or while the workers warm up, an estimate runs here; at or
    above it on warm workers it goes to them, cut into a piece per worker: the pieces'
    results (the first one's chains added up there) give the serial gradient bit for bit."""
    from shapeform.learn.gpomdp import GpomdpEstimator
    from shapeform.task import N_ACTIONS, N_OBS

    monkeypatch.setattr(parallel, "PARALLEL_MIN_STEPS", 30_000)
    task = make_task(load_world("5x5"), load_shape("square4"))
    theta = np.random.default_rng(4).normal(size=(task.n_agents, N_OBS, N_ACTIONS))
    serial = GpomdpEstimator(task, 0.9, 2, chains=7, chain_min=1000, reset_after=60)
    for workers in (2, 3):
        for warm, steps, mapped in ((True, 29_999, False), (False, 40_000, False),
                                    (True, 40_000, True)):
            executor = CountingExecutor(workers, warm)
            other = GpomdpEstimator(task, 0.9, 2, chains=7, chain_min=1000, reset_after=60,
                                    executor=executor)
            a = serial.estimate(theta, steps, (1, 2), direction=theta)
            b = other.estimate(theta, steps, (1, 2), direction=theta)
            assert executor.maps == ([workers] if mapped else [])
            assert np.array_equal(a.grad, b.grad) and a.goals == b.goals
            assert a.p == b.p and a.p_se == b.p_se
    assert GpomdpEstimator(task, 0.9, 2, chains=1, executor=CountingExecutor(2)).estimate(
        theta, 40_000, (0,)).steps == 40_000     # one chain: nothing to cut


def test_an_evaluation_goes_to_warm_workers_only_for_what_is_left_after_its_first_block(
        monkeypatch):
    task = make_task(load_world("5x5"), load_shape("line2"))
    serial = episode_steps(task, None, 1100, seed=5)
    monkeypatch.setattr(parallel, "PARALLEL_MIN_STEPS", 10**12)   # never worth it
    executor = CountingExecutor(2)
    assert np.array_equal(serial, episode_steps(task, None, 1100, seed=5, executor=executor))
    assert executor.maps == []
    monkeypatch.setattr(parallel, "PARALLEL_MIN_STEPS", 1)
    for warm, maps in ((False, []), (True, [4])):
        executor = CountingExecutor(2, warm)
        assert np.array_equal(serial, episode_steps(task, None, 1100, seed=5,
                                                    executor=executor))
        assert executor.maps == maps     # the 4 blocks after the first, in 4 pieces
