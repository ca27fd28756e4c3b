"""Tables of the run folders that ``benchmarks/table1.py`` (``shapeform study table1``)
wrote: per row of Table I and per setting, the steps to goal after training of every seed,
their mean and worst, the longest training time, and how soon each seed's per-iteration
evaluation first reached the row's stretch target (``shapeform.studies.table1``).

    python benchmarks/table1_report.py runs/grid runs/table1-full

The same as ``shapeform study table1 --report ROOT...``. Prints markdown.
"""

from __future__ import annotations

import sys

from shapeform.cli import main

if __name__ == "__main__":
    sys.exit(main(["study", "table1", "--report", *sys.argv[1:]]))
