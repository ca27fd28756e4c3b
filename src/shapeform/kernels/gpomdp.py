"""The all-agents GPOMDP estimate (paper eq. 5-6), compiled with numba.

The policy is fixed during one estimate, so agent ``i``'s score at a visit depends only on
its ``(y, u)``: ``g = e_u - mu_i(y)`` in row ``y`` (eq. 5). Writing
``F(t) = sum_{tau >= t} beta^(tau - t) r_tau`` for the discounted future reward of step
``t``, the GPOMDP estimate of ALGORITHMS.md section 1 is

    Delta_i = (1/T) sum_t r_t z_t = (1/T) sum_t F(t) g_i(t).

So a backward pass over the recorded run adds ``F(t)`` to the *count* ``C_i[y_t, u_t]``
(O(n) work per step, whatever the size of the table), and only the final combine
``Delta_i[y, u'] = (C_i[y, u'] - mu_i(u'|y) sum_u C_i[y, u]) / T`` touches the table.

The run is simulated in blocks of ``block`` steps (two buffers of ``block x n`` int32, the
caller's).
When block ``k`` is folded in, ``F`` at the first step of block ``k+1`` is computed from
block ``k+1``'s rewards only: rewards further ahead reach block ``k`` discounted by at least
``beta^block``, which the caller makes smaller than rounding (``block_length``).

Random draws: exactly those of ``kernels.simulator.continuing_run`` (a training start, one
draw per agent per step, a fresh training start after every rewarded step), so the twin in
``shapeform.reference.gpomdp`` replays the same trajectory.

With a direction ``d`` (``n_dir > 0`` tables of ``N_OBS * 5``), the kernel also sums the
per-step terms of ``p = Delta . d`` into ``n_batches`` consecutive batches of the run
(batch means give the standard error of the line search's sign test):
``x_t = F(t) sum_i (d_i[y, u] - sum_u' mu_i(u'|y) d_i[y, u'])``, with ``dmean`` the
inner sum per row.
"""

from __future__ import annotations

from numba import njit

from shapeform.kernels.simulator import training_steps, training_walk


@njit(cache=True)
def _fold_block(cells, rewards, m, f_next, beta, t0, n_steps, counts, direction):
    """Backward pass over the first ``m`` recorded steps of a block; ``f_next`` is ``F`` at
    the step after the block. Adds ``F(t)`` to ``counts[i, 5y+u]`` (and, with a direction
    ``(dvec, dmean, batch_sums)`` of ``n_dir > 0`` tables, its terms to ``batch_sums``; one
    table is shared by all agents)."""
    dvec, dmean, batch_sums = direction
    n_dir = dvec.shape[0]
    shared = n_dir == 1
    n_agents = cells.shape[1]
    n_batches = batch_sums.shape[0]
    f = f_next
    for t in range(m - 1, -1, -1):
        f = rewards[t] + beta * f
        if f == 0.0:
            continue
        for i in range(n_agents):
            counts[i, cells[t, i]] += f
        if n_dir > 0:
            x = 0.0
            for i in range(n_agents):
                tab = 0 if shared else i
                c = cells[t, i]
                x += dvec[tab, c] - dmean[tab, c // 5]
            b = ((t0 + t) * n_batches) // n_steps
            batch_sums[b] += f * x
    return f


@njit(cache=True)
def _discounted_start(rewards, m, beta):
    """``F`` at the first step of a block from that block's own rewards."""
    f = 0.0
    for t in range(m - 1, -1, -1):
        f = rewards[t] + beta * f
    return f


@njit(cache=True)
def gpomdp_counts(task, cum, n_steps, training, beta, block, state, counts, direction,
                  scratch):
    """Simulate the continuing training run of ``n_steps`` steps on ``task`` (a
    ``rules.KernelTask``) with policy ``cum`` (one table per agent, or one shared table)
    and add ``F(t)`` to ``counts[i, 5*y_t + u_t]`` (float64[n_agents, N_OBS*5], zeroed by
    the caller). ``training``: the run's options (a ``rules.Training``, as
    ``simulator.continuing_run``). ``direction``: ``(dvec, dmean, batch_sums)``, see the
    module docstring (``dvec`` with 0 rows for no direction). ``scratch``:
    ``(cells_buf, rew_buf)``, int32[2, R, n_agents] and int8[2, R] with
    ``R >= min(block, n_steps)``, the two block buffers, any content: the caller's, so
    that the chains of an estimate reuse them.
    Returns the number of rewarded steps.
    """
    cells_buf, rew_buf = scratch
    walk = training_walk(task, task.goal_offsets.shape[1], training[1], state)
    cur_cells = cells_buf[0]    # every row is written before it is read
    cur_rew = rew_buf[0]
    prev_cells = cells_buf[1]
    prev_rew = rew_buf[1]
    goals = 0
    since = 0
    done = 0
    prev_m = 0
    prev_t0 = 0
    while done < n_steps:
        m = min(block, n_steps - done)
        rewarded, since = training_steps(task, walk, since, cum, False, training, state, m,
                                         cur_cells, cur_rew)
        goals += rewarded
        if prev_m > 0:
            f_next = _discounted_start(cur_rew, m, beta)
            _fold_block(prev_cells, prev_rew, prev_m, f_next, beta, prev_t0, n_steps, counts,
                        direction)
        prev_cells, cur_cells = cur_cells, prev_cells
        prev_rew, cur_rew = cur_rew, prev_rew
        prev_m = m
        prev_t0 = done
        done += m
    if prev_m > 0:
        _fold_block(prev_cells, prev_rew, prev_m, 0.0, beta, prev_t0, n_steps, counts,
                    direction)
    return goals


@njit(cache=True)
def combine(counts, probs, shared, n_steps, grad):
    """``grad[k, y, u'] = (C[y, u'] - mu_k(u'|y) sum_u C[y, u]) / T`` for the rows that were
    visited, with ``k`` the agent's table (``grad`` zeroed by the caller; shared: all agents
    add into table 0, the sum of their gradients)."""
    n_agents = counts.shape[0]
    n_obs = probs.shape[1]
    inv = 1.0 / n_steps
    for i in range(n_agents):
        k = 0 if shared else i
        for y in range(n_obs):
            total = 0.0
            for u in range(5):
                total += counts[i, 5 * y + u]
            if total == 0.0:
                continue
            for u in range(5):
                grad[k, y, u] += (counts[i, 5 * y + u] - probs[k, y, u] * total) * inv
