"""The frame every study stands on: plan -> jobs -> results -> render.

A study is a value (its settings) with four parts (``Study``):

- ``plan()``: the jobs, each a small frozen value that says everything one piece of the
  study needs (a group to train or reuse, then evaluate);
- ``run_job``: a module-level function of one job (so any executor can ship it to a
  worker), seeded by the job alone, so the backend never changes a number;
- ``lines(job, outcome)``: what to log when a job ends;
- ``collect(jobs, outcomes, execution)``: the study's results (a ``Results``: the summary
  ``summary.json`` holds, and the data its tables and figures are drawn from);
- ``render(results)``: what it writes, as a ``reporting.Rendered``.

``run(study, out)`` does the rest, once for every study: refuse an ``out`` that is a
file, map ``run_job`` over the jobs on the executor (serial by default) with the log,
collect, and write the rendering into ``out`` (``reporting.write_rendered``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar

from shapeform.errors import ShapeformError
from shapeform.parallel import Executor, SerialExecutor
from shapeform.studies.reporting import Rendered, write_rendered

Job = TypeVar("Job")
Outcome = TypeVar("Outcome")
Data = TypeVar("Data")


@dataclass(frozen=True)
class Execution:
    """How a study's jobs ran: wall seconds from the plan to the last outcome, the
    executor's backend and how many jobs it ran at once."""

    seconds: float
    backend: str
    workers: int

    def fields(self) -> dict[str, Any]:
        """As a study's summary records it."""
        return {"wall_seconds": self.seconds, "backend": self.backend,
                "workers": self.workers}


@dataclass
class Results(Generic[Data]):
    """A study's results: ``summary`` (plain values, what ``summary.json`` holds and what
    the report and the claims read) and ``data`` (what its CSV files and figures are
    drawn from, e.g. every episode of every group)."""

    summary: dict[str, Any]
    data: Data


@dataclass(frozen=True)
class GroupStudy:
    """The settings every comparison study of trained groups has: where its new run
    folders go, how many groups (per method), and each group's evaluation: ``episodes``
    random starts of ``seed`` (the same starts for every group), capped at ``max_steps``
    steps (a longer episode is censored)."""

    runs_dir: Path
    groups: int
    episodes: int
    seed: int
    max_steps: int


class Study(Protocol[Job, Outcome, Data]):
    """What ``run`` needs of a study (see the module docstring)."""

    @property
    def run_job(self) -> Callable[[Job], Outcome]: ...

    def plan(self) -> Sequence[Job]: ...

    def lines(self, job: Job, outcome: Outcome) -> list[str]: ...

    def collect(self, jobs: Sequence[Job], outcomes: Sequence[Outcome],
                execution: Execution) -> Results[Data]: ...

    def render(self, results: Results[Data]) -> Rendered: ...


def check_out(out: Path) -> None:
    """Refuse, in one line, a study folder that is a file."""
    if out.exists() and not out.is_dir():
        raise ShapeformError(f"{out}: exists and is not a folder")


def run(study: Study[Job, Outcome, Data], out: Path, executor: Executor | None = None,
        log: Callable[[str], None] = print) -> Results[Data]:
    """Plan ``study``, run its jobs on ``executor`` (default: one after another here),
    collect its results and write them into the folder ``out``; returns the results."""
    check_out(out)
    began = time.perf_counter()
    jobs = list(study.plan())

    def report(i: int, outcome: Outcome) -> None:
        for line in study.lines(jobs[i], outcome):
            log(line)

    executor = executor or SerialExecutor()
    with executor:
        outcomes = executor.map(study.run_job, jobs, on_result=report)
    execution = Execution(time.perf_counter() - began, executor.backend, executor.workers)
    results = study.collect(jobs, outcomes, execution)
    write_rendered(out, study.render(results))
    return results
