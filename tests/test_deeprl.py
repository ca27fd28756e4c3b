"""The deep-RL recipes' conversions (issue 25): with the deep-RL venv (``make deeprl-venv``,
``.venv/deeprl``, or ``SHAPEFORM_DEEPRL_PYTHON``), SuperSuit into Stable-Baselines3 and a
few PPO steps, the SB3 and PufferLib adapters, in that venv's python
(``tests/deeprl_check.py``); without it, the same conversion as SuperSuit makes it (copies
by pickling, the agents side by side, restart when the episode ends), driven by a stub
policy, checked for what the libraries rely on."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
from pathlib import Path

import numpy as np
import pytest

from shapeform.env import ShapeFormationEnv
from shapeform.env.observation import ONEHOTS
from shapeform.evaluate import evaluate_policy

ROOT = Path(__file__).resolve().parents[1]
DEEPRL_PYTHON = Path(os.environ.get("SHAPEFORM_DEEPRL_PYTHON",
                                    ROOT / ".venv" / "deeprl" / "bin" / "python"))
WAIT = 4


@pytest.mark.skipif(not DEEPRL_PYTHON.exists(), reason="no deep-RL venv (make deeprl-venv)")
def test_supersuit_sb3_and_pufferlib_take_the_environment_in_the_deeprl_venv():
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    run = subprocess.run([str(DEEPRL_PYTHON), "-W", "ignore", str(ROOT / "tests" /
                                                                   "deeprl_check.py")],
                         check=False, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    facts = json.loads(run.stdout.strip().splitlines()[-1])
    assert facts["obs"] == [6, 24] and facts["dtype"] == "float32"
    assert facts["distinct_copies"] == 3  # SuperSuit's copies, seeded by the constructor
    assert facts["truncated"] == [True] * 6  # every episode cut at max_cycles 4
    assert facts["ppo_steps"] == 48
    assert facts["seeded_runs_equal"] and facts["render_mode_warnings"] == 0
    assert facts["perturbations_reach_the_env"]
    assert facts["puffer_obs"] == [32, 24] and facts["puffer_ends"] > 0
    assert facts["episodes"] == 10


@pytest.mark.skipif(not DEEPRL_PYTHON.exists(), reason="no deep-RL venv (make deeprl-venv)")
def test_the_deeprl_benchmark_trains_and_measures_both_ppo_in_the_deeprl_venv(tmp_path):
    """``benchmarks/deeprl.py`` on a tiny budget with both PPO: each run's checkpoints,
    its best network and its table, the final evaluation and the Fig. 6 worlds."""
    env = dict(os.environ, PYTHONPATH=f"{ROOT / 'src'}{os.pathsep}{ROOT}")
    run = subprocess.run([str(DEEPRL_PYTHON), "-W", "ignore", "-m", "benchmarks", "deeprl",
                          "--tasks", "square4", "--methods", "ppo-puffer", "ppo-sb3",
                          "--seeds", "0", "--seconds", "2", "--at", "1", "2",
                          "--eval-episodes", "10", "--final-episodes", "10",
                          "--instances", "16", "--obstacles", "--out", str(tmp_path)],
                         check=False, env=env, cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    for method in ("ppo-puffer", "ppo-sb3"):
        folder = tmp_path / f"square4-{method}-seed0"
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["final_eval_episodes"] == 10 and summary["agent_steps"] > 0
        assert summary["wall_seconds"] >= 2.0
        assert (folder / "policy.npz").exists() and (folder / "best-network.npz").exists()
        assert f"| square4 | {method} |" in run.stdout
    assert "| corner-block |" in run.stdout


class StubConversion:
    """What ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1`` do with an
    environment, in a few lines: ``copies`` pickled copies, their agents side by side,
    each copy reset (without a seed) when its episode ends."""

    def __init__(self, env: ShapeFormationEnv, copies: int) -> None:
        self.envs = [pickle.loads(pickle.dumps(env)) for _ in range(copies)]
        self.n = len(env.possible_agents)

    def reset(self) -> np.ndarray:
        return np.concatenate([list(e.reset()[0].values()) for e in self.envs])

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[dict]]:
        obs, dones, infos = [], [], []
        for k, e in enumerate(self.envs):
            o, _, terms, truncs, info = e.step(dict(zip(e.possible_agents,
                                                        actions[k * self.n:(k + 1) * self.n])))
            if not e.agents:
                o, _ = e.reset()
            obs += list(o.values())
            dones += [terms[a] or truncs[a] for a in e.possible_agents]
            infos += [info[a] for a in e.possible_agents]
        return np.stack(obs), np.array(dones), infos


def test_the_conversion_with_a_stub_policy_gives_what_the_libraries_rely_on():
    def made() -> ShapeFormationEnv:
        return ShapeFormationEnv(shape="line2", world="5x5", observation="onehot", seed=1,
                                 max_cycles=6)

    env = made()
    space = env.observation_space("agent_0")
    vec = StubConversion(env, 3)
    obs = vec.reset()
    assert obs.shape == (6, 24) and obs.dtype == np.float32
    assert len({obs[2 * k:2 * k + 2].tobytes() for k in range(3)}) == 3  # distinct copies
    rng = np.random.default_rng(0)
    flags = []
    for _ in range(60):
        obs, dones, infos = vec.step(rng.integers(0, 5, 6))  # the stub policy
        assert all(space.contains(o) for o in obs)
        flags += [info["TimeLimit.truncated"] for info, d in zip(infos, dones) if d]
        assert all("TimeLimit.truncated" not in info for info, d in zip(infos, dones) if not d)
    assert True in flags and False in flags  # cut at max_cycles, and formed
    # the same seed, the same copies: the same starts
    assert np.array_equal(StubConversion(made(), 3).reset(), StubConversion(made(), 3).reset())


def test_a_stub_network_on_onehot_observations_is_measured_by_evaluate_policy():
    """A policy written against the onehot form (as a network sees it) is evaluated on
    the tables' starts: the same as its code twin."""
    env = ShapeFormationEnv(observation="onehot")
    powers = 3 ** np.arange(8)

    def network(obs: np.ndarray) -> np.ndarray:  # moves right unless the east cell is taken
        codes = obs.reshape(-1, 8, 3).argmax(-1) @ powers
        return np.where(ONEHOTS[codes][:, 3 * 3] == 1.0, 1, WAIT)

    def codes_policy(codes: np.ndarray) -> np.ndarray:
        return np.where((codes // 27) % 3 == 0, 1, WAIT)

    a = evaluate_policy(env.task, network, 300, seed=2, max_steps=50, observation="onehot")
    b = evaluate_policy(env.task, codes_policy, 300, seed=2, max_steps=50)
    assert a.as_dict() | {"seconds": 0} == b.as_dict() | {"seconds": 0}
    assert 0 < a.censored < 300
