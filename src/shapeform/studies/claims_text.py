"""The claims the paper makes in its text beyond its figures' headline verdicts (issue 21),
and ``claims``: every claim of a reproduction, in the report's order.

Each claim is judged on measured numbers by the rule in its ``rule`` text, like those of
``studies.claims``.
"""

from __future__ import annotations

import math
from itertools import pairwise
from typing import Any

import numpy as np

from shapeform.learn import rundir
from shapeform.studies.claims import (
    FAILS,
    HOLDS,
    PARTLY,
    UNMEASURED,
    Claim,
    _mean,
    corner_claim,
    level_claims,
    modelbased_claims,
    table_claims,
)
from shapeform.studies.reporting import fmt
from shapeform.studies.roles import ROLE_SHARE
from shapeform.task import N_ACTIONS, N_OBS


def _history(folder: str) -> list[dict[str, float]]:
    return rundir.read_history(folder)


def gradient_claim(runs: list[dict[str, Any]], command: str) -> Claim:
    """V-A: no group reached a true maximum (every agent's gradient near zero): in every
    paper-preset run, the gradient norm of the last iterations stays within 100x of its
    largest, and no run met a convergence test."""
    ratios = []
    for r in runs:
        norms = [h["grad_norm"] for h in _history(r["folder"])
                 if math.isfinite(h.get("grad_norm", math.nan))]
        if len(norms) >= 2 and max(norms) > 0:
            ratios.append(min(norms[-5:]) / max(norms))
    verdict = UNMEASURED if not ratios else HOLDS if min(ratios) >= 0.01 else FAILS
    return Claim("VA-no-maximum", "V-A", "no group reached a true maximum (gradients never "
                 "near zero) [the paper preset]", "no group reached one",
                 (f"smallest gradient norm of the last 5 iterations / largest of the run: "
                  f"{min(ratios):.3g} to {max(ratios):.3g} over {len(ratios)} runs")
                 if ratios else "-", verdict,
                 "holds: in every Fig. 2 paper-preset run the last iterations' gradient norm "
                 "is at least 1 % of the run's largest (the paper sets no convergence test; "
                 "neither do these runs)", command)


def slow_tail_claim(runs: list[dict[str, Any]], command: str) -> Claim:
    """Fig. 2: improvement slows after a good policy: per shape, the median over seeds of
    the fall (in log10 steps) over the first third of the iterations is over 3x the fall
    over the last third."""
    parts, passed, tested = [], 0, 0
    for shape in dict.fromkeys(r["shape"] for r in runs):
        first, last = [], []
        for r in (r for r in runs if r["shape"] == shape):
            curve = [r["before_mean"], *r["curve"]]
            if len(curve) < 4 or not all(v > 0 and math.isfinite(v) for v in curve):
                continue
            n = len(curve) // 3
            first.append(math.log10(curve[0]) - math.log10(min(curve[:n + 1])))
            last.append(math.log10(min(curve[:-n])) - math.log10(min(curve)))
        if not first:
            continue
        tested += 1
        a, b = float(np.median(first)), float(np.median(last))
        passed += a > 3 * b
        parts.append(f"{shape}: first third {a:.2f}, last third {b:.2f} decades")
    verdict = (UNMEASURED if not tested else HOLDS if passed == tested
               else PARTLY if passed else FAILS)
    return Claim("F2-slow-tail", "V-A, Fig. 2", "improvement slows once a good policy is "
                 "reached [the paper preset]", "the rate of improvement after a good policy "
                 "was much slower", "; ".join(parts) or "-", verdict,
                 "holds: for both shapes the median fall of the best evaluation so far over "
                 "the first third of the iterations is over 3x that over the last third",
                 command)


def larger_groups_claim(table: list[dict[str, Any]], command: str) -> Claim:
    """V-A: larger groups need more training: the simulated steps until a run's evaluation
    first comes within 2x of its best, mean over seeds, grow with the number of agents."""
    agents = {"line2": 2, "square4": 4, "plus5": 5, "ring8": 8}
    means = {}
    for shape in agents:
        mine = [r for r in table if r["shape"] == shape and r["beta"] == "0.9"
                and r.get("preset", "defaults") == "defaults"]
        steps = []
        for r in mine:
            rows = _history(r["folder"])
            if not rows:
                continue
            best = min(h["eval_steps_mean"] for h in rows)
            steps.append(next(h["simulated_steps"] for h in rows
                              if h["eval_steps_mean"] <= 2 * best))
        if steps:
            means[shape] = float(np.mean(steps))
    values = [means[s] for s in agents if s in means]
    rising = all(b > a for a, b in pairwise(values))
    verdict = (UNMEASURED if len(values) < 2 else HOLDS if rising
               else PARTLY if values[-1] > values[0] else FAILS)
    return Claim("VA-larger-slower", "V-A, Table I", "larger groups need more training "
                 "[our defaults]", "significantly longer training for 5 and 8 agents",
                 ", ".join(f"{s} ({agents[s]} agents) {fmt(v)}" for s, v in means.items())
                 + " simulated steps until within 2x of the best", verdict,
                 "holds: those steps grow with every added agent; partly: 8 agents need more "
                 "than 2", command)


