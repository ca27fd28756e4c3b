"""Every benchmark runs, on its tiny budget (``python -m benchmarks NAME --quick``), so
that none rots; and the runner lists them all."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from benchmarks.__main__ import QUICK, main, names
from benchmarks.fidelity_grid import COLUMNS, collect, verdicts

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[1]

TABLE1 = ("table1", "table1_report")
"""Run together, in the slow tier: table1's report computes the exact limit of line2 in
5x5 (about a minute here), and table1_report reads the runs table1 wrote."""
SLOW = {"fidelity_grid": "ten training iterations of square4 even on its quick budget",
        "runaway": "one iteration of the paper's reading on line4 in 7x7"}


def test_every_benchmark_has_a_quick_budget_and_is_listed(capsys):
    assert sorted(QUICK) == names()
    assert main(["--list"]) == 0
    listed = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert listed == names()


def test_an_unknown_benchmark_is_refused(capsys):
    assert main(["no-such-benchmark"]) == 2
    assert "no benchmark" in capsys.readouterr().err


def run_quick(name: str, *more: str) -> int | None:
    try:
        return main([name, "--quick", *more])
    except SystemExit as exc:  # a benchmark that ends by sys.exit
        return exc.code


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
    for n in names() if n not in TABLE1])
def test_benchmark_runs_on_its_quick_budget(name, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)  # the quick budgets name files under docs/
    code = run_quick(name)
    out = capsys.readouterr().out
    assert code in (0, 1, None), out  # 1: a target missed on a tiny budget, not a crash
    assert out.strip()


@pytest.mark.slow
def test_table1_benchmarks_run_on_their_quick_budget(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert run_quick("table1", "--out", str(tmp_path)) in (0, None)
    assert main(["table1_report", str(tmp_path)]) in (0, None)
    assert "| line2 5x5" in capsys.readouterr().out


def test_the_fidelity_grid_keeps_an_earlier_grids_rows_without_folders(tmp_path):
    """``fidelity_grid --keep``: the rows of runs whose folders are gone stay in
    ``grid.csv`` (and in the verdicts), a run found here replaces its earlier rows."""
    earlier = tmp_path / "earlier.csv"
    with open(earlier, "w", encoding="utf-8", newline="") as handle:
        writer = csv.DictWriter(handle, COLUMNS)
        writer.writeheader()
        for it, value in enumerate([100.0, 10.0, 9.0, 8.0, 7.0, 200.0], start=1):
            writer.writerow({**dict.fromkeys(COLUMNS, 0), "reading": "M", "task": "line4",
                             "seed": 2, "iteration": float(it), "eval_steps_mean": value,
                             "final_mean": 7.5, "final_median": 7})
    (tmp_path / "runs").mkdir()
    assert collect(tmp_path) == []
    rows = collect(tmp_path, earlier)
    assert len(rows) == 6 and (tmp_path / "grid.csv").read_text().count("\n") == 7
    table = verdicts(rows)
    assert table[2].startswith("| M | line4 | 1 | 200 |") and table[2].endswith("| 1 |")


@pytest.mark.parametrize("bad", [["--episodes", "-3"], ["--corner", "-1"], ["--only", "9"],
                                 ["--views", "0"]])
def test_squares_refuses_bad_counts_before_it_runs(bad, capsys):
    """``benchmarks squares``: counts below their least and task indices past the tasks
    are refused by the argument parser (exit 2), not met as a traceback mid-run."""
    from benchmarks import squares

    with pytest.raises(SystemExit) as exc:
        squares.main(["docs/large-groups/squares-2to5.npz", *bad])
    assert exc.value.code == 2
    assert "allowed" in capsys.readouterr().err


def test_the_floor_benchmark_lifts_every_row_to_within_its_range():
    """``benchmarks floor`` lays the learner's floor under a policy: every row within R of
    its largest entry, the largest entries and the order in a row kept; 0 leaves it be."""
    from benchmarks.floor import floored
    from shapeform.policy import Policy

    rng = np.random.default_rng(0)
    policy = Policy(theta=rng.normal(0.0, 6.0, (1, 6561, 5)), agents=4)
    for limit in (4.0, 8.0):
        theta = floored(policy, limit).theta
        assert np.all(theta.max(-1) - theta.min(-1) <= limit + 1e-12)
        assert np.array_equal(theta.max(-1), policy.theta.max(-1))
        assert np.array_equal(theta.argmax(-1), policy.theta.argmax(-1))
    assert np.array_equal(floored(policy, 0.0).theta, policy.theta)
    wide = np.ptp(policy.theta, axis=-1) > 4.0
    assert wide.any() and not np.array_equal(floored(policy, 4.0).theta, policy.theta)
