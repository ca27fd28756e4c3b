"""The exact value of a memoryless stochastic policy (ALGORITHMS.md section 7).

A memoryless policy (what the policy-gradient learners learn) chooses each agent's action
from its current observation alone, ``probs[agent, obs, action]``. Its value over a finite
horizon is computed exactly by pushing a distribution forward: over states when the
model's observations are a function of the state (the shape-formation model), otherwise
over (state, last joint observation). This lets a learned policy be compared with a
planner's on the same model.
"""

from __future__ import annotations

import numpy as np

from shapeform.decpomdp.model import DecPOMDP
from shapeform.errors import ShapeformError


def memoryless_value(model: DecPOMDP, probs: np.ndarray, horizon: int, *,
                     discount: float | None = None,
                     initial_probs: np.ndarray | None = None) -> float:
    """Exact value of a memoryless stochastic policy over ``horizon`` steps.

    ``probs[agent, obs, action]``: each agent's action distribution given its current
    observation. ``obs`` runs over the model's observation indices, or over the simulator's
    codes (0..6560) when the model keeps ``observation_codes`` and ``probs.shape[1]`` is
    larger than the model's observation count.

    At ``t = 0`` each agent acts on its observation of the start state when the model's
    observations are a function of the state (the shape-formation model: as in the
    simulator); otherwise on ``initial_probs[agent, action]`` (default uniform). Then the
    distribution over (state, last joint observation) is pushed forward ``horizon`` steps:
    ``V = sum_t gamma**t E[R(s_t, a_t)]``.
    """
    gamma = model.discount if discount is None else float(discount)
    pja = _joint_action_probs(_local_policies(model, probs))
    state_obs = model.state_observations
    if state_obs is not None:
        return _value_observed_states(model, state_obs, pja, horizon, gamma)
    if initial_probs is None:
        initial_probs = np.stack([np.full(a, 1.0 / a) for a in model.n_actions])
    return _value_general(model, pja, initial_probs, horizon, gamma)


def _local_policies(model: DecPOMDP, probs: np.ndarray) -> list[np.ndarray]:
    """Each agent's ``(n_observations_i, n_actions_i)`` table, rows picked by simulator
    code when ``probs`` is indexed by code; raises :class:`ShapeformError` on a shape
    mismatch."""
    local = []
    for i in range(model.n_agents):
        p = np.asarray(probs[i], dtype=np.float64)
        if p.shape[0] != model.n_observations[i]:
            if model.observation_codes is None or p.shape[0] <= model.observation_codes[i].max():
                raise ShapeformError(
                    f"the policy has {p.shape[0]} observation rows for agent {i}; the model "
                    f"has {model.n_observations[i]} observations and no simulator codes")
            p = p[model.observation_codes[i]]
        if p.shape[1] != model.n_actions[i]:
            raise ShapeformError(f"the policy has {p.shape[1]} actions for agent {i}; the "
                                 f"model has {model.n_actions[i]}")
        local.append(p)
    return local


def _joint_action_probs(local: list[np.ndarray]) -> np.ndarray:
    """``P(ja | joint observation)``, shape ``(JO, JA)``: the product of the agents' own
    choices (last agent fastest)."""
    pja = np.ones((1, 1))
    for p in local:
        pja = (pja[:, None, :, None] * p[None, :, None, :]).reshape(
            pja.shape[0] * p.shape[0], pja.shape[1] * p.shape[1])
    return pja


def _value_observed_states(model: DecPOMDP, state_obs: np.ndarray, pja: np.ndarray,
                           horizon: int, gamma: float) -> float:
    """Observations are a function of the state (``state_obs[s, agent]``): push the state
    distribution forward."""
    t_ja, t_s, t_next, t_p = model.trans
    jo_of_state = model.joint_observation(state_obs)
    pja_s = pja[jo_of_state]                      # (S, JA)
    d = model.start.astype(np.float64)
    value = 0.0
    for t in range(horizon):
        value += gamma**t * float(np.sum(d[:, None] * pja_s * model.reward.T))
        if t < horizon - 1:
            w = d[t_s] * pja_s[t_s, t_ja] * t_p
            d = np.bincount(t_next, weights=w, minlength=model.n_states)
    return value


def _value_general(model: DecPOMDP, pja: np.ndarray, initial_probs: np.ndarray,
                   horizon: int, gamma: float) -> float:
    """Push the distribution over (state, last joint observation) forward; the first
    joint action from ``initial_probs``."""
    S = model.n_states
    p0 = np.ones(1)
    for i in range(model.n_agents):
        p0 = np.outer(p0, initial_probs[i]).reshape(-1)
    succ = model.successors
    row_of = np.repeat(np.arange(succ.ptr.size - 1), np.diff(succ.ptr))
    e_ja, e_s = np.divmod(row_of, S)
    e_jo = model.joint_observation(succ.obs)
    value = float(np.sum(model.start[:, None] * p0[None, :] * model.reward.T))
    # d[s, jo] after the first step:
    w = model.start[e_s] * p0[e_ja] * succ.prob
    d = np.zeros((S, model.n_joint_observations))
    np.add.at(d, (succ.next_state, e_jo), w)
    for t in range(1, horizon):
        # expected reward: sum_{s,jo} d[s,jo] sum_ja pja[jo,ja] R[ja,s]
        value += gamma**t * float(np.sum(d * (pja @ model.reward).T))
        if t < horizon - 1:
            ds = d @ pja                                  # (S, JA): P(s, ja)
            w = ds[e_s, e_ja] * succ.prob
            d = np.zeros_like(d)
            np.add.at(d, (succ.next_state, e_jo), w)
    return value
