"""Every top-level kernel, compiled, gives what its own source gives run as plain Python
(``NUMBA_DISABLE_JIT=1``, in a subprocess), on seeded runs: the check that numba's typed
arithmetic (the uint64 stream, the int8 grid, the float draws) means what the code says.

This is the twin of the kernels that are not a second derivation (``kernels.vector``'s
per-instance loops, the GPOMDP block folding, the start draws): the code itself, interpreted.
The independent readings of the contract are in ``shapeform.reference`` (see
docs/architecture.md, "Twins").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.integration


def fingerprints() -> dict:
    """Seeded results of every top-level kernel, as JSON-ready lists."""
    from shapeform import kernels
    from shapeform.kernels import gpomdp, hql, vector
    from shapeform.learn.gpomdp import chain_buffers
    from shapeform.perturbations import Perturbations
    from shapeform.policy import cumulative, softmax
    from shapeform.task import N_ACTIONS, N_OBS, make_task, make_world_set_task
    from shapeform.world import load_shape, load_world

    out: dict = {}
    rng = np.random.default_rng(5)
    one = make_task(load_world("4x4"), load_shape("line2"), symmetric=True)
    sets = make_world_set_task([load_world("4x4"), load_world("3x3")], load_shape("line2"))
    noisy = sets.perturbed(Perturbations(slip=0.2, sensor_miss=0.2, sensor_ghost=0.1,
                                         wall_miss=0.1, activation=0.8, stall=0.1,
                                         stall_steps=3))
    for name, task in (("one", one), ("set", sets), ("noisy", noisy)):
        n = task.n_agents
        cum = cumulative(softmax(rng.normal(0, 2, size=(n, N_OBS, N_ACTIONS))))
        steps, finals = np.zeros(6, np.int64), np.zeros((6, n), np.int64)
        state = np.array([11], np.uint64)
        noise = task.perturbations.kernel()
        kernels.steps_to_goal(task.kernel(), cum, False, 6, 50, state, steps, finals, noise)
        out[f"{name} steps_to_goal"] = [steps.tolist(), finals.tolist(), int(state[0])]
        slack = 1 if name == "one" else 0
        cells, rewards = np.zeros((150, n), np.int64), np.zeros(150, np.int8)
        state = np.array([12], np.uint64)
        goals = kernels.continuing_run(task.kernel(), cum, False, 150,
                                       kernels.Training(9, 1, slack, 0, noise), state, cells,
                                       rewards)
        out[f"{name} continuing_run"] = [int(goals), cells.tolist(), rewards.tolist(),
                                         int(state[0])]
        frames, drawn = np.zeros((41, n), np.int64), np.zeros((40, n), np.int64)
        t = kernels.record_episode(task.kernel(), cum, False, 40, np.array([13], np.uint64),
                                   frames, drawn, noise)
        out[f"{name} record_episode"] = [frames[: int(t) + 1].tolist(),
                                         drawn[: int(t)].tolist()]
        counts = np.zeros((n, N_OBS * N_ACTIONS))
        direction = rng.normal(size=(n, N_OBS, N_ACTIONS))
        probs = softmax(rng.normal(size=(n, N_OBS, N_ACTIONS)))
        sums = np.zeros(4)
        goals = gpomdp.gpomdp_counts(
            task.kernel(), cum, 300, kernels.Training(0, 0, 0, 0, noise), 0.8, 64,
            np.array([14], np.uint64), counts,
            (direction.reshape(n, -1), (probs * direction).sum(axis=-1), sums),
            chain_buffers(task, 0.8, 300))
        out[f"{name} gpomdp_counts"] = [int(goals), np.flatnonzero(counts).tolist(),
                                        counts[counts != 0].tolist(), sums.tolist()]
        q = np.zeros((n, N_OBS, N_ACTIONS))
        grid, pos, free = task.grid0.copy(), np.full(n, -1, np.int64), task.free_idx.copy()
        goals = hql.hysteretic_q(task.kernel(free), q, 300, 7, 1,
                                 hql.HqlParams(0.1, 0.01, 0.9, 0.2, False, False),
                                 (grid, pos, np.zeros(1, np.int64), np.array([15], np.uint64),
                                  np.zeros(n, np.int64)),
                                 (np.zeros(n, np.int64), np.zeros(n, np.int64)), noise)
        out[f"{name} hysteretic_q"] = [int(goals), np.flatnonzero(q).tolist(),
                                       q[q != 0].tolist(), pos.tolist(), free.tolist()]
    for name, task in (("one", one), ("noisy", one.perturbed(noisy.perturbations))):
        g, n = 3, task.n_agents
        instances = vector.InstanceArrays(
            np.tile(task.grid0, (g, 1)), np.full((g, n), -1, np.int64),
            np.tile(task.free_idx, (g, 1)), np.array([1, 2, 3], np.uint64),
            np.zeros(g, np.bool_), np.zeros(g, np.int64), np.zeros(g, np.int64),
            np.zeros((g, n), np.int64))
        obs = np.zeros((g, n), np.int64)
        noise = tuple(task.perturbations.kernel())
        vector.reset_instances(vector.plain_task(task.kernel()), tuple(instances), obs, noise)
        seen = [obs.tolist()]
        for k in range(40):
            actions = rng.integers(0, 5, size=(g, n))
            step = vector.StepOut(obs, np.zeros(g), np.zeros(g, np.bool_), np.zeros(g, np.bool_),
                                  np.zeros((g, n), np.int64))
            ended = vector.step_instances(vector.plain_task(task.kernel()), tuple(instances),
                                          actions, 6, tuple(step), noise)
            seen.append([int(ended)] + [a.tolist() for a in step] + [instances.pos.tolist()])
        out[f"{name} vector step_instances"] = seen + [instances.goal_starts.tolist()]
    for name, task in (("one", one), ("set", sets), ("noisy", noisy)):
        out[f"{name} lockstep"] = lockstep_run(task, rng)
    out["continuous_episodes"] = continuous_run(one, rng)
    return out


def continuous_run(task, rng: np.random.Generator) -> list:
    """``kernels.continuous``: four noisy episodes and the first one's positions."""
    from shapeform.kernels import continuous
    from shapeform.policy import cumulative, softmax
    from shapeform.task import N_ACTIONS, N_OBS

    n = task.n_agents
    cum = cumulative(softmax(rng.normal(0, 2, size=(n, N_OBS, N_ACTIONS))))
    out, trace = np.zeros((4, 4), np.int64), np.zeros((60, n, 2))
    state = np.array([16], np.uint64)
    censored = continuous.continuous_episodes(
        task.kernel(), cum, False, continuous.motion(0.3, 2.0, 0.25, 0.3, 10, 20), 4, state,
        out, trace)
    return [int(censored), out.tolist(), trace.tolist(), int(state[0])]


