"""The cost-law benchmark's pieces (``benchmarks/cost_law.py``): the power-law fit, the
training time read from a lineage of curriculum stages, the CPU seconds of ``train.log``
and the refusal of bad arguments (one line, exit status 2). Cheap: no simulation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks.__main__ import main as bench_main
from benchmarks.cost_law import (
    Stage,
    fit_power,
    lineage_cpu,
    parse_mapping,
    read_stages,
    time_to_factor,
)
from shapeform.errors import ShapeformError

pytestmark = pytest.mark.unit
ROOT = Path(__file__).resolve().parents[1]


def test_the_fit_recovers_an_exact_power_law():
    n = [4, 9, 16, 25, 36, 64]
    b, se, c = fit_power(n, [2.5 * x ** 1.7 for x in n])
    assert b == pytest.approx(1.7, abs=1e-12) and c == pytest.approx(2.5, rel=1e-12)
    assert se == pytest.approx(0.0, abs=1e-10)


def test_the_fits_standard_error_covers_the_exponent_under_noise():
    """Lognormal noise of sd 0.3 on log y: over 200 seeded sets of six points, the true
    exponent lies within two standard errors in most sets (a t-interval with 4 degrees of
    freedom at 2 s.e. covers 88 %), and the s.e. matches the slope's spread."""
    rng = np.random.default_rng(0)
    n = np.array([4, 9, 16, 25, 36, 64], dtype=float)
    slopes, covered = [], 0
    for _ in range(200):
        b, se, _ = fit_power(n, 3 * n ** 0.8 * np.exp(rng.normal(0, 0.3, len(n))))
        slopes.append(b)
        covered += abs(b - 0.8) <= 2 * se
    x = np.log(n)
    expected_sd = 0.3 / math.sqrt(((x - x.mean()) ** 2).sum())
    assert 0.8 <= covered / 200 <= 0.95
    assert np.std(slopes) == pytest.approx(expected_sd, rel=0.15)
    assert np.mean(slopes) == pytest.approx(0.8, abs=0.03)


def test_the_fit_with_two_points_has_no_standard_error_and_bad_data_is_refused():
    b, se, c = fit_power([4, 16], [1.0, 4.0])
    assert b == pytest.approx(1.0) and c == pytest.approx(0.25) and math.isnan(se)
    for n, y in (([4], [1.0]), ([4, 4], [1.0, 2.0]), ([4, 9], [1.0, 0.0]),
                 ([4, 9], [1.0, math.nan]), ([4, 9, 16], [1.0, 2.0])):
        with pytest.raises(ShapeformError):
            fit_power(n, y)


def stage(name: str, world: str, n: int, seconds: float, final: float, history=(),
          censored: int = 0, steps: int = 1000) -> Stage:
    return Stage(Path("/x/run"), name, world, n, seconds, steps, final, censored,
                 list(history))


def row(it: int, wall: float, mean: float, steps: float, censored: float = 0.0) -> dict:
    return {"iteration": float(it), "wall_seconds": wall, "eval_steps_mean": mean,
            "simulated_steps": steps, "eval_censored": censored}


def test_the_time_to_a_factor_is_summed_over_the_lineage_and_read_from_the_history():
    stages = [stage("01-5x5", "5x5", 16, 100.0, 5.0, steps=10),       # another world
              stage("02-14x14", "14x14", 16, 50.0, 40.0, [row(1, 2.0, 90.0, 7),
                                                          row(2, 3.0, 59.0, 9, 1.0),
                                                          row(3, 4.5, 61.0, 20)]),
              stage("03-14x14", "14x14", 16, 10.0, 30.0, [row(1, 1.0, 30.0, 5)])]
    reached = time_to_factor(stages, "14x14", 16, 62.0)
    # iteration 2's 59 is censored (a floor), so iteration 3 is the first at <= 62
    assert (reached.low, reached.high) == (104.5, 104.5)
    assert reached.agent_steps == 16 * 10 + 16 * 20
    assert "02-14x14 iteration 3" in reached.where
    reached = time_to_factor(stages, "14x14", 16, 60.0)      # the next stage's first
    assert (reached.low, reached.high) == (151.0, 151.0)
    assert reached.agent_steps == 16 * 10 + 16 * 1000 + 16 * 5
    assert time_to_factor(stages, "14x14", 16, 1.0) is None
    assert time_to_factor(stages, "14x14", 25, 60.0) is None     # no stage has 25 agents


