"""A finished run or curriculum, read back for what comes after it: a gradient-ascent run's
last iterate (``current_policy``), and a curriculum file that replays a finished
curriculum exactly, on any machine (``replay_curriculum``). The command line's
``shapeform current-policy`` and ``shapeform replay-curriculum``.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np

from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.learn.config import EXECUTION_FIELDS, TrainConfig
from shapeform.policy import Policy, load_policy

ALWAYS = ("shape", "world", "seed", "iterations")
"""Fields a replayed stage always names, even at their defaults."""


def current_policy(run: Path) -> tuple[Policy, int]:
    """A gradient-ascent run's current policy (its last iterate, from the checkpoint) with
    the best policy's metadata, and the iteration it is from.

    The run's best policy (``policy.npz``) is the one whose training estimate had the
    fewest steps per goal; on a world set those estimates are noisy, so the last iterate
    can be the better policy (choose between them on held-apart worlds)."""
    best = load_policy(run / rundir.POLICY)
    arrays = rundir.read_checkpoint(run)
    if arrays is None or "learner_theta" not in arrays:
        raise ShapeformError(f"{run}: no gradient-ascent checkpoint")
    theta = np.asarray(arrays["learner_theta"], dtype=np.float64)
    return dataclasses.replace(best, theta=theta), int(arrays["run_iteration"])


def toml_value(value: object) -> str:
    """``value`` as a TOML literal (booleans, strings, numbers)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def replay_curriculum(folder: Path) -> tuple[str, int]:
    """The text of a curriculum file that replays the finished curriculum in ``folder``
    exactly, and its number of stages.

    A stage with a ``time_limit`` stops after however many iterations fit in that time on
    the machine that ran it. This reads ``curriculum.json`` and ``stages.csv`` and writes
    each stage as the same configuration (every field that differs from the defaults)
    with ``time_limit = 0`` and ``iterations`` = the iterations the stage did: trained with
    ``shapeform train --curriculum``, it gives the same policies, bit for bit, on any
    backend."""
    try:
        saved = json.loads((folder / "curriculum.json").read_text(encoding="utf-8"))
        with open(folder / "stages.csv", newline="", encoding="utf-8") as handle:
            done = {row["stage"]: int(row["iterations"]) for row in csv.DictReader(handle)}
    except (OSError, ValueError, KeyError) as exc:
        raise ShapeformError(f"{folder}: not a finished curriculum folder ({exc})") from exc
    defaults = TrainConfig().flat()
    lines = [f"# Replays {folder} ({saved['source']}) exactly: each stage's time_limit",
             "# replaced by the iterations it did (shapeform replay-curriculum).", ""]
    for k, stage in enumerate(saved["stages"]):
        if stage["folder"] not in done:
            raise ShapeformError(f"{folder}: stage {stage['folder']} is not finished")
        flat = TrainConfig.from_json(stage["config"]).flat()
        flat.update(time_limit=0.0, iterations=done[stage["folder"]])
        lines += ["[[stage]]", f"name = {toml_value(stage['name'])}"]
        for name, value in flat.items():
            skip = name in EXECUTION_FIELDS or (name == "init_policy" and k > 0)
            if not skip and (value != defaults[name] or name in ALWAYS):
                lines.append(f"{name} = {toml_value(value)}")
        lines.append("")
    return "\n".join(lines), len(saved["stages"])
