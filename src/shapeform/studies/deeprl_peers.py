"""The deep-RL peers in the reproduction's report: parameter-shared PPO beside our learner.

The figures come from the deep-RL benchmark's *committed* run folders
(``benchmarks/deeprl.py``, run in the deep-RL venv; ``docs/deeprl/runs/<task>-<method>-
seed<seed>``, ``COMMITTED``), never from a run the reproduction makes: PPO needs torch,
which shapeform does not depend on. ``collect`` reads the folders (one ``Peer`` a run);
``section`` is the report's section, one row per task and learner: Table I's groups of
the reproduction itself where the task is a Table I row, and every committed run grouped
by task, learner, budget and evaluation. A task with no committed PPO run is shown as not
measured; nothing is filled in.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig
from shapeform.learn.curriculum import CURRICULUM
from shapeform.studies.reporting import markdown_table

COMMITTED = Path(__file__).resolve().parents[3] / "docs" / "deeprl" / "runs"
"""The benchmark's committed run folders in a source checkout (an installed package has
none: the section then says so)."""
TASKS = {"line2": "5x5", "square4": "7x7", "ring8": "5x5", "square16": "6x6"}
"""The benchmark's tasks and their worlds (``benchmarks.deeprl.TASKS``; square16 is its
16-agent square in the curriculum's 6x6 world)."""
PPO = ("ppo-puffer", "ppo-sb3")
LABELS = {"ppo-puffer": "PPO (PufferLib)", "ppo-sb3": "PPO (SB3)",
          "gpomdp": "gradient ascent (the benchmark's run)", "hql": "HQL (the benchmark's run)",
          "curriculum": "gradient ascent (the benchmark's curriculum run)"}
FOLDER = re.compile(r"^(?P<task>[a-z0-9]+)-(?P<method>ppo-puffer|ppo-sb3|gpomdp|hql)"
                    r"-seed(?P<seed>\d+)$")


@dataclass(frozen=True)
class Peer:
    """One committed run: its task, learner and seed, its training budget (seconds on
    ``clock``: wall or cpu), and its returned policy's final evaluation (mean steps to goal
    over ``episodes`` random starts, cap ``max_steps``, ``censored`` of them cut there)."""

    task: str
    method: str
    seed: int
    budget: float
    clock: str
    mean: float
    sem: float
    censored: int
    episodes: int
    max_steps: int
    folder: str


def saved_stages(folder: Path) -> list[dict[str, Any]] | None:
    """The stages recorded in the ``curriculum.json`` of the curriculum run in ``folder``
    (the benchmark's square16 gradient ascent), None if ``folder`` holds no curriculum;
    refused in one line unless it lists at least one stage with its folder."""
    path = folder / CURRICULUM
    if not path.is_file():
        return None
    try:
        stages = json.loads(path.read_text(encoding="utf-8"))["stages"]
        str(stages[-1]["folder"])
        return stages
    except (ValueError, KeyError, TypeError, IndexError) as exc:
        raise ShapeformError(f"{path}: not a curriculum record ({type(exc).__name__}: "
                             f"{exc})") from None


def last_stage(folder: Path) -> Path | None:
    """The last stage's folder of the curriculum run in ``folder``, None if ``folder``
    holds no curriculum."""
    stages = saved_stages(folder)
    return None if stages is None else folder / str(stages[-1]["folder"])


def is_finished(folder: Path) -> bool:
    """Whether ``folder`` holds a finished run: its ``summary.json``, or for a curriculum
    its last stage's."""
    stage = last_stage(folder)
    return ((stage if stage is not None else folder) / rundir.SUMMARY).is_file()


def read_peer(folder: Path) -> Peer:
    """The run in ``folder`` (named ``<task>-<method>-seed<seed>``): a PPO run's
    ``summary.json``, a table learner's ``summary.json`` and ``config.json``, or a
    curriculum's (``curriculum.json``): its last stage's final evaluation, its budget the
    sum of its stages' ``time_limit``, its method ``curriculum``."""
    found = FOLDER.match(folder.name)
    if not found:
        raise ShapeformError(f"{folder}: not a deep-RL benchmark run (<task>-<method>-seed<N>)")
    task, method, seed = found["task"], found["method"], int(found["seed"])
    stages = saved_stages(folder)
    if stages is not None:
        return read_curriculum(folder, stages, task, method, seed)
    summary = rundir.read_summary(folder)
    try:
        if method in PPO:
            budget, clock = float(summary["seconds"]), str(summary.get("clock", "wall"))
            if (summary["task"], summary["method"], summary["seed"]) != (task, method, seed):
                raise ShapeformError(f"{folder}: its summary is of {summary['task']} "
                                     f"{summary['method']} seed {summary['seed']}")
        else:
            config = rundir.read_config(folder)
            budget, clock = config.time_limit, config.time_clock
            if (config.method, config.seed) != (method, seed):
                raise ShapeformError(f"{folder}: its config.json is of {config.method} seed "
                                     f"{config.seed}")
        return Peer(task, method, seed, budget, clock, float(summary["steps_to_goal_mean"]),
                    float(summary["steps_to_goal_sem"]), int(summary["censored"]),
                    int(summary["final_eval_episodes"]), int(summary["eval_max_steps"]),
                    f"{folder.parent.name}/{folder.name}")
    except (KeyError, TypeError, ValueError) as exc:
        raise ShapeformError(f"{folder}: not a finished benchmark run ({type(exc).__name__}: "
                             f"{exc})") from None


