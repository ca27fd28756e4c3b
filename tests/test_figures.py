"""The drawn figures (Figs. 1, 3, 4, 6, the learning curves, the studies' plots), the
recorded actions of an episode, and ``shapeform show --out`` animations."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from shapeform.cli import main
from shapeform.episode import record_episode
from shapeform.figures import episodes as figures
from shapeform.figures.curves import plot_learning_curves
from shapeform.policy import Policy, save_policy, task_metadata
from shapeform.reference import step
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

PNG, GIF = b"\x89PNG", b"GIF8"


@pytest.fixture(scope="module")
def task():
    return make_task(load_world("5x5"), load_shape("square4"))


def random_policy(task, seed=0, scale=2.0):
    theta = np.random.default_rng(seed).normal(0, scale, size=(task.n_agents, 3**8, 5))
    return Policy(theta=theta, method="gpomdp", **task_metadata(task))


@pytest.mark.parametrize("which", ["uniform", "tables", "shared"])
def test_recorded_actions_lead_from_each_frame_to_the_next(task, which):
    policy = {"uniform": None, "tables": random_policy(task)}.get(which)
    if which == "shared":
        one = random_policy(task, 3).theta[:1]
        policy = Policy(theta=np.repeat(one, task.n_agents, axis=0), **task_metadata(task))
    for seed in range(4):
        episode = record_episode(task, policy, seed, 40)
        assert episode.actions.shape == (episode.steps, task.n_agents)
        for t in range(episode.steps):
            assert step(task.world, episode.frame(t),
                        episode.actions[t].tolist()) == episode.frame(t + 1)


def test_a_deterministic_policy_records_its_own_actions(task):
    """Every row picks one action with probability ~1: the record must hold that action
    (waits and blocked moves included, which the frames alone cannot tell apart)."""
    rng = np.random.default_rng(5)
    choice = rng.integers(0, 5, size=(task.n_agents, 3**8))
    theta = np.zeros((task.n_agents, 3**8, 5))
    np.put_along_axis(theta, choice[..., None], 60.0, axis=-1)
    policy = Policy(theta=theta, **task_metadata(task))
    episode = record_episode(task, policy, 1, 30)
    codes = [figures.observe(task.world, episode.frame(t)) for t in range(episode.steps)]
    expected = [[choice[i, codes[t][i]] for i in range(task.n_agents)]
                for t in range(episode.steps)]
    assert episode.actions.tolist() == expected


def test_fig1_and_fig3_and_fig6_write_pngs(tmp_path, task):
    world = load_world("5x5")
    figures.fig1_formation(tmp_path / "fig1.png", world, load_shape("ring8"))
    counts, censored = figures.formation_counts(task, None, 20, 0, 50_000)
    assert sum(counts.values()) + censored == 20
    shares = figures.cell_shares(world, counts)
    assert np.isclose(shares.sum(), 4.0) and shares.max() <= 1.0
    figures.fig3_heatmaps(tmp_path / "fig3.png", [("a", world, counts), ("b", world, counts)])
    blocked = load_world("center-block")
    figures.fig6_worlds(tmp_path / "fig6.png", [
        ("group", [("empty", world, counts), ("none", blocked, Counter())])])
    for name in ("fig1", "fig3", "fig6"):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == PNG


def test_fig4_filmstrip_and_the_learning_curves(tmp_path, task):
    policy = random_policy(task, 2)
    episode = record_episode(task, policy, 0, 30)
    figures.fig4_filmstrip(tmp_path / "fig4.png", task, episode, max_frames=8)
    rows = [{"iteration": 1.0, "eval_steps_mean": 50.0}, {"iteration": 2.0,
                                                          "eval_steps_mean": 20.0}]
    plot_learning_curves([("square4", 900.0, rows)], tmp_path / "fig2.png")
    for name in ("fig4", "fig2"):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == PNG


def test_the_centre_placement_is_a_placement():
    world, shape = load_world("7x7"), load_shape("square4")
    cells = figures.centre_placement(world, shape)
    assert sorted(cells) == [(2, 2), (2, 3), (3, 2), (3, 3)]


def test_show_writes_an_animated_gif(tmp_path, task, capsys):
    path = tmp_path / "p.npz"
    save_policy(path, random_policy(task, 4))
    assert main(["show", "--policy", str(path), "--seed", "2", "--max-steps", "6",
                 "--out", str(tmp_path / "episode.gif")]) == 0
    assert "wrote" in capsys.readouterr().out
    from PIL import Image

    with Image.open(tmp_path / "episode.gif") as image:
        assert image.format == "GIF" and image.n_frames >= 2


def test_show_draws_the_recorded_actions_without_a_replay(tmp_path, task, monkeypatch):
    """The animation's arrows are the kernel's recorded actions: the plain-Python twin is
    not run to recover them."""
    from shapeform import reference

    def replay(*args, **kwargs):
        raise AssertionError("show --out replayed the episode")

    monkeypatch.setattr(reference, "record_episode", replay)
    assert main(["show", "--shape", "square4", "--world", "5x5", "--seed", "3",
                 "--max-steps", "5", "--out", str(tmp_path / "e.gif")]) == 0
    assert (tmp_path / "e.gif").read_bytes()[:4] == GIF


def test_show_refuses_other_suffixes_and_mp4_without_ffmpeg(tmp_path, monkeypatch, capsys):
    assert main(["show", "--shape", "line2", "--world", "5x5",
                 "--out", str(tmp_path / "x.png")]) == 2
    assert "gif or .mp4" in capsys.readouterr().err
    monkeypatch.setattr(figures.shutil, "which", lambda name: None)
    assert main(["show", "--shape", "line2", "--world", "5x5",
                 "--out", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs ffmpeg" in err
    assert not list(tmp_path.iterdir())
