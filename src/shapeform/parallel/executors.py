"""Executors: one small interface for running independent pieces of work.

``executor.map(fn, items)`` returns ``[fn(item) for item in items]``, in order, whoever
runs them. ``fn`` must be a module-level function and the items picklable: they travel to
other processes (or machines). Three backends:

- ``serial``: a plain loop in this process (the default; no set-up cost).
- ``processes``: a pool of local worker processes (``concurrent.futures`` with a
  ``forkserver`` context, ``spawn`` where there is none), one per core by default. The pool
  lives as long as the executor, so each worker imports the package, and loads or compiles
  the numba kernels (they are ``cache=True``), once. It starts on the first ``map``, or in
  the background on the first ``ready()``: a caller that can do its work here as well
  (an estimate, an evaluation) asks ``ready()`` and maps only once the workers are warm,
  so it never waits for them to start.
- ``ray``: Ray tasks, on the cluster named by ``RAY_ADDRESS`` or, without it, on a new
  local instance started here (``workers`` CPUs, default all) and stopped by ``close``. ``ray`` is imported only when this
  backend is chosen (the optional extra ``shapeform[ray]``). A Ray instance this executor
  did not start (``ray.init`` called by the caller) is used as it is and left running.

``share(value)`` wraps a value that many items carry (a compiled task): a process pool
started after the call hands it to each worker once, at start-up, and the items then
carry only its token.

The backend never changes a number: every piece of work carries its own random-stream key
(``shapeform.seeding``) and results come back in the order of ``items``, so how the work
is cut up is the caller's (and the configuration's) business, never the executor's.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import pickle
import socket
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from shapeform.errors import ShapeformError, warn
from shapeform.parallel.lifeline import bind_to_parent

if TYPE_CHECKING:
    from typing_extensions import Self

T = TypeVar("T")
R = TypeVar("R")

BACKENDS = ("serial", "processes", "ray")

OnResult = Callable[[int, Any], None]
"""``on_result(index, result)``: called in the caller's process as each item finishes
(in completion order), e.g. to save progress; ``map`` still returns results in order."""


_WORKER_VALUES: dict[str, Any] = {}
"""In a worker process: the shared values it was handed (token -> value)."""


class Shared:
    """A value that many items carry (``executor.share(value)``); ``.value`` is the value,
    here and in a worker.

    Pickled (on its way to a worker) as its token alone when its executor's pool was
    started with it (each worker then holds it since start-up), else with the value, which
    the receiving worker keeps. The token is the digest of the pickled value, so equal
    values share one."""

    def __init__(self, value: Any, owner: ProcessExecutor | None = None) -> None:
        self.value = value
        self.token = hashlib.sha256(pickle.dumps(value, protocol=5)).hexdigest()[:32]
        self.owner = owner

    def __reduce__(self) -> tuple:
        owner = self.owner
        if owner is not None and self.token in owner._installed:
            return (_worker_value, (self.token,))
        return (_carried_value, (self.token, self.value))


def _worker_value(token: str) -> Shared:
    """Unpickling in a worker: the value it was handed at start-up."""
    shared = Shared.__new__(Shared)
    shared.value, shared.token, shared.owner = _WORKER_VALUES[token], token, None
    return shared


def _carried_value(token: str, value: Any) -> Shared:
    """Unpickling: a value that travelled with its item (kept for the items after it)."""
    _WORKER_VALUES.setdefault(token, value)
    shared = Shared.__new__(Shared)
    shared.value, shared.token, shared.owner = value, token, None
    return shared


class Executor(Protocol):
    backend: str
    workers: int
    """how many items can run at once"""

    def map(self, fn: Callable[[T], R], items: Iterable[T],
            on_result: OnResult | None = None) -> list[R]: ...

    def ready(self, warm: tuple[Callable[[Any], Any], Any] | None = None) -> bool:
        """True when ``map`` runs on the workers without waiting for them to start. A
        process pool not yet started starts now, in the background (``warm``: ``(fn,
        item)``, run once per new worker, loads what its items need), and is ready once
        every worker has started and run it."""
        ...

    def share(self, value: Any) -> Shared: ...

    def close(self) -> None: ...

    def __enter__(self) -> Self: ...

    def __exit__(self, *exc: object) -> None: ...


class _Closing:
    """``with executor:`` closes it at the end; ``ready`` and ``share`` for an executor
    with nothing to start and no worker to hand a value to ahead of its items."""

    def close(self) -> None:
        pass

    def ready(self, warm: tuple[Callable[[Any], Any], Any] | None = None) -> bool:
        return True

    def share(self, value: Any) -> Shared:
        return Shared(value)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class SerialExecutor(_Closing):
    """Run every item here, one after the other."""

    backend = "serial"
    workers = 1

    def map(self, fn: Callable[[T], R], items: Iterable[T],
            on_result: OnResult | None = None) -> list[R]:
        out = []
        for i, item in enumerate(items):
            out.append(fn(item))
            if on_result is not None:
                on_result(i, out[-1])
        return out



def _warm_up(parent: int, values: dict[str, Any]) -> None:
    """Worker initializer: tie the worker to the pool's ``parent`` process
    (``lifeline.bind_to_parent``: it ignores Ctrl-C and exits when the parent dies), keep
    the shared ``values`` (token -> value), then import the kernels once (compiled or
    loaded from numba's cache on their first call in this worker, then reused for every
    item it runs)."""
    bind_to_parent(parent)
    _WORKER_VALUES.update(values)
    import shapeform.kernels  # noqa: F401


def _noop(_: object) -> None:
    """A warm-up item that loads nothing (``ready()`` without ``warm``)."""


def _context() -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


class ProcessExecutor(_Closing):
    """A pool of ``workers`` local processes (default, and at most, one per core), started
    on first use. A worker killed under it (``BrokenProcessPool``) costs a fresh pool, on
    which the items not yet finished run again (the same numbers: each item carries its
    seeds), up to ``RETRIES`` times; Ctrl-C, SIGTERM or any error stops the workers at once.

    Never ``fork``: the parent may hold threads (numba, tqdm) that a forked child would
    inherit in an unknown state.
    """

    backend = "processes"
    RETRIES = 2

    def __init__(self, workers: int = 0) -> None:
        cores = default_workers()
        if workers and workers > cores:
            warn(f"--workers {workers:,} is more than the {cores} cores this process may "
                 f"use; using {cores}")
        self.workers = min(int(workers), cores) if workers and workers > 0 else cores
        self._pool: ProcessPoolExecutor | None = None
        self._shared: dict[str, Any] = {}
        """every value shared so far (token -> value): handed to a pool's workers at start"""
        self._installed: frozenset[str] = frozenset()
        """the tokens the live pool's workers were handed at start-up"""
        self._warming: list[Future] = []
        """``ready()``'s warm-up items on the live pool (all done: the pool is warm)"""

    def share(self, value: Any) -> Shared:
        shared = Shared(value, self)
        self._shared.setdefault(shared.token, value)
        return shared

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            values = dict(self._shared)
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=_context(),
                                             initializer=_warm_up,
                                             initargs=(os.getpid(), values))
            self._installed = frozenset(values)
        return self._pool

    def ready(self, warm: tuple[Callable[[Any], Any], Any] | None = None) -> bool:
        if self._pool is None:
            pool = self._get_pool()
            fn, item = warm if warm is not None else (_noop, None)
            # one item per worker: each submit to a pool short of workers starts one
            self._warming = [pool.submit(fn, item) for _ in range(self.workers)]
            return False
        if any(not f.done() for f in self._warming):
            return False
        for f in self._warming:
            if f.exception() is not None:  # a worker that cannot warm up: say so now
                self._warming = []
                self._kill()
                raise ShapeformError(f"a worker process failed to start ({f.exception()})")
        return True

    def map(self, fn: Callable[[T], R], items: Iterable[T],
            on_result: OnResult | None = None) -> list[R]:
        items = list(items)
        out: list[Any] = [None] * len(items)
        todo = set(range(len(items)))
        for attempt in range(self.RETRIES + 1):
            try:
                self._run(fn, items, todo, out, on_result)
                return out
            except BrokenProcessPool:
                self._kill()  # a worker died (killed, out of memory): a fresh pool
                if attempt == self.RETRIES:
                    raise ShapeformError(
                        f"a worker process died {self.RETRIES + 1} times (killed, or out of "
                        "memory); stopped") from None
                warn("a worker process died; running its work again on fresh workers "
                     "(the same numbers)")
            except BaseException:
                self._kill()
                raise
        return out

    def _run(self, fn: Callable[[T], R], items: list[T], todo: set[int], out: list[Any],
             on_result: OnResult | None) -> None:
        """Run ``items[i]`` for each ``i`` in ``todo`` (removed from it as each finishes)."""
        if not todo:
            return
        pool = self._get_pool()
        futures = {pool.submit(fn, items[i]): i for i in sorted(todo)}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=futures.__getitem__):
                i = futures[future]
                out[i] = future.result()
                todo.remove(i)
                if on_result is not None:
                    on_result(i, out[i])

    def _kill(self) -> None:
        """Stop the pool's workers now (not after their current item) and drop it."""
        pool, self._pool = self._pool, None
        self._installed = frozenset()
        self._warming = []
        if pool is None:
            return
        queue = getattr(pool, "_call_queue", None)
        if queue is not None:  # its feeder may be blocked on a full pipe no one will read
            queue.cancel_join_thread()
        processes = list(getattr(pool, "_processes", {}).values())
        for process in processes:
            try:
                process.kill()
                process.join(5)
            except (OSError, AttributeError, ValueError):
                pass
        results = getattr(pool, "_result_queue", None)
        writer = getattr(results, "_writer", None)
        if writer is not None:  # a worker killed mid-result leaves the pool's reader
            writer.close()      # waiting for the rest: with no writer left it reads EOF
        pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """Stop the workers: at once if they are still warming up (they hold no work),
        else after their current item."""
        if self._pool is not None and any(not f.done() for f in self._warming):
            self._kill()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._warming = []



