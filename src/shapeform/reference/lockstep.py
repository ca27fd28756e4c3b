"""Plain-Python twin of ``shapeform.kernels.lockstep``: one evaluation block's episodes with
the actions chosen by a policy outside, on the contract's cells.

The block runs as ``reference.simulator.steps_to_goal`` runs it (the same starts, goal
test, cap and censoring), but before each step it draws one uniform per agent, in agent
order, and hands the observation codes and those draws to ``policy(codes, uniforms)``,
which returns the agents' actions. Under the task's perturbations each agent's code is its
reading (``reference.simulator.read``, drawn just before its uniform) and the actions are
carried out as ``executed`` says (``_Run.step``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from shapeform.reference.simulator import _Run
from shapeform.task import Task

Chooser = Callable[[list[int], list[float]], Sequence[int]]


def block_steps(task: Task, policy: Chooser, episodes: int, max_steps: int,
                state: int) -> list[int]:
    """The block's per-episode results, as ``kernels.lockstep`` records them (0 for a start
    that already is a goal, ``-1 - max_steps`` for a censored episode)."""
    run = _Run(task, state)
    out = []
    for _ in range(episodes):
        run.random_start()
        t = 0
        done = run.formed()
        while not done and t < max_steps:
            codes, uniforms = [], []
            for i in range(len(run.cells)):
                codes.append(run.read(i))
                uniforms.append(run.rng.uniform01())
            run.step(list(policy(codes, uniforms)))
            t += 1
            done = run.formed()
        out.append(t if done else -1 - t)
    return out
