"""The `.dpomdp` reader and writer (ALGORITHMS.md section 8)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from shapeform.decpomdp.dpomdp_file import (
    DpomdpError,
    format_dpomdp,
    parse_dpomdp,
    read_dpomdp,
    write_dpomdp,
)
from shapeform.decpomdp.model import dectiger, models_equal, shape_formation_model
from shapeform.errors import ShapeformError
from shapeform.world import load_shape, load_world

SHARED = Path(__file__).resolve().parents[2] / "shared" / "decpomdp"
needs_shared = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"the shared benchmark files are not at {SHARED}"
)
FILES = ["dectiger", "GridSmall", "recycling", "broadcastChannel", "Grid3x3corners"]

HEADER = """\
agents: 2
discount: 1
values: reward
states: a b
start:
uniform
actions:
x y
x y
observations:
p q
p q
"""


def body(text: str) -> str:
    return HEADER + text


FULL_TO = "T: * :\nidentity\nO: * :\nuniform\n"


@needs_shared
@pytest.mark.parametrize("name", FILES)
def test_reads_every_shared_file_and_round_trips(name):
    model = read_dpomdp(SHARED / f"{name}.dpomdp")
    model.validate()
    again = parse_dpomdp(format_dpomdp(model), "again")
    assert models_equal(model, again)


@needs_shared
def test_grid3x3corners_parses_in_under_10_seconds():
    start = time.perf_counter()
    model = read_dpomdp(SHARED / "Grid3x3corners.dpomdp")
    assert time.perf_counter() - start < 10
    assert model.n_states == 81 and model.n_joint_actions == 25
    assert model.n_joint_observations == 81


@needs_shared
def test_shared_dectiger_equals_the_published_definition():
    from_file = read_dpomdp(SHARED / "dectiger.dpomdp")
    built = dectiger()
    assert np.allclose(from_file.dense_transitions(), built.dense_transitions())
    assert np.allclose(from_file.dense_observations(), built.dense_observations())
    assert np.allclose(from_file.reward, built.reward)
    assert np.allclose(from_file.start, built.start)


def test_dectiger_round_trip(tmp_path):
    model = dectiger()
    path = tmp_path / "tiger.dpomdp"
    write_dpomdp(model, path)
    assert models_equal(model, read_dpomdp(path))


def test_shape_model_round_trip_keeps_codes(tmp_path):
    model = shape_formation_model(load_world("3x3"), load_shape("line2"))
    path = tmp_path / "line2.dpomdp"
    write_dpomdp(model, path)
    again = read_dpomdp(path)
    assert models_equal(model, again)
    for a, b in zip(model.observation_codes, again.observation_codes):
        assert np.array_equal(a, b)


def test_writer_uses_madp_forms():
    text = format_dpomdp(shape_formation_model(load_world("3x3"), load_shape("line2")))
    lines = text.splitlines()
    assert lines[1:5] == ["agents: 2", "discount: 1.0", "values: reward", lines[4]]
    assert lines[4].startswith("states: r0c0_r0c1 ")
    assert "start:" in lines and "uniform" in lines
    t_lines = [x for x in lines if x.startswith("T: ")]
    assert len(t_lines) == 1800
    assert t_lines[0].count(":") == 4
    assert all(x.startswith("O: * : ") for x in lines if x.startswith("O:"))
    assert all(x.endswith(": * : * : 1.0") for x in lines if x.startswith("R:"))


def test_names_indices_wildcards_and_overrides():
    model = parse_dpomdp(body(
        "T: * :\nuniform\n"
        "T: x 0 : a : a : 1\nT: x 0 : a : b : 0\n"       # names and indices mixed
        "T: 1 : b :\n0.25 0.75\n"                        # a joint index and a row
        "O: * : * : * : 0.25\n"
        "O: y * : b : p q : 1\nO: y * : b : p p : 0\nO: y * : b : q p : 0\n"
        "O: y * : b : q q : 0\n"
        "R: * : * : * : * : -1\nR: x x : a : * : * : 5\n"
    ))
    T = model.dense_transitions()
    assert np.allclose(T[0, 0], [1, 0])     # x x from a
    assert np.allclose(T[1, 1], [0.25, 0.75])
    assert np.allclose(T[3, 1], [0.5, 0.5])
    O = model.dense_observations()
    assert np.allclose(O[2, 1], [0, 1, 0, 0]) and np.allclose(O[3, 1], [0, 1, 0, 0])
    assert np.allclose(O[0, 1], 0.25)
    assert model.reward[0, 0] == 5 and model.reward[0, 1] == -1 and model.reward[3, 0] == -1


def test_matrix_forms_and_reward_rows():
    model = parse_dpomdp(body(
        "T: * :\n0.5 0.5\n0.1 0.9\nT: y y :\nidentity\n"
        "O: * :\n1 0 0 0\n0 0 0 1\n"
        "R: x x : a : b :\n1 2 3 4\n"
        "R: y y : * :\n0 0 0 0\n8 8 8 8\n"
    ))
    T = model.dense_transitions()
    assert np.allclose(T[0], [[0.5, 0.5], [0.1, 0.9]]) and np.allclose(T[3], np.eye(2))
    assert np.allclose(model.dense_observations()[1], [[1, 0, 0, 0], [0, 0, 0, 1]])
    # R(a, x x) = T(b|a) * sum_jo O(jo|b) r(jo) = 0.5 * 4
    assert model.reward[0, 0] == pytest.approx(2.0)
    # R(s, y y): identity keeps s, so only s = b (row of 8s) pays
    assert np.allclose(model.reward[3], [0, 8])


@pytest.mark.parametrize("start, expected", [
    ("start:\n0.2 0.8\n", [0.2, 0.8]),
    ("start: 0.2 0.8\n", [0.2, 0.8]),
    ("start: b\n", [0, 1]),
    ("start: 0\n", [1, 0]),
    ("start:\nuniform\n", [0.5, 0.5]),
    ("start include: b\n", [0, 1]),
    ("start exclude: b\n", [1, 0]),
])
def test_every_start_form(start, expected):
    text = HEADER.replace("start:\nuniform\n", start) + FULL_TO
    assert np.allclose(parse_dpomdp(text).start, expected)


def test_costs_are_negated_and_comments_ignored():
    text = body(FULL_TO + "R: * : * : * : * : 3  # a trailing comment\n# R: * : * : * : * : 9\n")
    text = text.replace("values: reward", "values: cost")
    assert np.allclose(parse_dpomdp(text).reward, -3)


def test_counts_declare_default_names():
    model = parse_dpomdp(body(FULL_TO).replace("x y\nobservations", "2\nobservations"))
    assert model.actions[1] == ("0", "1") and model.agents == ("0", "1")


@pytest.mark.parametrize("text, line, problem", [
    (body("T: x x : a : c : 1\n"), 13, "unknown state 'c'"),
    (body("T: x z : a : a : 1\n"), 13, "unknown action 'z' for agent 1"),
    (body("T: x : a : a : 1\n"), 13, "'x' is not a joint action"),
    (body("T: * : a : a : one\n"), 13, "'one' is not a number"),
    (body("T: * :\n0.5 0.5\n"), 13, "expected 4 numbers"),
    (body("T: * : * : a : 1\nO: * :\nuniform\nT: * : b : a : 0.5\n"), 16, "sums to 0.5"),
    (body("T: * :\nidentity\n"), 13, "the O row"),
    (HEADER.replace("values: reward", "values: money"), 3, "'values:' must be"),
    (HEADER.replace("x y\nx y\n", "x y\n"), 7, "one line per agent"),
    (HEADER.replace("start:\nuniform\n", "start: 0.2 0.2\n"), 5, "sum to 0.4"),
    ("hello\n", 1, "expected a declaration"),
    (HEADER.replace("discount: 1\n", ""), 1, "no 'discount:'"),
    (body("T: * : a :\n0.5 0.5\nagents: 3\n"), 15, "after the first T/O/R entry"),
])
def test_errors_name_file_line_and_problem(text, line, problem):
    with pytest.raises(DpomdpError) as info:
        parse_dpomdp(text, "bad.dpomdp")
    message = str(info.value)
    assert message.startswith(f"bad.dpomdp:{line}: "), message
    assert problem in message
    assert "\n" not in message
    assert isinstance(info.value, ShapeformError)


def test_missing_file_is_a_user_error(tmp_path):
    with pytest.raises(DpomdpError, match="cannot read"):
        read_dpomdp(tmp_path / "nope.dpomdp")


def test_writer_replaces_atomically(tmp_path):
    path = tmp_path / "m.dpomdp"
    path.write_text("old")
    write_dpomdp(dectiger(), path)
    assert path.read_text().startswith("#")
    assert [p.name for p in tmp_path.iterdir()] == ["m.dpomdp"]
