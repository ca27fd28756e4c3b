"""The command line as a user types it; every bad input of SEMANTICS.md is refused with one
line naming the file and the problem, exit status 2, no traceback."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest

from shapeform.cli import main
from shapeform.errors import ShapeformError
from shapeform.policy import Policy, save_policy


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shapeform.cli", *args], capture_output=True,
                          text=True, timeout=300, check=False)


def test_eval_json_prints_one_object_with_the_statistics(capsys):
    result = run("eval", "--shape", "line2", "--world", "5x5", "--episodes", "500", "--seed",
                 "1", "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    for key in ("mean", "median", "std", "sem", "p90", "max", "episodes", "censored",
                "seconds"):
        assert key in data
    assert data["episodes"] == 500 and 15 < data["mean"] < 40
    # the same seed in another process (this one): the same episodes
    assert main(["eval", "--shape", "line2", "--world", "5x5", "--episodes", "500",
                 "--seed", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mean"] == data["mean"]


def test_eval_human_output_and_policy_file(tmp_path, capsys):
    save_policy(tmp_path / "p.npz", Policy(theta=np.ones((4, 3**8, 5))))
    assert main(["eval", "--shape", "square4", "--world", "corner-block:br", "--policy",
                 str(tmp_path / "p.npz"), "--episodes", "20"]) == 0
    out = capsys.readouterr().out
    assert "steps to goal over 20 episodes" in out and "censored 0" in out


def test_eval_plays_a_shared_table_with_the_group_of_another_shape(tmp_path, capsys):
    """A single shared table (here one trained for 25 agents, as the one table for every
    square is) plays ``--shape``'s group of any size, and gives that group's numbers: the
    same as the same table written for two agents; tables of their own are refused."""
    table = np.random.default_rng(3).normal(size=(1, 3**8, 5))
    save_policy(tmp_path / "many.npz", Policy(theta=table, agents=25))
    save_policy(tmp_path / "two.npz", Policy(theta=table, agents=2))
    means = []
    for name in ("many", "two"):
        assert main(["eval", "--policy", str(tmp_path / f"{name}.npz"), "--shape", "line2",
                     "--world", "5x5", "--episodes", "50", "--seed", "4", "--json"]) == 0
        means.append(json.loads(capsys.readouterr().out)["mean"])
    assert means[0] == means[1]
    own = np.random.default_rng(5).normal(size=(4, 3**8, 5))
    save_policy(tmp_path / "own.npz", Policy(theta=own))
    assert main(["eval", "--policy", str(tmp_path / "own.npz"), "--shape", "line2",
                 "--world", "5x5", "--episodes", "5"]) == 2
    assert "4 agents but shape line2 needs 2" in capsys.readouterr().err


def test_show_prints_frames_until_the_shape_forms(capsys):
    assert main(["show", "--shape", "line2", "--world", "3x3", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("t = 0\n") and "shape formed after" in out


def test_shapes_and_worlds_list_the_builtins(capsys):
    assert main(["shapes"]) == 0 and main(["worlds"]) == 0
    out = capsys.readouterr().out
    for name in ("line2", "ring8", "corner-block", "horizontal-wall", "###.###"):
        assert name in out


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


BAD_WORLDS = {
    "ragged": ("..\n...\n", "ragged rows"),
    "unknown": (".a.\n", "unknown character"),
    "empty": ("\n; nothing\n", "empty"),
    "disconnected": ("..#..\n..#..\n", "not connected"),
    "tiny": (".\n", "smaller than 2x1"),
}


@pytest.mark.parametrize("case", list(BAD_WORLDS))
def test_bad_world_files_are_refused(tmp_path, capsys, case):
    text, problem = BAD_WORLDS[case]
    path = write(tmp_path, f"{case}.txt", text)
    assert main(["eval", "--shape", "line2", "--world", path, "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and path in err and problem in err


@pytest.mark.parametrize("text, problem", [("o.\no?\n", "unknown character"), ("", "empty"),
                                           ("...", "no cell")])
def test_bad_shape_files_are_refused(tmp_path, capsys, text, problem):
    path = write(tmp_path, "shape.txt", text)
    assert main(["eval", "--shape", path, "--world", "5x5", "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and path in err and problem in err


def test_unplayable_tasks_are_refused(tmp_path, capsys):
    assert main(["eval", "--shape", "square4", "--world", "5x1"]) == 2
    assert "does not fit anywhere" in capsys.readouterr().err
    path = write(tmp_path, "w.txt", "..#\n###\n")
    assert main(["eval", "--shape", "line4", "--world", path]) == 2
    err = capsys.readouterr().err
    assert "4 agents do not fit in the 2 free cells" in err and path in err


def test_bad_policy_files_are_refused_and_left_intact(tmp_path, capsys):
    wrong = tmp_path / "wrong.npz"  # three tables of their own (a shared one would play)
    save_policy(wrong, Policy(theta=np.random.default_rng(0).normal(size=(3, 3**8, 5))))
    before = wrong.read_bytes()
    assert main(["eval", "--shape", "line2", "--world", "5x5", "--policy", str(wrong)]) == 2
    err = capsys.readouterr().err
    assert str(wrong) in err and "3 agents but shape line2 needs 2" in err
    assert wrong.read_bytes() == before
    codes = tmp_path / "codes.npz"
    np.savez(codes, format=np.array("shapeform-policy"), version=np.array(1),
             theta=np.ones((2, 49, 5)), kind=np.array("softmax"))
    assert main(["eval", "--shape", "line2", "--world", "5x5", "--policy", str(codes)]) == 2
    err = capsys.readouterr().err
    assert str(codes) in err and "expected agents x 6561 x 5" in err
    foreign = write(tmp_path, "foreign.npz", "hello")
    assert main(["eval", "--shape", "line2", "--world", "5x5", "--policy", foreign]) == 2
    assert "not a shapeform policy file" in capsys.readouterr().err


BAD_ARGUMENTS = [
    ["eval", "--shape", "line2", "--world", "/no/such/world.txt"],
    ["eval", "--shape", "line2", "--world", "5x5", "--episodes", "-3"],
    ["eval", "--shape", "line2"],
    ["eval", "--shape", "line2", "--world", "corner-block:zz"],
]


def test_bad_arguments_from_a_real_process_give_one_line_and_status_2():
    result = run(*BAD_ARGUMENTS[0])        # the entry point's exit status, in a process
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1, result.stderr
    assert "Traceback" not in result.stderr and result.stdout == ""


@pytest.mark.parametrize("args", BAD_ARGUMENTS)
def test_bad_arguments_give_one_line_and_status_2(args, capsys):
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1, err
    assert "Traceback" not in err and out == ""


def test_eval_takes_shape_and_world_from_a_policy_file(tmp_path, capsys):
    from shapeform.policy import task_metadata, uniform_policy
    from shapeform.task import make_task
    from shapeform.world import load_shape, load_world

    task = make_task(load_world("corner-block:br"), load_shape("square4"))
    save_policy(tmp_path / "p.npz", uniform_policy(task))
    assert task_metadata(task)["world_name"] == "corner-block:br"
    assert main(["eval", "--policy", str(tmp_path / "p.npz"), "--episodes", "20",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["shape"], data["world"], data["episodes"]) == ("square4", "corner-block:br",
                                                                20)
    assert main(["eval", "--policy", str(tmp_path / "p.npz"), "--world", "7x7",
                 "--episodes", "20"]) == 0
    assert "square4 in 7x7" in capsys.readouterr().out
    assert main(["eval", "--shape", "line2", "--episodes", "5"]) == 2
    assert "--policy random needs --shape and --world" in capsys.readouterr().err


def test_a_flag_a_set_item_and_a_file_value_take_one_coercion_path(capsys):
    """``--iterations``, ``--set iterations=...`` and a file's ``iterations`` are read by
    ``learn.config.coerce``: the same values and the same refusal."""
    from shapeform.cli.study import parse_set
    from shapeform.cli.train import add_config_flags
    from shapeform.learn.config import TrainConfig, coerce

    parser = argparse.ArgumentParser()
    add_config_flags(parser)
    args = parser.parse_args(["--iterations", "12", "--beta", "0.5", "--seed", "7"])
    assert (args.iterations, args.beta, args.seed) == (12, 0.5, 7)
    assert parse_set(["iterations=12", "beta=0.5", "crn=no", "shape=ring8"]) == \
        {"iterations": 12, "beta": 0.5, "crn": False, "shape": "ring8"}
    assert TrainConfig.from_flat({"iterations": "12"}).iterations == 12
    problem = "iterations: '1e3' is not a whole number"
    with pytest.raises(ShapeformError, match=problem):
        coerce("iterations", "1e3", text=True)
    with pytest.raises(ShapeformError, match=f"--set {problem}"):
        parse_set(["iterations=1e3"])
    with pytest.raises(ShapeformError, match=problem):
        TrainConfig.from_flat({"iterations": "1e3"})
    with pytest.raises(SystemExit):
        parser.parse_args(["--iterations", "1e3"])
    assert problem in capsys.readouterr().err
    with pytest.raises(ShapeformError, match="crn: 'no' is not true or false"):
        TrainConfig.from_flat({"crn": "no"})      # words are the command line's only
