"""`shapeform dpomdp ...` and `shapeform study modelbased`, run as a user types them."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from shapeform.cli import main
from shapeform.decpomdp.dpomdp_file import read_dpomdp, write_dpomdp
from shapeform.decpomdp.model import dectiger
from shapeform.decpomdp.planners import memoryless_value


@pytest.fixture
def tiger_file(tmp_path):
    path = tmp_path / "tiger.dpomdp"
    write_dpomdp(dectiger(), path)
    return path


def test_export_writes_the_model(tmp_path, capsys):
    out = tmp_path / "line2.dpomdp"
    assert main(["dpomdp", "export", "--shape", "line2", "--world", "3x3", "--out", str(out)]) == 0
    assert "72 states, 25 joint actions, 1800 transitions" in capsys.readouterr().out
    model = read_dpomdp(out)
    assert model.n_states == 72 and model.observation_codes is not None


def test_solve_json(tiger_file, capsys):
    assert main(["dpomdp", "solve", str(tiger_file), "--solver", "brute", "--horizon", "3",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["value"] == pytest.approx(5.1908125)
    assert data["solver"] == "brute" and data["horizon"] == 3 and data["finished"]
    assert data["seconds"] >= 0


def test_solve_text_and_time_limit(tmp_path, capsys):
    out = tmp_path / "line2.dpomdp"
    main(["dpomdp", "export", "--shape", "line2", "--world", "3x3", "--out", str(out)])
    capsys.readouterr()
    assert main(["dpomdp", "solve", str(out), "--solver", "diceps", "--horizon", "4",
                 "--time-limit", "0.5", "--seed", "3"]) == 0
    assert "did not finish" in capsys.readouterr().out


def test_value_of_a_policy_file(tmp_path, capsys):
    from shapeform.policy import Policy, save_policy

    out = tmp_path / "line2.dpomdp"
    main(["dpomdp", "export", "--shape", "line2", "--world", "3x3", "--out", str(out)])
    theta = np.random.default_rng(0).normal(size=(2, 6561, 5))
    save_policy(tmp_path / "p.npz", Policy(theta=theta, method="test", shape_name="line2",
                                           world_name="3x3"))
    capsys.readouterr()
    assert main(["dpomdp", "value", str(out), "--policy", str(tmp_path / "p.npz"),
                 "--horizon", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    model = read_dpomdp(out)
    probs = np.exp(theta) / np.exp(theta).sum(axis=2, keepdims=True)
    assert data["value"] == pytest.approx(memoryless_value(model, probs, 3))


@pytest.mark.parametrize("argv, message", [
    (["dpomdp", "solve", "missing.dpomdp", "--solver", "brute", "--horizon", "2"],
     "cannot read"),
    (["dpomdp", "export", "--shape", "line2", "--world", "nowhere", "--out", "x.dpomdp"],
     "nowhere"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_value_refuses_a_model_without_codes(tiger_file, tmp_path, capsys):
    from shapeform.policy import Policy, save_policy

    save_policy(tmp_path / "p.npz", Policy(theta=np.ones((2, 6561, 5))))
    assert main(["dpomdp", "value", str(tiger_file), "--policy", str(tmp_path / "p.npz"),
                 "--horizon", "2"]) == 2
    assert "not simulator codes" in capsys.readouterr().err


def test_a_bad_file_names_its_line(tmp_path, capsys):
    bad = tmp_path / "bad.dpomdp"
    text = (tmp_path / "tiger.dpomdp")
    write_dpomdp(dectiger(), text)
    bad.write_text(text.read_text().replace("discount: 1.0", "discount: 2"))
    assert main(["dpomdp", "solve", str(bad), "--solver", "brute", "--horizon", "1"]) == 2
    assert f"{bad}:3: discount 2.0 is not in [0, 1]" in capsys.readouterr().err


def test_study_modelbased_smoke(tmp_path, capsys):
    out = tmp_path / "study"
    assert main(["study", "modelbased", "--out", str(out), "--time-limit", "0.3",
                 "--horizons", "1-2"]) == 0
    for name in ("modelbased.md", "modelbased.csv", "modelbased.png", "config.json"):
        assert (out / name).is_file()
    rows = list(csv.DictReader((out / "modelbased.csv").open()))
    assert {r["world"] for r in rows} == {"3x3", "5x5"}
    assert {r["method"] for r in rows} == {"brute", "jesp", "diceps", "gmaa-am", "gmaa-ice",
                                           "policy"}
    brute_h1 = [r for r in rows if r["method"] == "brute" and r["horizon"] == "1"]
    assert all(r["status"] == "finished" for r in brute_h1)
    assert "uniform random policy" in (out / "modelbased.md").read_text()
