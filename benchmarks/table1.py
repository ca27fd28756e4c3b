"""The paper's Table I (and, with --beta, Table II) here: ``shapeform study table1`` with
the machine printed first (``shapeform.studies.table1`` does the work).

    python benchmarks/table1.py                       # every row, seed 0, into runs/table1
    python benchmarks/table1.py --seeds 0 1 2 --schedule per-agent --tables independent
    python benchmarks/table1.py --rows square4 line4 --beta 0.5   # Table II's other column

Every flag is ``shapeform study table1``'s; ``--out`` defaults to ``runs/table1``. Prints
the machine, one line per run (steps before and after, wall time, iterations, simulated
steps) and the report of every finished run under --out (one folder per setting, one run
folder per row and seed, reused when run again).
"""

from __future__ import annotations

import sys

from machine import describe

from shapeform.cli import main

if __name__ == "__main__":
    argv = sys.argv[1:]
    if not any(a in ("--out", "--report", "-h", "--help") or a.startswith("--out=")
               for a in argv):
        argv += ["--out", "runs/table1"]
    print(describe(), flush=True)
    sys.exit(main(["study", "table1", *argv]))
