"""The paper's Table I (and, with --beta, Table II) here: ``shapeform study table1`` with
the machine printed first (``shapeform.studies.table1`` does the work).

    python -m benchmarks table1                       # every row, seed 0, into runs/table1
    python -m benchmarks table1 --seeds 0 1 2 --schedule per-agent --tables independent
    python -m benchmarks table1 --rows square4 line4 --beta 0.5   # Table II's other column

Every flag is ``shapeform study table1``'s; ``--out`` defaults to ``runs/table1``. Prints
the machine, one line per run (steps before and after, wall time, iterations, simulated
steps) and the report of every finished run under --out (one folder per setting, one run
folder per row and seed, reused when run again).
"""

from __future__ import annotations

import sys

from benchmarks.machine import describe
from shapeform.cli import main as cli_main


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not any(a in ("--out", "--report", "-h", "--help") or a.startswith("--out=")
               for a in argv):
        argv += ["--out", "runs/table1"]
    print(describe(), flush=True)
    return cli_main(["study", "table1", *argv])


if __name__ == "__main__":
    sys.exit(main())