def read_curriculum(folder: Path, stages: list[dict[str, Any]], task: str, method: str,
                    seed: int) -> Peer:
    """``read_peer`` of a curriculum run (``stages``: its ``saved_stages``)."""
    summary = rundir.read_summary(folder / str(stages[-1]["folder"]))
    try:
        configs = [TrainConfig.from_json(s["config"]) for s in stages]
        clocks = {c.time_clock for c in configs}
        if len(clocks) != 1 or {(c.method, c.seed) for c in configs} != {(method, seed)}:
            raise ShapeformError(f"{folder}: its stages are not all of {method} seed {seed} "
                                 "on one clock")
        return Peer(task, "curriculum", seed, sum(c.time_limit for c in configs),
                    clocks.pop(), float(summary["steps_to_goal_mean"]),
                    float(summary["steps_to_goal_sem"]), int(summary["censored"]),
                    int(summary["final_eval_episodes"]), int(summary["eval_max_steps"]),
                    f"{folder.parent.name}/{folder.name}")
    except (KeyError, TypeError, ValueError) as exc:
        raise ShapeformError(f"{folder}: not a finished curriculum run ({type(exc).__name__}: "
                             f"{exc})") from None


def collect(root: Path = COMMITTED) -> list[dict[str, Any]]:
    """Every finished run under ``root`` (a folder with ``summary.json``; others, such as
    an unfinished one, are passed over), as ``Peer`` fields, in folder order; none if
    ``root`` is not there."""
    if not root.is_dir():
        return []
    return [asdict(read_peer(f)) for f in sorted(root.iterdir())
            if f.is_dir() and is_finished(f)]


def _budget(seconds: float, clock: str) -> str:
    return f"{seconds:,g} {'CPU' if clock == 'cpu' else 'wall'} s"


def _seeds(means: list[tuple[int, float, int]]) -> tuple[str, str, str]:
    cells = "; ".join(f"{m:,.2f}" + (f" ({c} censored)" if c else "") for _, m, c in means)
    mean = sum(m for _, m, _ in means) / len(means)
    return ", ".join(str(s) for s, _, _ in means), cells, f"{mean:,.2f}"


def peer_rows(peers: list[dict[str, Any]], table1: list[dict[str, Any]]) -> list[tuple]:
    """The section's rows: per task, this reproduction's Table I groups (our defaults,
    beta 0.9) if the task is a Table I row, then each committed learner, grouped by
    budget and evaluation, and ``not measured`` for a PPO library with no run there."""
    rows: list[tuple] = []
    for task, world in TASKS.items():
        ours = [r for r in table1 if r["shape"] == task and r["world"] == world
                and r["beta"] == "0.9" and r.get("preset", "defaults") == "defaults"]
        if ours:
            seeds, cells, mean = _seeds([(int(r["seed"]), float(r["after_mean"]),
                                          int(r["censored"])) for r in ours])
            rows.append((task, world, "gradient ascent (this report's Table I)",
                         _budget(float(ours[0]["time_limit"]), "wall"), seeds, cells, mean,
                         f"{int(ours[0]['episodes']):,}, cap {int(ours[0]['max_steps']):,}"))
        mine = [p for p in peers if p["task"] == task]
        for method in (*PPO, "gpomdp", "curriculum", "hql"):
            runs = [p for p in mine if p["method"] == method]
            groups: dict[tuple, list[dict[str, Any]]] = {}
            for p in runs:
                groups.setdefault((p["budget"], p["clock"], p["episodes"], p["max_steps"]),
                                  []).append(p)
            for (budget, clock, episodes, cap), group in groups.items():
                group.sort(key=lambda p: p["seed"])
                seeds, cells, mean = _seeds([(p["seed"], p["mean"], p["censored"])
                                             for p in group])
                rows.append((task, world, LABELS[method], _budget(budget, clock), seeds,
                             cells, mean, f"{episodes:,}, cap {cap:,}"))
            if not runs and method in PPO:
                rows.append((task, world, LABELS[method], "-", "-", "not measured", "-", "-"))
    return rows


def section(peers: list[dict[str, Any]], table1: list[dict[str, Any]],
            root: Path = COMMITTED) -> list[str]:
    """The report's section (markdown lines)."""
    head = ("task", "world", "learner", "training budget", "seeds",
            "steps to goal per seed", "mean over seeds", "final evaluation (starts, cap)")
    where = (f"{len(peers)} committed runs (`docs/deeprl/runs/`)" if peers else
             f"no committed runs found here ({root} is not in this installation: a source "
             "checkout has them)")
    text = ("Not rerun by the reproduction: parameter-shared PPO from the deep-RL "
            "benchmark's committed run folders (`benchmarks/deeprl.py`, run in the deep-RL "
            "venv, `make deeprl-venv`; `docs/benchmarks.md`, \"Deep-RL peers\"), beside our "
            f"gradient ascent: {where}. Each PPO network is measured as the softmax table "
            "it is (its logits on the 6,561 views), with shapeform's evaluator, on its run's "
            "final-evaluation starts, as every returned group is on its own; the starts "
            "differ between rows. A CPU-second budget is the process's CPU time in "
            "training (`--clock cpu`), so that other work on a shared machine does not eat "
            "into it; Table I's times are wall seconds. A task or library with no "
            "committed run is not measured.")
    return ["## Deep-RL peers: parameter-shared PPO beside our learner", "", text, "",
            markdown_table(head, peer_rows(peers, table1)), ""]
