"""Run one benchmark: ``python -m benchmarks NAME [ARGS...] [--quick]``.

``python -m benchmarks --list`` lists them with their first docstring line;
``python -m benchmarks NAME --help`` gives a benchmark's own flags. ``--quick`` runs it on
a tiny budget (``QUICK``'s arguments, before the ones given; ``{tmp}`` is a fresh
temporary folder): the figures mean nothing, but every code path runs, which is what
``tests/test_benchmarks.py`` does for every benchmark so that none rots.
"""

from __future__ import annotations

import ast
import importlib
import sys
import tempfile
from pathlib import Path

from shapeform.errors import ShapeformError

HERE = Path(__file__).resolve().parent

QUICK: dict[str, list[str]] = {
    "anytime": ["--tasks", "square4", "--seeds", "0", "--seconds", "0.5", "--at", "0.5",
                "--out", "{tmp}/anytime"],
    "chains": ["--repeat", "1", "--steps", "20000"],
    "cost_law": ["--agents", "4", "16", "--episodes", "3", "--max-steps", "2000", "--bound",
                 "2", "--steps", "2000", "--repeat", "1", "--plot", "{tmp}/cost-law.png",
                 "--json", "{tmp}/cost-law.json"],
    "deeprl": ["--tasks", "line2", "--seeds", "0", "--seconds", "1", "--ours-seconds", "0.5",
               "--at", "0.5", "1", "--eval-episodes", "20", "--final-episodes", "20",
               "--held", "--out", "{tmp}/deeprl", "--json", "{tmp}/deeprl.json"],
    "deeprl_throughput": ["--seconds", "0.05", "--repeats", "1", "--instances", "16",
                          "--tasks", "line2:5x5"],
    "distribution": ["--show", "0"],
    "exact": ["--restarts", "1", "--episodes", "200", "--tasks", "1"],
    "gap": ["--tasks", "line2:3x3", "--seeds", "0", "--seconds", "0.5", "--episodes", "50",
            "--out", "{tmp}/gap"],
    "fidelity_grid": ["--task", "square4", "--readings", "A", "--seeds", "0", "--workers", "1",
                      "--out", "{tmp}/fidelity"],
    "gmaa": ["--only", "line2", "--time-limit", "1", "--approx-time-limit", "1"],
    "goal_tests": ["--steps", "2000", "--cases", "16:14x14", "--slacks", "0", "2"],
    "gpomdp": ["--steps", "20000", "--repeat", "1"],
    "gradient_bias": ["docs/square4-policy.npz", "--world", "7x7", "--steps", "20000",
                      "--betas", "0.9", "--along", "0.1"],
    "large_groups": ["docs/large-groups/square16-6x6.npz", "--episodes", "3",
                     "--max-steps", "2000", "--bound", "3"],
    "optimum": ["--world", "3x3", "--seeds", "0", "--iterations", "3",
                "--out", "{tmp}/optimum"],
    "parallel": ["--steps", "20000", "--repeat", "1", "--skip-runs"],
    "floor": ["docs/square4-policy.npz", "--episodes", "3", "--ranges", "5", "0"],
    "perturbations": ["--steps", "2000", "--repeat", "1", "--baseline-src", "src",
                      "--processes", "1"],
    "peers": ["--seconds", "0.05", "--repeats", "1", "--no-pogema", "--instances", "1,64"],
    "reference_table": ["--scale", "0.0001"],
    "runaway": ["--iterations", "1"],
    "robust": ["docs/robust/square4-robust.npz", "--episodes", "2", "--max-steps", "300"],
    "rollout": ["--steps", "2000", "--python-steps", "50"],
    "squares": ["docs/large-groups/square25-18x18.npz", "--episodes", "3", "--max-steps",
                "2000", "--record", "1", "--views", "3", "--corner", "3", "--only", "0", "4"],
    "scaling": ["--steps", "20000", "--repeat", "1", "--iter-steps", "2000",
                "--iterations", "1", "--sizes", "2,4"],
    "table1": ["--rows", "line2", "--time-scale", "0.01", "--before-episodes", "20",
               "--out", "{tmp}/table1"],
    "table1_report": ["runs/table1"],  # table1's default --out: run table1 first
    "training_goals": ["docs/square4-policy.npz", "--world", "6x6", "--steps", "2000"],
    "worldsets": ["--steps", "2000", "--repeats", "1"],
}
"""Each benchmark's tiny budget (every benchmark has one: ``tests/test_benchmarks.py``)."""


HELPERS = ("__init__", "__main__", "machine", "held")
"""The modules here that are not benchmarks: this runner, ``machine`` (the line every
benchmark prints first) and ``held`` (``deeprl --held``'s measure)."""


def names() -> list[str]:
    """Every benchmark: the modules here but ``HELPERS``."""
    return sorted(p.stem for p in HERE.glob("*.py") if p.stem not in HELPERS)


def summary(name: str) -> str:
    """A benchmark's first docstring line, read without importing it."""
    doc = ast.get_docstring(ast.parse((HERE / f"{name}.py").read_text(encoding="utf-8")))
    return (doc or "").strip().splitlines()[0] if doc else ""


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("--list", "-l", "-h", "--help"):
        if argv and argv[0] in ("-h", "--help"):
            print(__doc__)
        for name in names():
            print(f"{name:<16} {summary(name)}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in names():
        print(f"benchmarks: no benchmark {name!r} (python -m benchmarks --list)",
              file=sys.stderr)
        return 2
    module = importlib.import_module(f"benchmarks.{name}")
    try:
        if "--quick" not in rest:
            return int(module.main(rest) or 0)
        rest.remove("--quick")
        with tempfile.TemporaryDirectory(prefix=f"bench-{name}-") as tmp:
            quick = [a.replace("{tmp}", tmp) for a in QUICK[name]]
            return int(module.main(quick + rest) or 0)
    except ShapeformError as exc:  # bad input: one line, as the command line says it
        print(f"benchmarks {name}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
