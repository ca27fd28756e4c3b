"""Worlds and shapes: ASCII parsing, built-ins, validation (SEMANTICS.md)."""

from __future__ import annotations

import numpy as np
import pytest

from shapeform.errors import ShapeformError
from shapeform.world import (
    OBSTACLE_WORLDS,
    SHAPES,
    check_task,
    load_shape,
    load_world,
    parse_shape,
    parse_world,
    placements,
)


def test_named_shapes_have_the_papers_sizes():
    sizes = {name: load_shape(name).n for name in SHAPES}
    assert sizes == {"line2": 2, "square4": 4, "line4": 4, "plus5": 5, "ring8": 8}
    assert load_shape("plus5").cells == ((0, 1), (1, 0), (1, 1), (1, 2), (2, 1))
    assert (1, 1) not in load_shape("ring8").cells


def test_empty_world_is_w_columns_by_h_rows():
    world = load_world("4x2")
    assert (world.width, world.height) == (4, 2)
    assert not world.blocked.any()


def test_world_ascii_ignores_comments_and_blank_lines():
    world = parse_world("; a comment\n\n..#\n...\n")
    assert world.blocked.tolist() == [[False, False, True], [False, False, False]]


def test_shape_is_normalised_and_accepts_hash():
    assert parse_shape("...\n.##\n").cells == ((0, 0), (0, 1))


@pytest.mark.parametrize("name", list(OBSTACLE_WORLDS))
def test_obstacle_worlds_are_7x7_and_connected(name):
    world = load_world(name)
    assert (world.width, world.height) == (7, 7)
    assert world.blocked.sum() in (9, 6)


def test_corner_worlds_are_mirrored_to_each_corner():
    blocks = {c: load_world(f"corner-block:{c}").blocked for c in ("tl", "tr", "bl", "br")}
    assert blocks["tl"][0, 0] and blocks["tr"][0, 6] and blocks["bl"][6, 0] and blocks["br"][6, 6]
    assert np.array_equal(load_world("corner-block").blocked, blocks["tl"])
    assert load_world("near-corner-block:br").blocked[5, 5]
    assert not load_world("near-corner-block:br").blocked[6, 6]


@pytest.mark.parametrize(
    "text, problem",
    [
        ("..\n...", "ragged rows"),
        (".x.", "unknown character"),
        ("", "empty"),
        ("; only a comment", "empty"),
        (".", "smaller than 2x1"),
        (".#.", "not connected"),
        ("##", "no free cell"),
    ],
)
def test_bad_worlds_are_refused_with_the_problem(text, problem):
    with pytest.raises(ShapeformError, match=problem):
        parse_world(text, source="w.txt")


@pytest.mark.parametrize("text, problem", [("", "empty"), ("o?", "unknown character"),
                                           ("...", "no cell")])
def test_bad_shapes_are_refused_with_the_problem(text, problem):
    with pytest.raises(ShapeformError, match=problem):
        parse_shape(text, source="s.txt")


def test_tasks_that_cannot_be_played_are_refused():
    with pytest.raises(ShapeformError, match="do not fit"):
        check_task(load_world("2x2"), load_shape("plus5"))
    with pytest.raises(ShapeformError, match="does not fit anywhere"):
        check_task(load_world("4x1"), load_shape("square4"))
    with pytest.raises(ShapeformError, match="does not fit anywhere"):
        check_task(load_world("3x3"), load_shape("line4"))


def test_unknown_names_and_corners_are_refused():
    with pytest.raises(ShapeformError, match="no such file"):
        load_world("nowhere")
    with pytest.raises(ShapeformError, match="unknown corner"):
        load_world("corner-block:xx")
    with pytest.raises(ShapeformError, match="take a corner"):
        load_world("center-block:tl")
    with pytest.raises(ShapeformError, match="smaller than 2x1"):
        load_world("1x1")


def test_placements_count_translations_and_symmetries():
    world = load_world("5x5")
    assert len(placements(world, load_shape("line2"))) == 20
    assert len(placements(world, load_shape("line2"), symmetric=True)) == 40
    assert len(placements(world, load_shape("ring8"))) == 9
    assert len(placements(load_world("center-block"), load_shape("square4"))) == 36 - 16
