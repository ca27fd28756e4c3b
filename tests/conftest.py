"""Shared test helpers: random worlds and shapes for property tests, the shared/ folder."""

from __future__ import annotations

import fcntl
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, settings
from hypothesis import strategies as st

from shapeform import parallel
from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.policy import load_policy
from shapeform.task import Task, make_task, make_world_set_task
from shapeform.world import Shape, World, _normalise, validate_world

SHARED = Path(__file__).resolve().parents[2] / "shared"

# --- hypothesis: one profile for CI, one for development --------------------------------
# the generators of random worlds filter out the invalid ones (assume): how many they drop
# is a cost of generation, not a failure, so neither profile fails a test on it
GENERATION = [HealthCheck.too_slow, HealthCheck.filter_too_much]
settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          print_blob=True, suppress_health_check=GENERATION)
settings.register_profile("dev", deadline=None, suppress_health_check=GENERATION)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "dev")
settings.load_profile(PROFILE)
"""``make test`` (CI) runs ``HYPOTHESIS_PROFILE=ci``: the same examples every run, no
example database; ``dev`` (the default, ``make check``) draws new examples each run and
remembers failures in ``.hypothesis/``. A test's own ``@settings`` applies on top of
either; its example count is ``examples(n)``."""


def examples(n: int) -> int:
    """A property test's example count: ``n`` in CI, a third of it (at least 10) in
    development, where new examples every run make up for fewer each time."""
    return n if PROFILE == "ci" else max(10, n // 3)

# --- tiers -------------------------------------------------------------------------------
TIERS = ("unit", "integration", "slow", "ray")
"""Every test has one (``pytest_collection_modifyitems`` refuses a test without):
``unit`` (one module, in-process, fast: ``make check``), ``integration`` (several modules,
the command line, subprocesses, training runs), ``slow`` (long; ``make test-slow``), ``ray``
(starts a local Ray instance). ``make test`` (CI) runs all but ``slow``."""

INTEGRATION_MODULES = {
    "test_benchmarks", "test_cli", "test_curriculum", "test_dpomdp_cli", "test_figures",
    "test_kernels_interpreted", "test_parallel", "test_ray_cluster", "test_reproduce",
    "test_studies", "test_sweep", "test_table1", "test_tools", "test_train",
    "test_bad_input", "test_deeprl", "test_warmup",
}
UNIT_MODULES = {
    "test_architecture", "test_ascent", "test_corner", "test_dpomdp_file", "test_dpomdp_model",
    "test_continuous", "test_env", "test_evaluate_policy", "test_gmaa", "test_roles", "test_episode", "test_evaluate", "test_exact", "test_gpomdp", "test_gsearch", "test_hold", "test_hql",
    "test_near_goal", "test_perturbations", "test_planners", "test_policy", "test_simulator",
    "test_vector",
    "test_world", "test_worldset", "test_taskset",
}
INTEGRATION_TESTS = {
    # in a unit module, but a training run, a solver run to convergence or a big chain
    "test_planners.py::test_diceps_defaults_reach_the_dectiger_optimum",
    "test_exact.py::test_optimised_policy_is_better_and_matches_simulation",
    "test_exact.py::test_optimised_shared_table_serves_every_agent",
    "test_exact.py::test_gmres_agrees_with_lu",
    "test_hql.py::test_learner_protocol_and_convergence",
    "test_worldset.py::test_held_out_random_worlds_are_not_in_the_training_set",
    "test_vector.py::test_the_training_example_runs",  # a subprocess
    "test_taskset.py::test_a_task_set_run_reruns_from_its_config_and_resumes",
    "test_taskset.py::test_a_task_set_run_is_the_same_on_worker_processes",
}


def tier_of(item: pytest.Item) -> str | None:
    """The tier a test gets from its module (or its own entry above); None: unknown."""
    module = item.path.stem
    if f"{item.path.name}::{item.originalname}" in INTEGRATION_TESTS:
        return "integration"
    if "cli" in item.originalname or "command" in item.originalname:
        return "integration"  # runs shapeform's command line
    if module in INTEGRATION_MODULES:
        return "integration"
    if module in UNIT_MODULES:
        return "unit"
    return None


LONGEST_MODULES = {"test_reproduce.py"}
"""Modules collected first (the smoke reproduction: about half of one worker's time)."""


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Give every test its tier (before ``-m`` selects), and refuse a test without one."""
    missing = []
    for item in items:
        own = {m.name for m in item.iter_markers()} & set(TIERS)
        tier = tier_of(item)
        if tier is not None and not own & {"slow", "ray"}:
            item.add_marker(tier)
        elif not own:
            missing.append(item.nodeid)
    # the longest module first: under pytest-xdist (make test) it then runs beside the
    # others instead of after them (a stable sort: the rest keep their order)
    items.sort(key=lambda item: item.path.name not in LONGEST_MODULES)
    if missing:
        raise pytest.UsageError(
            f"{len(missing)} test(s) without a tier ({', '.join(TIERS)}), e.g. {missing[0]}:"
            " add the module to tests/conftest.py's UNIT_MODULES or INTEGRATION_MODULES")

TIMING_COLUMNS = {"wall_seconds", "cpu_seconds"}
"""history.csv columns that measure time (they differ between any two runs)."""


class StoppedClock:
    """A training clock that stands at ``now`` (evaluations run outside it)."""

    def __init__(self, now: float) -> None:
        self.now = now

    def elapsed(self) -> float:
        return self.now

    def exclude(self, call):
        return call()


def run_numbers(folder: Path) -> tuple[np.ndarray, list[dict]]:
    """A finished run's policy tables and history rows without the timing columns: what
    two runs of one configuration must share, whatever backend ran them."""
    history = [{k: v for k, v in row.items() if k not in TIMING_COLUMNS}
               for row in rundir.read_history(folder)]
    return load_policy(folder / rundir.POLICY).theta, history


def train_quietly(out: Path, *flags: str) -> Path:
    """``shapeform train *flags --quiet --out out`` in this process (it must succeed)."""
    assert main(["train", *flags, "--quiet", "--out", str(out)]) == 0
    return out


@st.composite
def tasks(draw, max_side: int = 7, max_agents: int = 6) -> Task:
    """A random valid task: a connected world with obstacles and a shape that fits."""
    height = draw(st.integers(1, max_side))
    width = draw(st.integers(2 if height == 1 else 1, max_side))
    density = draw(st.sampled_from([0.0, 0.1, 0.25]))
    bits = draw(st.lists(st.floats(0, 1), min_size=height * width, max_size=height * width))
    blocked = np.array(bits).reshape(height, width) < density
    try:
        world = validate_world(World(blocked=blocked, name="random"))
    except ShapeformError:
        assume(False)
    n = draw(st.integers(1, min(max_agents, world.n_free)))
    cells = draw(st.lists(st.tuples(st.integers(0, 2), st.integers(0, 3)), min_size=n,
                          max_size=n, unique=True))
    shape = Shape(cells=_normalise(cells), name="random")
    symmetric = draw(st.booleans())
    try:
        return make_task(world, shape, symmetric)
    except ShapeformError:
        assume(False)
        raise


@st.composite
def world_sets(draw, max_side: int = 6, max_worlds: int = 4) -> Task:
    """A random world set (2 to ``max_worlds`` worlds) and a shape that fits each."""
    first = draw(tasks(max_side=max_side, max_agents=4))
    worlds = [first.world]
    for _ in range(draw(st.integers(1, max_worlds - 1))):
        height = draw(st.integers(1, max_side))
        width = draw(st.integers(2 if height == 1 else 1, max_side))
        bits = draw(st.lists(st.floats(0, 1), min_size=height * width,
                             max_size=height * width))
        blocked = np.array(bits).reshape(height, width) < draw(st.sampled_from([0.0, 0.2]))
        try:
            worlds.append(validate_world(World(blocked=blocked, name="random")))
        except ShapeformError:
            assume(False)
    try:
        return make_world_set_task(worlds, first.shape, first.symmetric)
    except ShapeformError:
        assume(False)
        raise


def random_cum(rng: np.random.Generator, tables: int) -> np.ndarray:
    """A random softmax policy's cumulative table (``tables`` x 6561 x 5)."""
    from shapeform.policy import cumulative, softmax

    return cumulative(softmax(rng.normal(0, 2, size=(tables, 3**8, 5))))


def pytest_terminal_summary(terminalreporter) -> None:
    """The bad-input suite's case count (``make fuzz`` records it)."""
    module = sys.modules.get("test_bad_input")
    if module is not None and module.CASES["count"]:
        terminalreporter.write_line(f"bad-input cases run: {module.CASES['count']:,}")


# --- expensive values shared by the whole session ------------------------------------------

@pytest.fixture(scope="module")
def every_estimate_on_the_workers():
    """For modules of short runs: let every estimate and evaluation use the workers (the
    default keeps work under ``PARALLEL_MIN_STEPS`` in the caller's process)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(parallel, "PARALLEL_MIN_STEPS", 0)
        yield


@pytest.fixture(scope="session")
def line2_limits(tmp_path_factory) -> Path:
    """A ``limits/`` folder holding line2 in 5x5's exact limit (one shared table;
    ``limits.RESTARTS`` restarts of ``exact.optimize``, the costliest step of Table I's
    report), computed once for the session and copied by every test that reports that row
    (``share_limits``).
    Under pytest-xdist the workers share it through a lock: the first computes it."""
    from shapeform.studies.limits import RESTARTS, limit

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent                    # the folder every worker's base sits in
    folder = root / "line2-limits"
    with open(root / "line2-limits.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / "done").is_file():
            found = limit("line2", "5x5", True, folder)
            assert found is not None and found.restarts == RESTARTS
            (folder / "done").write_text("")
        fcntl.flock(lock, fcntl.LOCK_UN)
    return folder


def share_limits(source: Path, out: Path) -> None:
    """Copy the session's limits (``line2_limits``) into the ``limits/`` of ``out`` (a
    ``study table1 --out`` or ``reproduce --out`` folder), where the row finds it."""
    shutil.copytree(source, out / "limits", ignore=shutil.ignore_patterns("done"),
                    dirs_exist_ok=True)
