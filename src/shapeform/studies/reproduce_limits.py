"""A finished reproduction's report brought up to date without training anything: its
exact limits made again with the current optimiser (``shapeform reproduce --out DIR
--refresh-limits``: ``refresh_limits``, which rewrites the Table I rows' limits and
distances above them, and nothing else), or its deep-RL peers read again from the
committed runs (``--refresh-peers``: ``refresh_peers``, that section only)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from shapeform.atomic import write_json_atomic, write_text_atomic
from shapeform.errors import ShapeformError
from shapeform.policy import load_policy
from shapeform.studies import deeprl_peers
from shapeform.studies.limits import Limit, limit
from shapeform.studies.reporting import to_html, write_csv
from shapeform.studies.reproduce import TABLE1_COLUMNS, rundir_commit
from shapeform.studies.reproduce_report import PEERS_BEFORE, TITLE, peers_section, table1_section


def refresh_limits(out: str | Path, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Recompute the exact limits of a finished reproduction in ``out`` with the current
    optimiser (``studies.limits.limit``; a cache of other settings is recomputed) and set
    every Table I row's limit and distance above it from its policy's exact value: in
    ``results.json``, ``table1.csv`` and the report's Table I section (``report.md``, and
    ``report.html`` made from it again), with a line that says at which commit. Nothing is
    trained and no other number changes. Returns the stored results, updated."""
    out = Path(out)
    path, report = out / "results.json", out / "report.md"
    if not path.is_file() or not report.is_file():
        raise ShapeformError(f"{out}: no finished reproduction here (results.json, report.md)")
    results = json.loads(path.read_text(encoding="utf-8"))
    limits: dict[tuple[str, str, bool], Limit] = {}
    for row in results["table1"]:
        if row.get("limit") in ("", None):
            continue
        shared = load_policy(out / row["policy"]).shared
        key = (row["shape"], row["world"], shared)
        if key not in limits:
            found = limit(row["shape"], row["world"], shared, out / "limits")
            if found is None:
                raise ShapeformError(f"{row['shape']} in {row['world']}: no limit now")
            limits[key] = found
            log(f"{row['shape']} in {row['world']}: limit {found.value:.6f}")
        row["limit"] = limits[key].value
        row["above_limit"] = row["exact_after"] / row["limit"] - 1.0
    write_csv(out / "table1.csv", TABLE1_COLUMNS,
              [[r[k] for k in TABLE1_COLUMNS] for r in results["table1"]])
    write_json_atomic(path, results)
    lines = report.read_text(encoding="utf-8").split("\n")
    first = lines.index(next(x for x in lines if x.startswith("## Table I:")))
    after = lines.index(next(x for x in lines[first:] if x.startswith("## ")
                             and not x.startswith(("## Table I:", "## Table II:"))), first)
    best = next(iter(limits.values()), None)
    note = ([(f"(The exact limits recomputed at commit `{rundir_commit() or 'unknown'}` by "
              f"`shapeform reproduce --out DIR --refresh-limits`: `exact --optimize`'s "
              f"continuation, {best.restarts} restarts, bound {best.bound:g}; no group "
              "trained again.)"), ""] if best is not None else [])
    section = table1_section(results["table1"])
    second = next((i for i, x in enumerate(section) if i and x.startswith("## ")), len(section))
    text = "\n".join([*lines[:first], *section[:second], *note, *section[second:],
                      *lines[after:]])
    write_text_atomic(report, text)
    write_text_atomic(out / "report.html", to_html(text, out, TITLE))
    log(f"wrote {path}, {out / 'table1.csv'}, {report}, {out / 'report.html'}")
    return results


def refresh_peers(out: str | Path, log: Callable[[str], None] = print,
                  root: Path = deeprl_peers.COMMITTED) -> dict[str, Any]:
    """Read the deep-RL benchmark's committed runs under ``root`` again into the finished
    reproduction in ``out``: ``results.json``'s ``deeprl`` and the report's deep-RL section
    (``report.md``, put before its Fig. 1 section if it has none yet, and ``report.html``
    made from it again), with a line that says at which commit. Nothing is trained and no
    other number changes. Returns the stored results, updated."""
    out = Path(out)
    path, report = out / "results.json", out / "report.md"
    if not path.is_file() or not report.is_file():
        raise ShapeformError(f"{out}: no finished reproduction here (results.json, report.md)")
    results = json.loads(path.read_text(encoding="utf-8"))
    results["deeprl"] = deeprl_peers.collect(root)
    write_json_atomic(path, results)
    lines = report.read_text(encoding="utf-8").split("\n")
    section = peers_section(results)
    title = section[0]
    if title in lines:
        first = lines.index(title)
        after = next((i for i in range(first + 1, len(lines)) if lines[i].startswith("## ")),
                     len(lines))
    else:
        first = after = next((i for i, x in enumerate(lines) if x.startswith(PEERS_BEFORE)),
                             len(lines))
    note = [(f"(Read again from the committed runs at commit `{rundir_commit() or 'unknown'}` "
             "by `shapeform reproduce --out DIR --refresh-peers`; no group trained again.)"), ""]
    text = "\n".join([*lines[:first], *section, *note, *lines[after:]])
    write_text_atomic(report, text)
    write_text_atomic(out / "report.html", to_html(text, out, TITLE))
    log(f"{len(results['deeprl'])} committed deep-RL runs; wrote {path}, {report}, "
        f"{out / 'report.html'}")
    return results
