"""Presets tuned for one task each (issue 25), as flat settings: ``learn.config.PRESETS``
makes them ``TrainConfig`` values (``shapeform train --preset NAME``). Each is off by
default and measured on its own task only."""

from __future__ import annotations

CONTINUATION = {"anneal_start": 0.5, "anneal_rate": 0.1, "anneal_slow_from": 4.3,
                "anneal_slow_to": 5.3, "anneal_slow_rate": 0.01, "theta_range": 8.0,
                "restart_range": 4.2, "restart_patience": 30, "polish_range": 0.0}
"""Issue 25's learner for line2 in 5x5 (``docs/optimum/README.md``): the floor's range
widens from 0.5 to 8 (the defaults' polished range) by 0.1 an iteration, ten times slower
between 4.3 and 5.3, where line2's ascents leave the optimum's basin for one 1.8 % above
it; an ascent at range 8 that stalls (30 iterations) starts over from the first
ascent's point at range 4.2, before the basins part, with fresh streams, so that each
restart is another try at the crossing; no polish. Off by default: it changes every seeded
run, and it is measured on line2 in 5x5 only."""


WIDE_POLISH = {"polish_range": 12.0, "polish_again": True}
"""A learner tried for square4 in 7x7 (issue 25; ``docs/benchmarks.md``, "Deep-RL peers"):
the defaults, but the polished ascent's floor at range 12 instead of 8, and every later
ascent that stalls within restart_tol of the lowest unpolished stall polished too. PPO's
square4 tables lose to the floor: with every row lifted to within 5 of its largest entry
they take 8.44-8.59 steps, within 8 8.01-8.12, within 12 7.99-8.11, as they are 7.98-8.10
(``python -m benchmarks floor``, ``docs/deeprl/square4-floor-cost.txt``). The unpolished
ascents keep range 5, where the basins are found (range 8 from the start ended at 8.85).
Measured (``docs/deeprl/square4-ours-tried.txt``): with one chain an estimate, seed 0, 8.19
on Table I's 10,000 starts after 300 CPU s (Table I's group: 8.21); with the defaults' 32
chains, as ``benchmarks.deeprl.OURS_SETTINGS["square4"]`` ran it before the tied start, 8.04,
8.07 and 8.10 after 600 CPU s (seeds 0-2), so it does **not** beat PPO's mean (8.02), only
its worst seed (8.10); with 40 tied iterations (``learn.tied``, what the benchmark runs
now) 7.94, 7.98 and 7.99. Off by default: it changes every seeded run that polishes."""


PROJECTED = {"anneal_start": 0.5, "anneal_rate": 0.1, "theta_range": 8.0, "floor_mask": True,
             "restart_patience": 30, "polish_range": 0.0}
"""Issue 25's learner for line2 in 5x5 (``docs/optimum/README.md``, section 6): the floor's
range widens from 0.5 to 8 by 0.1 an iteration, and every line search moves along the
*projected* direction (``floor_mask``): the entries the floor holds are left out (a row's
largest entry that the direction would raise, an entry at the floor it would lower).
Without it those entries set the step's scale, so the rest of the table moves a little
each iteration and the ascent settles in a worse local optimum of each range (at range 4:
3.57 against 3.48 exactly), whose continuation ends in the basin 1.8 % above the optimum;
projected, the exact ascent from the same point reaches 3.48 at range 4 and the optimum at
range 8. An ascent that stalls (30 iterations without a 1 % gain) starts over from the
initial tables with fresh streams: another independent try. No polish. Off by default: it
changes every seeded run, and it is measured on line2 in 5x5 only."""


PROJECTED_FINALS = {**PROJECTED, "finalists": 4, "polish_after": 12, "polish_range": 16.0,
                    "final_trial": 15, "final_steps": 2_000_000, "final_growth": 1.05,
                    "select_by": "final"}
"""Issue 25's learner for line2 in 5x5 against PPO (``docs/benchmarks.md``, "Deep-RL
peers"): ``PROJECTED``'s ascents explore until 12 of them stalled, each at its floor of
range 8, whose optimum is 0.18 % above the best table known (range 16: bound 8 of
``exact --optimize``); then the finals (``learn.finals``): the 4 lowest stalls each
polished for 15 iterations at range 16 with estimates of 2 M steps, the best of them (one
long estimate each, common streams) held to the end with estimates 5 % longer an
iteration, and its latest iterate returned (``select_by final``). Off by default: measured
on line2 in 5x5 only."""
