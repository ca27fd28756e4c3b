"""A curriculum: training runs in sequence, each stage starting from the policy the stage
before it returned (``shapeform train --curriculum FILE.toml --out DIR``).

The file holds the settings every stage shares and the stages, in order; any
``TrainConfig`` field (``shapeform train --help``) may appear in either::

    # curriculum.toml
    [config]                     # every stage's, unless the stage sets it
    shape = "benchmarks/shapes/square16.txt"
    seed = 0

    [[stage]]                    # 1: dense, so goals are frequent from random starts
    name = "4x5"
    world = "4x5"
    time_limit = 60

    [[stage]]                    # 2: a bigger world, with an intermediate goal
    name = "6x6-slack2"
    world = "6x6"
    goal_slack = 2               # also rewarded: all but 2 agents on a placement
    time_limit = 120

    [[stage]]                    # 3: the exact shape
    name = "6x6"
    world = "6x6"
    time_limit = 300
    target_steps = 50            # a rule for moving on: the evaluated mean reaches 50

A stage ends, and the next begins, at the first of its budget fields that is reached:
``iterations``, ``time_limit`` (seconds of training) or ``target_steps`` (the evaluated
mean steps to the goal from uniformly random starts, the paper's measure). Stage ``k > 1``
starts from stage ``k-1``'s returned policy (its ``policy.npz``: ``init_policy``, so the
tables carry over between group sizes and worlds with a shared table); the first stage
starts from ``init_policy`` if the file sets it, else from all ones.

Each stage trains into ``DIR/<k>-<name>`` as ``shapeform train`` would, and ``DIR`` also
gets ``curriculum.json`` (the whole curriculum: every stage's full configuration),
``stages.csv`` (one row per finished stage, with the cumulative training time) and the
last stage's ``policy.npz``, all written atomically. Run again, an interrupted curriculum
skips its finished stages and resumes the unfinished one from its checkpoint; a folder
holding another curriculum is refused.
"""

from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shapeform.atomic import write_atomic
from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.learn.config import EXECUTION_FIELDS, TrainConfig
from shapeform.learn.run import ensure_trained, task_of
from shapeform.learn.settings_file import check_fields, read_toml
from shapeform.parallel import Executor

CURRICULUM = "curriculum.json"
MAX_STAGES = 1000
STAGES = "stages.csv"
STAGE_COLUMNS = ("steps_to_goal_mean", "steps_to_goal_sem", "censored", "iterations",
                 "simulated_steps", "wall_seconds", "final_eval_seconds")


@dataclass(frozen=True)
class Curriculum:
    """The shared settings and the stages (name, own settings), in order."""

    fixed: dict[str, Any]
    stages: tuple[tuple[str, dict[str, Any]], ...]
    source: str = "curriculum"

    def folders(self) -> list[str]:
        """Each stage's folder name: ``01-4x5``, ``02-6x6-slack2``, ..."""
        return [f"{k:02d}-{name}" for k, (name, _) in enumerate(self.stages, 1)]

    def configs(self, out: str | Path) -> list[TrainConfig]:
        """Every stage's full configuration, in order, for the curriculum in ``out``."""
        out = Path(out)
        configs: list[TrainConfig] = []
        for k, (name, own) in enumerate(self.stages):
            data = {**self.fixed, **own}
            if k > 0:
                if "init_policy" in own:
                    raise ShapeformError(f"{self.source}: stage {name!r}: only the first "
                                         "stage may set init_policy (a later one starts "
                                         "from the stage before)")
                data["init_policy"] = str(out / self.folders()[k - 1] / rundir.POLICY)
            for needed in ("shape", "world"):
                if needed not in data:
                    raise ShapeformError(f"{self.source}: stage {name!r} has no {needed}")
            if data.get("method", "gpomdp") != "gpomdp":
                raise ShapeformError(f"{self.source}: stage {name!r}: a curriculum trains "
                                     "with gpomdp (HQL cannot start from a policy)")
            configs.append(TrainConfig.from_flat(data, source=f"{self.source}, stage {name!r}"))
        return configs


def load_curriculum(path: str | Path) -> Curriculum:
    """The curriculum described by a TOML file (one clear error if it is not one)."""
    path = Path(path)
    data = read_toml(path, "curriculum", ("config", "stage"), "[config], [[stage]]",
                     arrays=("stage",))
    stages = data.get("stage", [])
    if not stages:
        raise ShapeformError(f"{path}: no stages (add [[stage]] tables)")
    if len(stages) > MAX_STAGES:
        raise ShapeformError(f"{path}: {len(stages):,} stages, more than the {MAX_STAGES:,} "
                             "allowed")
    fixed = dict(data.get("config", {}))
    check_fields(path, "[config]", fixed)
    parsed, names = [], set()
    for k, stage in enumerate(stages, 1):
        own = dict(stage)
        name = str(own.pop("name", f"stage{k}"))
        if not re.fullmatch(r"[A-Za-z0-9._+-]+", name) or name in names:
            raise ShapeformError(f"{path}: stage {k}: name {name!r} must be unique and use "
                                 "only letters, digits and . _ + -")
        names.add(name)
        check_fields(path, f"stage {name!r}", own)
        parsed.append((name, own))
    curriculum = Curriculum(fixed, tuple(parsed), str(path))
    curriculum.configs("curriculum")  # every stage must be a valid configuration
    return curriculum