def test_a_stage_without_history_bounds_the_time_to_an_interval():
    stages = [stage("01-6x6", "6x6", 16, 100.0, 13.0),
              stage("02-14x14", "14x14", 16, 600.0, 70.0, censored=0),
              stage("03-14x14", "14x14", 16, 300.0, 30.0, censored=2),   # censored: no
              stage("04-14x14", "14x14", 16, 200.0, 31.0)]
    reached = time_to_factor(stages, "14x14", 16, 61.8)
    # stage 2's end (70) is above; stage 3's censored 30 is a floor under it: unknown
    assert (reached.low, reached.high) == (700.0, 1200.0)
    assert "04-14x14 (its end: 31.0" in reached.where


def test_the_committed_ladder_reads_as_seven_stages_of_16_agents():
    stages = read_stages(ROOT / "docs/large-groups/run")
    assert [s.world for s in stages][-1] == "14x14" and len(stages) == 7
    assert {s.n_agents for s in stages} == {16}
    assert sum(s.seconds for s in stages) == pytest.approx(1687.3, abs=0.1)
    with pytest.raises(ShapeformError, match="not a curriculum run folder"):
        read_stages(ROOT / "docs")


def test_the_cpu_seconds_come_from_times_lines_or_not_at_all(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "train.log").write_text("[1/1] ...\n\nreal\t25m38.219s\nuser\t18m8.583s\n"
                                 "sys\t0m2.215s\n")
    assert lineage_cpu([a]) == pytest.approx(18 * 60 + 8.583 + 2.215)
    (b / "train.log").write_text("clock seconds: 2017\n")
    assert lineage_cpu([a, b]) is None
    assert lineage_cpu([]) == 0.0


def test_mappings_are_parsed_and_malformed_ones_refused():
    assert parse_mapping(["4=a.npz", "16 = b"], "--policy") == {4: "a.npz", 16: "b"}
    for bad in ("4", "x=a", "=a", "4="):
        with pytest.raises(ShapeformError, match="N=VALUE"):
            parse_mapping([bad], "--policy")


