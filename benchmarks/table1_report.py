"""Tables of the run folders that ``benchmarks/table1.py`` (``shapeform study table1``)
wrote: per row of Table I and per setting, the steps to goal after training of every seed,
their mean and worst, the longest training time, and how soon each seed's per-iteration
evaluation first reached the row's stretch target (``shapeform.studies.table1``).

    python -m benchmarks table1_report runs/grid runs/table1-full

The same as ``shapeform study table1 --report ROOT...``. Prints markdown.
"""

from __future__ import annotations

import sys

from shapeform.cli import main as cli_main


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    return cli_main(["study", "table1", "--report", *argv])


if __name__ == "__main__":
    sys.exit(main())