def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ShapeformError(
            "the ray backend needs Ray: pip install 'shapeform[ray]'") from None
    return ray


REACH_SECONDS = 5.0
"""How long ``check_reachable`` waits for a Ray address to accept a connection."""


def check_reachable(address: str) -> None:
    """Refuse, in one line, a Ray address (``HOST:PORT``, or ``ray://HOST:PORT``) that
    accepts no connection within ``REACH_SECONDS``: ``ray.init`` would retry for minutes
    and cannot be stopped by SIGTERM meanwhile. Other forms (``auto``) are Ray's to read."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), REACH_SECONDS).close()
    except (OSError, ValueError, OverflowError) as exc:
        raise ShapeformError(f"cannot reach Ray at {address} ({exc}); start the cluster "
                             "with 'ray start --head', or fix RAY_ADDRESS") from None


def _call(fn: Callable[[T], R], item: bytes) -> bytes:
    """A Ray task: the item and its result travel pickled (see ``RayExecutor``)."""
    return pickle.dumps(fn(pickle.loads(item)), protocol=5)


class RayExecutor(_Closing):
    """Ray tasks on the cluster of ``RAY_ADDRESS`` (``ray start --head`` prints it) or on a
    local instance with ``workers`` CPUs (default: all of them).

    One Ray task per item, one CPU each; Ray keeps its worker processes alive between
    tasks, so the kernels are compiled (or loaded) once per worker process.

    Items and results travel as pickled bytes rather than as Ray objects: Ray hands numpy
    arrays over as read-only views of its object store, and numba compiles a kernel anew
    for read-only arrays (every kernel twice, about 20 s of CPU per worker for a training
    run's kernels). Unpickled, they are ordinary writable arrays, as a process pool's are.
    """

    backend = "ray"

    def __init__(self, workers: int = 0, address: str | None = None) -> None:
        self._ray = _import_ray()
        self._started = False
        self._remote: Any = None
        ray = self._ray
        if not ray.is_initialized():
            address = address or os.environ.get("RAY_ADDRESS") or None
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address is None and workers and workers > 0:
                kwargs["num_cpus"] = min(int(workers), default_workers())
            if address is not None:
                check_reachable(address)
            try:
                # "local": a new instance, never a cluster this node happens to know of
                ray.init(address=address or "local", **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = address or "a local instance"
                raise ShapeformError(f"cannot start or join Ray at {where} ({exc})") from None
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        if workers and workers > cpus:
            warn(f"--workers {workers:,} is more than Ray's {cpus} CPUs; using {cpus}")
        self.workers = min(int(workers), cpus) if workers and workers > 0 else cpus

    def map(self, fn: Callable[[T], R], items: Iterable[T],
            on_result: OnResult | None = None) -> list[R]:
        ray = self._ray
        items = list(items)
        if not items:
            return []
        if self._remote is None:
            self._remote = ray.remote(num_cpus=1)(_call)
        fn_ref = ray.put(fn)
        refs = [self._remote.remote(fn_ref, pickle.dumps(item, protocol=5)) for item in items]
        index = {ref.hex(): i for i, ref in enumerate(refs)}
        out: list[Any] = [None] * len(items)
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    i = index[ref.hex()]
                    out[i] = pickle.loads(ray.get(ref))
                    if on_result is not None:
                        on_result(i, out[i])
        except BaseException:
            for ref in pending:
                ray.cancel(ref)
            raise
        return out

    def close(self) -> None:
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
        self._started = False



def make_executor(backend: str = "serial", workers: int = 0) -> Executor:
    """The executor for ``--backend`` and ``--workers`` (0: the backend's default)."""
    if workers < 0:
        raise ShapeformError(f"--workers must not be negative, got {workers}")
    if backend == "serial":
        return SerialExecutor()
    if backend == "processes":
        return ProcessExecutor(workers)
    if backend == "ray":
        return RayExecutor(workers)
    raise ShapeformError(f"unknown backend {backend!r} (use {'|'.join(BACKENDS)})")