@pytest.mark.parametrize("argv, words", [
    (["--agents", "4", "9", "--worlds", "7x7"], "one world per size"),
    (["--agents", "4", "4"], "distinct"),
    (["--agents", "0"], "positive"),
    (["--agents", "5"], "no committed policy for 5 agents"),
    (["--policy", "4"], "N=VALUE"),
    (["--episodes", "0"], "--episodes"),
    (["--steps", "0"], "--steps"),
    (["--repeat", "0"], "--repeat"),
    (["--probe-episodes", "0"], "--probe-episodes"),
    (["--probes", "16=run:x.npz"], "FOLDER/STAGE:FILE"),
    (["--bound", "-1"], "--bound"),
    (["--plot", "/tmp/x.notaformat"], "not a figure format"),
    (["--json", "/tmp/x.txt"], ".json"),
])
def test_bad_arguments_are_refused_in_one_line_with_status_2(argv, words, capsys):
    assert bench_main(["cost_law", *argv]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert words in err and "\n" not in err, err
    assert captured.out == ""  # refused before any work (or the machine line)


def test_probes_of_earlier_stages_narrow_the_interval():
    """A probe (an earlier stage's policy evaluated in the world) is a measured point: the
    first at or under the threshold ends the interval, the last above it starts it; a
    censored probe above the threshold (a floor) counts as above, one under it not."""
    stages = [stage("05-6x6", "6x6", 16, 300.0, 13.0), stage("06-8x8", "8x8", 16, 300.0, 19.0),
              stage("07-14x14", "14x14", 16, 600.0, 30.0)]
    key = "run/"
    reached = time_to_factor(stages, "14x14", 16, 61.8, {key + "05-6x6": (90.0, 0),
                                                         key + "06-8x8": (50.0, 0)})
    assert (reached.low, reached.high) == (300.0, 600.0) and "06-8x8" in reached.where
    reached = time_to_factor(stages, "14x14", 16, 61.8, {key + "05-6x6": (9000.0, 3)})
    assert (reached.low, reached.high) == (300.0, 1200.0)
    reached = time_to_factor(stages, "14x14", 16, 61.8, {key + "05-6x6": (20.0, 3)})
    assert (reached.low, reached.high) == (0.0, 1200.0)


def test_an_earlier_runs_json_is_printed_fitted_and_drawn(tmp_path, capsys):
    """``--from-json``: the table and the fits from the rows alone (no simulation)."""
    import json

    rows = [{"n": n, "world": f"{w}x{w}", "density": n / w / w, "policy": f"p{n}.npz",
             "steps": 2.0 * n ** 1.5, "steps_sem": 0.1, "median": 1.0, "censored": 0,
             "episodes": 10, "bound": n ** 0.5, "bound_sem": 0.01, "ratio": 2.0 * n,
             "lineage": ["run"], "total_seconds": 10.0 * n, "probes": {},
             "reached": {"low": 5.0 * n, "high": 5.0 * n ** 2, "agent_steps": 1e6 * n,
                         "where": "run/01 iteration 1"},
             "cpu_seconds": None, "last_cpu_seconds": 3.0, "last_seconds": 4.0,
             "steps_per_second": 1e6 / n, "agent_steps_per_second": 1e6}
            for n, w in ((4, 7), (16, 14), (64, 28))]
    path = tmp_path / "rows.json"
    path.write_text(json.dumps({"rows": rows[::-1]}))
    assert bench_main(["cost_law", "--from-json", str(path), "--json",
                       str(tmp_path / "again.json")]) == 0   # (the quick budget draws)
    out = capsys.readouterr().out
    assert "steps                    b =  1.500 +- 0.000" in out
    assert "train_seconds_to_2x      b =  2.000" in out
    assert "ratio                    b =  1.000" in out and " 4    7x7" in out.splitlines()[2]
    again = json.loads((tmp_path / "again.json").read_text())
    assert [r["n"] for r in again["rows"]] == [4, 16, 64]
    assert again["fits"]["agent_steps_per_second"]["b"] == pytest.approx(0.0, abs=1e-12)
    assert bench_main(["cost_law", "--from-json", str(path), "--agents", "16", "64"]) == 0
    assert "steps                    b =  1.500" in capsys.readouterr().out
    path.write_text("{}")
    assert bench_main(["cost_law", "--from-json", str(path)]) == 2
    assert "not a cost_law --json file" in capsys.readouterr().err


def test_the_cpu_seconds_to_the_factor_need_every_stage_before_to_have_recorded_them():
    stages = [stage("01-7x7", "7x7", 4, 20.0, 9.0, [row(1, 1.0, 9.0, 5)]),
              stage("02-11x11", "11x11", 9, 10.0, 18.0, [row(1, 0.5, 30.0, 5)])]
    stages[1].history[0]["cpu_seconds"] = 0.4
    assert math.isnan(time_to_factor(stages, "11x11", 9, 36.0).cpu)   # stage 1: none
    stages[0] = Stage(**{**stages[0].__dict__, "cpu": 15.0})
    assert time_to_factor(stages, "11x11", 9, 36.0).cpu == pytest.approx(15.4)
