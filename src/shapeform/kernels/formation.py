"""Where episodes end: the final positions of evaluation episodes, compiled with numba.

``final_positions`` is ``simulator.steps_to_goal`` that also keeps each episode's last
configuration. It draws the same numbers in the same order, so for the same random state
its step counts equal ``steps_to_goal``'s: a corner report and an evaluation with the same
seed describe the same episodes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shapeform.kernels.simulator import apply_actions, choose_actions, is_goal, random_start


@njit(cache=True)
def final_positions(grid0, free_idx, nbr, moves, goal_offsets, goal_info, wp, width, height,
                    cum, uniform, n_agents, episodes, max_steps, state, steps_out, pos_out):
    """Run ``episodes`` episodes from fresh random starts.

    ``steps_out[e]`` as in ``steps_to_goal`` (censored: ``-1 - max_steps``);
    ``pos_out[e]`` (int64[episodes, n]) the agents' padded cells when episode ``e`` ended,
    at its goal or at the cap. Returns the number of censored episodes.
    """
    grid = grid0.copy()
    pos = np.full(n_agents, -1, dtype=np.int64)
    obs = np.zeros(n_agents, dtype=np.int64)
    actions = np.zeros(n_agents, dtype=np.int64)
    censored = 0
    for e in range(episodes):
        random_start(grid, pos, free_idx, state)
        t = 0
        done = is_goal(grid, pos, goal_offsets, goal_info, wp, width, height)
        while not done and t < max_steps:
            choose_actions(grid, pos, nbr, cum, uniform, state, obs, actions)
            apply_actions(grid, pos, actions, moves)
            t += 1
            done = is_goal(grid, pos, goal_offsets, goal_info, wp, width, height)
        if done:
            steps_out[e] = t
        else:
            steps_out[e] = -1 - t
            censored += 1
        for i in range(n_agents):
            pos_out[e, i] = pos[i]
    return censored