def counts_claim(command: str) -> Claim:
    """V-A: observation and parameter counts (6,561 observations and 32,805 parameters an
    agent for 8 agents; 6,562 observations for 9 or more)."""
    ok = N_OBS == 6561 and N_OBS * N_ACTIONS == 32805
    return Claim("VA-counts", "V-A", "an agent has 6,561 observations and 32,805 "
                 "parameters (8 agents), 6,562 observations with 9 or more",
                 "6,561; 32,805; 6,562",
                 f"{N_OBS:,} observation codes (3^8: each of 8 cells free, agent or wall, "
                 f"whatever the group size); {N_OBS * N_ACTIONS:,} parameters",
                 PARTLY if ok else FAILS,
                 "holds: all three counts; partly: 6,561 and 32,805 (the codes cannot exceed "
                 "3^8 = 6,561, so 6,562 cannot hold)", command)


def hql_claims(level: str, data: dict[str, Any], command: str) -> list[Claim]:
    """V-B's text about HQL at one level: fewer steps to a good solution, groups on a wall,
    two groups over 100,000 steps in the horizontal wall; and Problem 3.2's robustness of
    the gradient-ascent groups."""
    tag = f"[{level}]"
    c5 = data["consistency"]
    ga, hql = c5["per_method"]["gpomdp"], c5["per_method"]["hql"]
    hql_steps = data.get("hql_steps", math.nan)
    ga_steps = data.get("pg_simulated", math.nan)
    fewer = hql_steps < ga_steps and hql["pooled_median"] <= 2 * ga["pooled_median"]
    out = [Claim(f"F5-hql-fewer-steps-{level}", "V-B", f"HQL takes fewer steps to reach a "
                 f"good solution {tag}", "HQL took fewer steps (5,000,000 trained)",
                 f"HQL {fmt(hql_steps)} training steps, pooled median "
                 f"{fmt(hql['pooled_median'])}; GA {fmt(ga_steps)} simulated steps per "
                 f"group, pooled median {fmt(ga['pooled_median'])}",
                 UNMEASURED if not math.isfinite(ga_steps) else HOLDS if fewer else FAILS,
                 "holds: HQL's training steps fewer than GA's simulated steps and HQL's "
                 "pooled median within 2x of GA's", command)]
    groups = [g for g in c5["per_group"] if g["method"] == "hql" and "on_wall" in g]
    walls = sum(g["on_wall"] > g["in_corner"] for g in groups)
    ga_walls = sum(g["on_wall"] > g["in_corner"] for g in c5["per_group"]
                   if g["method"] == "gpomdp" and "on_wall" in g)
    out.append(Claim(f"F5-hql-walls-{level}", "V-B", f"HQL groups often converge on a wall, "
                     f"not in a corner {tag}", "often on a wall; GA in a corner",
                     f"groups forming more on a wall than in a corner: HQL {walls} of "
                     f"{len(groups)}, GA {ga_walls}",
                     UNMEASURED if not groups else HOLDS if 2 * walls >= len(groups)
                     and ga_walls < walls else PARTLY if walls > ga_walls else FAILS,
                     "holds: at least half the HQL groups form more often on a wall than in a "
                     "corner, and fewer GA groups do; partly: more HQL groups than GA groups",
                     command))
    obst = data["obstacles"]["per_group"]
    hwall = [g["mean"] for g in obst if g["method"] == "hql" and g["world"] == "horizontal-wall"]
    over = sum(v > 100_000 for v in hwall)
    out.append(Claim(f"F7-hql-hwall-{level}", "V-B, Fig. 7", f"two HQL groups average over "
                     f"100,000 steps in the horizontal wall {tag}", "two over 100,000, one "
                     "over 500,000", f"HQL groups: {', '.join(fmt(v) for v in hwall)}",
                     UNMEASURED if not hwall else HOLDS if over >= 2 else PARTLY if over
                     else FAILS, "holds: at least two HQL groups over 100,000; partly: one",
                     command))
    untrained = {g["world"]: g["mean"] for g in obst if g["method"] == "random"}
    ga_groups = [g for g in obst if g["method"] == "gpomdp" and g["world"] != "7x7"
                 and g["world"] in untrained]
    worse = [g for g in ga_groups if g["mean"] > untrained[g["world"]]]
    out.append(Claim(f"P32-robust-{level}", "III (Problem 3.2), V-B", f"in a changed world "
                     f"GA groups need no more steps than a random policy {tag}",
                     "the desired robustness (Problem 3.2)",
                     f"{len(worse)} of {len(ga_groups)} (group, obstacle world) pairs worse "
                     "than the untrained group" + (": " + ", ".join(
                         f"group {g['group']} {g['world']} {fmt(g['mean'])} vs "
                         f"{fmt(untrained[g['world']])}" for g in worse[:4]) if worse else ""),
                     UNMEASURED if not ga_groups else HOLDS if not worse
                     else PARTLY if 2 * len(worse) < len(ga_groups) else FAILS,
                     "holds: every GA group in every obstacle world at most the untrained "
                     "group's mean; partly: most", command))
    return out