def lockstep_run(task, rng: np.random.Generator) -> list:
    """``kernels.lockstep``: three blocks of 5 episodes stepped side by side to the end."""
    from shapeform.kernels import lockstep

    g, n = 3, task.n_agents
    slots = lockstep.Slots(np.tile(task.grid0, (g, 1)), np.full((g, n), -1, np.int64),
                           np.tile(task.free_idx, (g, 1)), np.array([4, 5, 6], np.uint64),
                           np.zeros(g, np.int64), np.zeros(g, np.int64),
                           np.full(g, 5, np.int64), np.zeros(g, np.bool_),
                           np.zeros((g, 5), np.int64), np.zeros((g, n), np.int64))
    obs, draws = np.zeros((g, n), np.int64), np.zeros((g, n))
    perturb = tuple(task.perturbations.kernel())
    lockstep.start_slots(tuple(task.kernel()), tuple(slots), obs)
    seen = [obs.tolist()]
    while slots.active.any():
        lockstep.draw_uniforms(tuple(task.kernel()), tuple(slots), draws, obs, perturb)
        actions = (draws * 5).astype(np.int64) if rng.random() < 0.5 \
            else rng.integers(0, 5, size=(g, n))
        recorded = lockstep.advance(tuple(task.kernel()), tuple(slots), actions, 12, obs,
                                    perturb)
        seen.append([int(recorded), obs.tolist(), draws.tolist()])
    return seen + [slots.results.tolist(), slots.states.tolist(), slots.frozen.tolist()]


def test_kernels_compiled_equal_their_source_interpreted():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    run = subprocess.run([sys.executable, "-W", "ignore", __file__], env=env, check=True,
                         capture_output=True, text=True)
    interpreted = json.loads(run.stdout)
    compiled = json.loads(json.dumps(fingerprints()))
    assert interpreted.keys() == compiled.keys()
    for key in compiled:
        assert interpreted[key] == compiled[key], key


if __name__ == "__main__":
    print(json.dumps(fingerprints()))