def _settings(config: TrainConfig, k: int) -> dict[str, Any]:
    """Stage ``k``'s configuration as two curricula are compared: without execution
    settings, and after the first stage without ``init_policy`` (the stage before's
    policy: a path that depends on how the folder was named, not a setting)."""
    return {key: v for key, v in config.flat().items()
            if key not in EXECUTION_FIELDS and not (k and key == "init_policy")}


def stage_sources(config: TrainConfig) -> dict[str, str]:
    """A stage's shape and world as ASCII art (``curriculum.json``'s ``sources``: a stage
    started later, from another working directory, needs no file)."""
    task = task_of(config)
    return {"shape_ascii": task.shape.to_ascii(), "world_ascii": task.world.to_ascii()}


def check_folder(curriculum: Curriculum, out: Path,
                 configs: list[TrainConfig]) -> list[dict[str, str]]:
    """Refuse a folder that holds another curriculum (or is a file); write this one's
    ``curriculum.json`` (the stages with their full ``configs`` and their shapes' and
    worlds' ASCII art) if it has none. Returns each stage's recorded art (none for a
    ``curriculum.json`` from before it was recorded)."""
    if out.exists() and not out.is_dir():
        raise ShapeformError(f"{out}: exists and is not a folder")
    folders = curriculum.folders()
    path = out / CURRICULUM
    if path.is_file():
        try:
            saved = json.loads(path.read_text(encoding="utf-8"))["stages"]
            same = ([(s["folder"], _settings(TrainConfig.from_json(s["config"]), k))
                     for k, s in enumerate(saved)]
                    == [(f, _settings(c, k)) for k, (f, c) in enumerate(zip(folders, configs))])
            sources = [dict(s.get("sources", {})) for s in saved]
        except (ValueError, KeyError, TypeError, ShapeformError):
            same = False
        if not same:
            raise ShapeformError(f"{out}: holds another curriculum ({CURRICULUM} differs); "
                                 "use a new --out")
        return sources
    if out.is_dir() and any(p.name != rundir.LOCK for p in out.iterdir()):
        raise ShapeformError(f"{out}: not empty and holds no curriculum; use a new --out")
    out.mkdir(parents=True, exist_ok=True)
    sources = [stage_sources(config) for config in configs]
    form = {"source": curriculum.source,
            "stages": [{"name": name, "folder": folder, "config": config.to_json(),
                        "sources": own}
                       for (name, _), folder, config, own in zip(curriculum.stages, folders,
                                                                 configs, sources)]}
    text = json.dumps(form, indent=2) + "\n"
    write_atomic(path, lambda h: h.write(text.encode("utf-8")))
    return sources


def write_stages(path: Path, folders: list[str], summaries: list[dict[str, Any]]) -> None:
    """``stages.csv``: one row per finished stage, with the cumulative training seconds."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["stage", "world", "near_goal", "goal_slack", *STAGE_COLUMNS,
                     "total_wall_seconds"])
    total = 0.0
    for folder, s in zip(folders, summaries):
        total += float(s["wall_seconds"])
        writer.writerow([folder, s["world"], s.get("near_goal", 0), s.get("goal_slack", 0),
                         *(s.get(k, "") for k in STAGE_COLUMNS), round(total, 3)])
    write_atomic(path, lambda h: h.write(buffer.getvalue().encode("utf-8")))


def run_curriculum(curriculum: Curriculum, out: str | Path, executor: Executor | None = None,
                   progress: bool = False, log=print,
                   execution: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Train every stage of ``curriculum`` into ``out`` in order (finished stages reused,
    an unfinished one resumed); returns the stages' summaries.

    ``execution`` (``backend``, ``workers``: how ``executor`` was made, the command line's
    ``--backend`` and ``--workers``) is recorded in the ``config.json`` of every stage
    trained or resumed here, as ``shapeform train`` records it; it is not part of the
    curriculum (never compared with ``curriculum.json``) and changes no number."""
    out = Path(out)
    unknown = sorted(set(execution or {}) - set(EXECUTION_FIELDS))
    if unknown:
        raise ShapeformError(f"not execution settings: {', '.join(unknown)}")
    configs = [c.replace(**execution) if execution else c for c in curriculum.configs(out)]
    with rundir.FolderLock(out, "curriculum"):
        return _run_curriculum(curriculum, out, configs, executor, progress, log)


def _run_curriculum(curriculum: Curriculum, out: Path, configs: list[TrainConfig],
                    executor: Executor | None, progress: bool, log) -> list[dict[str, Any]]:
    sources = check_folder(curriculum, out, configs)
    folders = curriculum.folders()
    summaries: list[dict[str, Any]] = []
    for folder, config, own in zip(folders, configs, sources):
        before = rundir.state(config, out / folder)
        summary = dict(ensure_trained(config, out / folder, progress, executor, own or None))
        summary.update(near_goal=config.near_goal, goal_slack=config.goal_slack)
        summaries.append(summary)
        write_stages(out / STAGES, folders, summaries)
        done = "reused" if before == "finished" else f"{summary['wall_seconds']:.0f} s"
        options = "".join(f", {name} {value}" for name, value in (
            ("near_goal", config.near_goal), ("goal_slack", config.goal_slack)) if value)
        log(f"[{len(summaries)}/{len(folders)}] {folder} ({config.world}{options}): "
            f"{summary['steps_to_goal_mean']:.4g} steps to goal after "
            f"{summary['iterations']} iterations ({done})")
    policy = (out / folders[-1] / rundir.POLICY).read_bytes()
    write_atomic(out / rundir.POLICY, lambda h: h.write(policy))
    return summaries