SIMILAR_FACTOR = 2.0
"""Groups of agents trained apart, or copies of one agent, perform "similarly" when their
mean steps are at most this many times the mean of the groups trained together."""
MIN_FORMATIONS = 20
"""A group's places are judged over at least this many finished episodes."""


def role_claims(level: str, data: dict[str, Any], command: str) -> list[Claim]:
    """V-B's text at one level (``studies.roles``): the same corner gives similar policies
    whether agents trained together or apart (performance of the together, apart and
    copies groups; table distances), and no agent takes a fixed role."""
    tag = f"[{level}]"
    sim, rows = data["similarity"], data["compositions"]
    parts, perf_ok = [], True
    for corner in dict.fromkeys(r["corner"] for r in rows):
        mine = [r for r in rows if r["corner"] == corner]
        together = _mean([r["mean"] for r in mine if r["kind"] == "together"])
        made = [r for r in mine if r["kind"] != "together"]
        worst = max(r["mean"] for r in made)
        censored = sum(r["censored"] for r in made)
        perf_ok &= worst <= SIMILAR_FACTOR * together and not censored
        apart = next(r["mean"] for r in made if r["kind"] == "apart")
        copies = [r["mean"] for r in made if r["kind"] == "copies"]
        parts.append(f"{corner}: together {fmt(together)}, apart {fmt(apart)}, copies "
                     f"{', '.join(fmt(v) for v in copies)}"
                     + (f" ({censored} censored)" if censored else ""))
    other = sim["apart_other"]
    sim_ok = not math.isfinite(other) or sim["apart_same"] < other
    distances = (f"table distance together {sim['together']:.3f}, apart same corner "
                 f"{sim['apart_same']:.3f}, apart other corner {other:.3f}")
    verdict = (UNMEASURED if not rows else HOLDS if perf_ok and sim_ok
               else PARTLY if perf_ok or sim_ok else FAILS)
    out = [Claim(f"F5-same-corner-{level}", "V-B", "the same corner gives similar policies "
                 f"whether agents trained together or apart {tag}", "similar performance "
                 "together, apart or as copies of one agent (lower left corner)",
                 ("; ".join(parts) + "; " if parts else "no corner preferred by two groups; ")
                 + distances, verdict,
                 f"holds: at every corner two or more groups prefer, groups of agents from "
                 f"different groups and copies of one agent take at most {SIMILAR_FACTOR:g}x "
                 "the together groups' mean steps (none censored), and agents of groups at "
                 "the same corner are closer (visit-weighted total variation) than agents of "
                 "groups at different corners; partly: one of the two", command)]
    judged = [g for g in data["roles"] if g["formations"] >= MIN_FORMATIONS]
    n = data["agents"]
    fixed = [g for g in judged if g["max_share"] > ROLE_SHARE / n]
    verdict = (UNMEASURED if not judged else HOLDS if not fixed
               else PARTLY if 2 * len(fixed) < len(judged) else FAILS)
    shares = ", ".join(f"g{g['group']} {g['max_share']:.2f}" for g in judged)
    low_p = min((g["chi2_p"] for g in judged), default=math.nan)
    out.append(Claim(f"F5-no-role-{level}", "V-B", f"no agent takes a fixed role in the "
                     f"formation {tag}", "agents equally likely to end in any position",
                     f"largest share of one agent's formations in one place (1/{n} each "
                     f"when no role): {shares or '-'}; smallest p of agent x place "
                     f"independence {low_p:.2g}", verdict,
                     f"holds: in every group (with {MIN_FORMATIONS}+ formations) no agent "
                     f"ends in one place in more than {ROLE_SHARE:g}/{n} of its formations; "
                     "partly: in most groups", command))
    return out


