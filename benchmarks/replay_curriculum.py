"""A curriculum that replays a finished one exactly, on any machine: each stage's
wall-clock budget replaced by the iterations it did.

    python benchmarks/replay_curriculum.py runs/square16 docs/large-groups/square16-replay.toml

A stage with a ``time_limit`` stops after however many iterations fit in that time on the
machine that ran it, so the same file gives other numbers elsewhere. This reads the
finished curriculum's ``curriculum.json`` and ``stages.csv`` and writes a curriculum file
whose stages are the same configurations (every field that differs from the defaults)
with ``time_limit = 0`` and ``iterations`` = the iterations the stage did. Trained with
``shapeform train --curriculum``, it gives the same policies, bit for bit, on any backend.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from shapeform.learn.config import EXECUTION_FIELDS, TrainConfig

ALWAYS = ("shape", "world", "seed", "iterations")


def toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", help="a finished train --curriculum folder")
    p.add_argument("out", help="the curriculum file to write (.toml)")
    args = p.parse_args(argv)
    folder = Path(args.folder)
    saved = json.loads((folder / "curriculum.json").read_text(encoding="utf-8"))
    with open(folder / "stages.csv", newline="") as handle:
        done = {row["stage"]: int(row["iterations"]) for row in csv.DictReader(handle)}
    defaults = TrainConfig().flat()
    lines = [f"# Replays {folder} ({saved['source']}) exactly: each stage's time_limit",
             "# replaced by the iterations it did (benchmarks/replay_curriculum.py).", ""]
    for k, stage in enumerate(saved["stages"]):
        if stage["folder"] not in done:
            raise SystemExit(f"{folder}: stage {stage['folder']} is not finished")
        flat = TrainConfig.from_json(stage["config"]).flat()
        flat.update(time_limit=0.0, iterations=done[stage["folder"]])
        lines += ["[[stage]]", f"name = {toml_value(stage['name'])}"]
        for name, value in flat.items():
            skip = name in EXECUTION_FIELDS or (name == "init_policy" and k > 0)
            if not skip and (value != defaults[name] or name in ALWAYS):
                lines.append(f"{name} = {toml_value(value)}")
        lines.append("")
    Path(args.out).write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {args.out}: {len(saved['stages'])} stages")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
