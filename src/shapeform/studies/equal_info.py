"""Section V-C at equal information: a memoryless policy whose first action does not see
the start state, as the Dec-POMDP planners' first action does not.

The simulator's memoryless policy observes its start state at ``t = 0``
(``decpomdp.planners.memoryless.memoryless_value``); a Dec-POMDP policy acts before any
observation. ``blind_start_value`` gives the policy the planners' information at ``t = 0``:
each agent draws its first action from its policy averaged over the start distribution's
observations (what it would do knowing only the start distribution), independently of the
others; from ``t = 1`` on it acts on its observations as always. The value is exact (the
state distribution pushed forward), like the planners'.
"""

from __future__ import annotations

import numpy as np

from shapeform.decpomdp.model import DecPOMDP
from shapeform.decpomdp.planners.memoryless import _joint_action_probs, _local_policies
from shapeform.errors import ShapeformError


def blind_start_value(model: DecPOMDP, probs: np.ndarray, horizon: int) -> float:
    """Exact ``sum_t gamma**t E[R(s_t, a_t)]`` over ``horizon`` steps of the memoryless
    policy ``probs[agent, obs, action]`` whose first joint action is the product of the
    agents' start-averaged action distributions. Needs observations that are a function
    of the state (the shape-formation model)."""
    state_obs = model.state_observations
    if state_obs is None:
        raise ShapeformError("blind_start_value needs observations that are a function of "
                             "the state")
    gamma = model.discount
    local = _local_policies(model, probs)
    start = model.start.astype(np.float64)
    first = [start @ local[i][state_obs[:, i]] for i in range(model.n_agents)]
    p0 = np.ones(1)
    for q in first:
        p0 = np.outer(p0, q).reshape(-1)
    pja_s = _joint_action_probs(local)[model.joint_observation(state_obs)]   # (S, JA)
    t_ja, t_s, t_next, t_p = model.trans
    d = start
    value = 0.0
    for t in range(horizon):
        act = np.broadcast_to(p0, pja_s.shape) if t == 0 else pja_s
        value += gamma**t * float(np.sum(d[:, None] * act * model.reward.T))
        if t < horizon - 1:
            w = d[t_s] * act[t_s, t_ja] * t_p
            d = np.bincount(t_next, weights=w, minlength=model.n_states)
    return value
