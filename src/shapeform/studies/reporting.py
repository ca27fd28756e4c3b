"""How a study is rendered: the one module that turns results into files.

- ``Rendered``: what a study writes, as values (CSV tables, texts, its summary, figures),
  written by ``write_rendered`` atomically into its folder;
- the pieces of a text: ``markdown_table``, ``fmt`` (a step count), ``csv_text``;
- ``bootstrap_ci``: the interval of a pooled statistic over groups (``bootstrap_intervals``:
  several statistics in one pass);
- ``to_html``: markdown as one self-contained HTML page (markdown-it-py, a CommonMark
  parser with GitHub's tables; figures embedded as data URIs).
"""

from __future__ import annotations

import base64
import csv
import html
import io
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from markdown_it import MarkdownIt

from shapeform.atomic import write_json_atomic, write_text_atomic
from shapeform.learn import rundir

Table = tuple[Sequence[str], Iterable[Sequence]]
"""A CSV file's header and rows."""


@dataclass
class Rendered:
    """Everything a study writes into its folder, by file name: ``tables`` as CSV,
    ``texts`` as they are (markdown), ``summary`` as ``summary.json`` (``rundir.SUMMARY``;
    None: none), ``figures`` drawn by their function of the path."""

    tables: dict[str, Table] = field(default_factory=dict)
    texts: dict[str, str] = field(default_factory=dict)
    summary: Mapping[str, Any] | None = None
    figures: dict[str, Callable[[Path], None]] = field(default_factory=dict)

    def names(self) -> list[str]:
        """The files, in the order ``write_rendered`` writes them."""
        return [*self.tables, *([rundir.SUMMARY] if self.summary is not None else []),
                *self.texts, *self.figures]


def write_rendered(out: Path, rendered: Rendered) -> list[Path]:
    """Write ``rendered`` into the folder ``out`` (made if missing), each file atomically;
    returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    for name, (header, rows) in rendered.tables.items():
        write_csv(out / name, header, rows)
    if rendered.summary is not None:
        write_json_atomic(out / rundir.SUMMARY, rendered.summary)
    for name, text in rendered.texts.items():
        write_text_atomic(out / name, text)
    for name, draw in rendered.figures.items():
        draw(out / name)
    return [out / name for name in rendered.names()]


def csv_text(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buffer.getvalue()


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence]) -> None:
    write_text_atomic(path, csv_text(header, rows))


def fmt(x: float) -> str:
    """A step count for a table: integers with thousands separators, small values with
    one decimal."""
    if not np.isfinite(x):
        return "-"
    return f"{x:,.1f}" if abs(x) < 100 else f"{x:,.0f}"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def two_level_resamples(groups: Sequence[np.ndarray], rounds: int = 2000,
                        seed: int = 0) -> Iterator[list[np.ndarray]]:
    """``rounds`` two-level bootstrap resamples of ``groups``: each resamples the groups
    (with replacement), then the episodes within each picked group, and is the list of
    resampled groups. The draws are those of ``rng.choice(group, len(group))`` per picked
    group (the same stream, drawn as indices, which is faster)."""
    rng = np.random.default_rng(seed)
    sizes = [len(g) for g in groups]
    for _ in range(rounds):
        picked = rng.integers(0, len(groups), len(groups))
        yield [groups[g][rng.integers(0, sizes[g], sizes[g])] for g in picked]


Statistic = Callable[[list[np.ndarray], np.ndarray], float]
"""A bootstrap statistic: of one resample's groups and of their episodes pooled."""


def bootstrap_intervals(groups: Sequence[np.ndarray], statistics: Mapping[str, Statistic],
                        rounds: int = 2000, seed: int = 0) -> dict[str, tuple[float, float]]:
    """95 % interval of each of ``statistics`` under a two-level bootstrap
    (``two_level_resamples``): one pass over the resamples for all of them, each called
    with the resampled groups and their pooled episodes."""
    values: dict[str, list[float]] = {name: [] for name in statistics}
    for sample in two_level_resamples(groups, rounds, seed):
        pooled = np.concatenate(sample)
        for name, statistic in statistics.items():
            values[name].append(statistic(sample, pooled))
    out = {}
    for name, drawn in values.items():
        lo, hi = np.percentile(drawn, [2.5, 97.5])
        out[name] = (float(lo), float(hi))
    return out


def bootstrap_ci(groups: Sequence[np.ndarray], statistic: Callable[[np.ndarray], float],
                 rounds: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % interval of ``statistic(pooled episodes)`` under a two-level bootstrap:
    resample the groups, then the episodes within each (groups differ, so the between-group
    spread is part of the uncertainty; ``two_level_resamples``)."""
    return bootstrap_intervals(groups, {"s": lambda _, pooled: statistic(pooled)},
                               rounds, seed)["s"]


# --- markdown to self-contained HTML ----------------------------------------------------

MIME = {".png": "image/png", ".gif": "image/gif", ".svg": "image/svg+xml"}
STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
         "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
         "td,th{border:1px solid #bbb;padding:3px 6px;vertical-align:top}"
         "th{background:#eee}img{max-width:100%}code{background:#f4f4f4}")


def to_html(markdown: str, root: Path, title: str = "") -> str:
    """``markdown`` (CommonMark and tables) as one HTML page: every image is read from
    ``root`` (its path relative to it) and embedded as a data URI; a missing one is named
    in its place. No raw HTML passes through."""
    parser = MarkdownIt("commonmark", {"html": False}).enable("table")

    def image(renderer, tokens, index, options, env) -> str:
        token = tokens[index]
        source = str(token.attrGet("src") or "")
        alt = html.escape(token.content)
        path = root / source
        if not path.is_file():
            return f"<em>missing figure {html.escape(source)}</em>"
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        mime = MIME.get(path.suffix, "application/octet-stream")
        return f'<img alt="{alt}" src="data:{mime};base64,{data}">'

    parser.add_render_rule("image", image)
    body = parser.render(markdown)
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>"
            f"{html.escape(title)}</title><style>{STYLE}</style></head><body>\n{body}"
            "</body></html>\n")