def vc_claims(rows: list[dict[str, Any]], equal: list[dict[str, Any]],
              command: str) -> list[Claim]:
    """V-C at equal information and the model sizes; exact planning on 3x3; DICEPS's
    horizons on 5x5."""
    out = []
    sizes = {r["world"]: (r["states"], r["transitions"]) for r in equal}
    if sizes:
        ok = sizes.get("3x3") == (72, 1800) and sizes.get("5x5") == (600, 15000)
        out.append(Claim("VC-model-size", "V-C", "line2 has 72 states and 1,800 transitions "
                         "in 3x3, 600 and 15,000 in 5x5", "72 / 1,800; 600 / 15,000",
                         "; ".join(f"{w}: {s:,} states, {t:,} transitions"
                                   for w, (s, t) in sizes.items()),
                         HOLDS if ok else FAILS, "holds: both models have those sizes",
                         command))
    brute3 = [r for r in rows if r["world"] == "3x3" and r["method"] == "brute"]
    if brute3:
        unfinished = [r["horizon"] for r in brute3 if r["status"] != "finished"]
        # new exact optima: GMAA*-ICE's certified horizons (where the paper's solvers failed)
        ice = [r for r in rows if r["world"] == "3x3" and r["method"] == "gmaa-ice"
               and r["status"] == "finished"]
        certified = "; GMAA*-ICE certified optima " + ", ".join(
            f"h = {r['horizon']}: {r['value']:.4f} ({r['seconds']:.1f} s)" for r in ice) \
            if ice else ""
        out.append(Claim("VC-3x3-exact", "V-C", "exact solvers fail on line2 3x3",
                         "no solution after several hours",
                         (f"brute force unfinished from h = {min(unfinished)}" if unfinished
                          else "brute force finished every horizon run (h = "
                          f"{', '.join(str(r['horizon']) for r in brute3)})") + certified,
                         HOLDS if unfinished else FAILS,
                         "holds: brute force does not finish some horizon in its budget "
                         "(ours is seconds, not hours)", command))
    dic = [r for r in rows if r["world"] == "5x5" and r["method"] == "diceps"]
    if dic:
        done = [r["horizon"] for r in dic if r["status"] == "finished"]
        out.append(Claim("VC-diceps-5x5", "V-C", "DICEPS reaches only h <= 3 on line2 5x5",
                         "approximate solutions up to h = 3",
                         f"finished at h = {', '.join(map(str, done)) or 'none'} of "
                         f"{', '.join(str(r['horizon']) for r in dic)}",
                         HOLDS if done and max(done) <= 3 and len(done) < len(dic) else
                         PARTLY if done and max(done) <= 3 else FAILS,
                         "holds: DICEPS finishes only horizons up to 3 of those run; partly: it "
                         "finished every horizon run, all <= 3 (the run did not try more)",
                         command))
    five = [r for r in equal if r["world"] == "5x5"]
    if five:
        worse = []
        cells = []
        for e in five:
            planners = [r["value"] for r in rows if r["world"] == "5x5"
                        and r["horizon"] == e["horizon"] and r["method"] != "policy"
                        and r["status"] == "finished" and math.isfinite(r["value"])]
            if not planners:
                continue
            best = max(planners)
            cells.append(f"h = {e['horizon']}: policy {e['blind_value']:.3f}, best planner "
                         f"{best:.3f}")
            worse.append(e["blind_value"] < best)
        out.append(Claim("VC-5x5-better", "V-C, VI", "at equal information the learned "
                         "policy is at least as good as the planners on line2 5x5 (the paper "
                         "could not compare in V-C; its conclusion says 'significantly "
                         "better')", "not compared (the planners reached h <= 3)",
                         "; ".join(cells) or "-",
                         UNMEASURED if not worse else HOLDS if not any(worse)
                         else PARTLY if not all(worse) else FAILS,
                         "the policy's first action is blind to the start state (drawn from "
                         "its start-averaged distribution), as the planners' is; holds: its "
                         "exact value >= the best finished planner's at every horizon; partly: "
                         "at some", command))
    return out


def claims(results: dict[str, Any], command: str) -> list[Claim]:
    """Every claim of a reproduction's results; ``command`` is the one that reran them."""
    out = table_claims(results["table1"], command)
    paper_runs = results.get("fig2_paper", [])
    if paper_runs:
        out += [gradient_claim(paper_runs, command), slow_tail_claim(paper_runs, command)]
    out += [larger_groups_claim(results["table1"], command), counts_claim(command)]
    shares = {s: v["in_corner"] for s, v in results["figures"]["fig3"].items()}
    out.append(corner_claim("F3-corner-table1", shares, "Table I groups of 2, 4, 5 agents",
                            command))
    for level, data in results["levels"].items():
        if level != "figures":
            out += level_claims(level, data, command)
            out += hql_claims(level, data, command)
            if level in results.get("roles", {}):
                out += role_claims(level, results["roles"][level], command)
    vc = modelbased_claims(results["modelbased"], command)
    if "modelbased_equal" in results:
        # the comparison the paper makes is at equal information: that claim replaces the
        # one that lets the policy see its start state
        equal = vc_claims(results["modelbased"], results["modelbased_equal"], command)
        kept = {c.id for c in equal}
        vc = [c for c in vc if c.id not in kept] + equal
    return out + vc
