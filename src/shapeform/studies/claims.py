"""The claims of the paper's sections V-A, V-B and V-C, each judged on measured numbers.

``claims(results)`` reads a reproduction's results (``studies.reproduce``) and returns one
``Claim`` per claim (and per training level where the issue asks for two): the paper's
figure, ours, and a verdict, ``holds``, ``partly`` or ``does not hold`` (``not measured``
when the reproduction has no number for it). Every verdict is computed here from the
numbers, by the rule in the claim's ``rule`` text, so a report cannot say more than its runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np

from shapeform.studies.report import fmt

HOLDS, PARTLY, FAILS, UNMEASURED = "holds", "partly", "does not hold", "not measured"
CORNER_ALL = 0.9
"""A group "completes the shape in a corner" when at least this share of its formations
are in a corner (partly: a majority)."""


@dataclass(frozen=True)
class Claim:
    id: str
    section: str
    claim: str
    paper: str
    ours: str
    verdict: str
    rule: str
    command: str


def header() -> tuple[str, ...]:
    return tuple(f.name for f in fields(Claim))


def rows(items: Sequence[Claim]) -> list[tuple]:
    return [astuple(c) for c in items]


def _num(text: str) -> float:
    return float(text.replace(",", ""))


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


# --- Tables I and II --------------------------------------------------------------------

def table_claims(table: list[dict[str, Any]], command: str) -> list[Claim]:
    out = []
    main = [r for r in table if r["beta"] == "0.9"]
    for shape in dict.fromkeys(r["shape"] for r in main):
        mine = [r for r in main if r["shape"] == shape]
        after, before = _mean([r["after_mean"] for r in mine]), mine[0]["before_mean"]
        paper = _num(mine[0]["paper_after"])
        factor = min(10.0, _num(mine[0]["paper_before"]) / paper)
        verdict = HOLDS if after * factor <= before else PARTLY if after < before else FAILS
        out.append(Claim(
            f"T1-{shape}-learns", "V-A, Table I", f"training improves {shape} on the "
            "untrained group", f"{mine[0]['paper_before']} -> {mine[0]['paper_after']}",
            f"{fmt(before)} -> {fmt(after)} (mean of {len(mine)} seeds)", verdict,
            f"holds: at least {factor:.1f}x fewer steps (the paper's factor, at most 10); "
            "partly: fewer", command))
        verdict = HOLDS if after <= paper else PARTLY if after <= 2 * paper else FAILS
        seconds = max(r["train_seconds"] for r in mine)
        out.append(Claim(
            f"T1-{shape}-level", "V-A, Table I", f"{shape} reaches the paper's steps to goal",
            f"{mine[0]['paper_after']} in {mine[0]['paper_time']}",
            f"{fmt(after)} in at most {seconds:,.0f} s", verdict,
            "holds: ours <= paper's; partly: <= 2x the paper's", command))
    out.append(beta_claim(table, command))
    return out


def beta_claim(table: list[dict[str, Any]], command: str) -> Claim:
    """Table II: beta 0.5 gives better policies than beta 0.9 (square4 and line4)."""
    better, tested, ours, paper = 0, 0, [], []
    for shape in ("square4", "line4"):
        low = [r for r in table if r["shape"] == shape and r["beta"] == "0.5"]
        high = [r for r in table if r["shape"] == shape and r["beta"] == "0.9"]
        if not low or not high:
            continue
        tested += 1
        a, b = _mean([r["after_mean"] for r in low]), _mean([r["after_mean"] for r in high])
        noise = 2 * math.hypot(_mean([r["after_sem"] for r in low]),
                               _mean([r["after_sem"] for r in high]))
        better += a + noise < b
        ours.append(f"{shape}: {fmt(a)} vs {fmt(b)}")
        paper.append(f"{shape}: {low[0]['paper_table2']} vs {high[0]['paper_table2']}")
    verdict = (UNMEASURED if not tested else HOLDS if better == tested
               else PARTLY if better else FAILS)
    return Claim("T2-beta", "V-A, Table II", "beta 0.5 gives better policies than beta 0.9",
                 "; ".join(paper), "; ".join(ours), verdict,
                 "holds: beta 0.5 lower by more than 2 standard errors for both shapes; "
                 "partly: for one", command)


def corner_claim(claim_id: str, shares: dict[str, float], where: str,
                 command: str) -> Claim:
    values = [v for v in shares.values() if math.isfinite(v)]
    verdict = (UNMEASURED if not values else HOLDS if min(values) >= CORNER_ALL
               else PARTLY if min(values) > 0.5 else FAILS)
    ours = ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items())
    return Claim(claim_id, "V-A, Fig. 3", f"all groups complete the shape in a corner ({where})",
                 "all groups", f"formations in a corner: {ours}", verdict,
                 f"holds: every group >= {100 * CORNER_ALL:.0f} % in a corner; partly: every "
                 "group a majority", command)


# --- Figs. 5 and 7, per training level --------------------------------------------------

def level_claims(level: str, data: dict[str, Any], command: str) -> list[Claim]:
    c5 = data["consistency"]["per_method"]
    ga, hql = c5["gpomdp"], c5["hql"]
    tag = f"[{level}]"
    out = []
    shares = {f"GA {r['group']}": r["in_corner"] for r in data["consistency"]["per_group"]
              if r["method"] == "gpomdp"}
    out.append(corner_claim(f"F3-corner-{level}", shares, f"square4 groups, level {level}",
                            command))
    ratio = ga["pooled_median"] / hql["pooled_median"] if hql["pooled_median"] else math.inf
    verdict = HOLDS if 0.5 <= ratio <= 2 else PARTLY if 0.25 <= ratio <= 4 else FAILS
    out.append(Claim(f"F5-median-{level}", "V-B, Fig. 5", f"similar medians {tag}",
                     "GA near 30, HQL 20-60", f"GA {fmt(ga['pooled_median'])}, HQL "
                     f"{fmt(hql['pooled_median'])}", verdict,
                     "holds: pooled medians within 2x; partly: within 4x", command))
    spread = (hql["group_mean_cv"] > ga["group_mean_cv"],
              hql["group_mean_ratio"] > ga["group_mean_ratio"])
    out.append(Claim(f"F5-spread-{level}", "V-B, Fig. 5",
                     f"HQL groups differ more from each other {tag}", "HQL's spread larger",
                     f"CV of group means GA {ga['group_mean_cv']:.2f}, HQL "
                     f"{hql['group_mean_cv']:.2f}; max/min GA {ga['group_mean_ratio']:.2f}, "
                     f"HQL {hql['group_mean_ratio']:.2f}", _two(spread),
                     "holds: HQL's CV and max/min both larger; partly: one", command))
    tails = (hql["pooled_p99"] > ga["pooled_p99"], hql["pooled_max"] > ga["pooled_max"])
    out.append(Claim(f"F5-tails-{level}", "V-B, Fig. 5", f"HQL has longer tails {tag}",
                     "HQL outliers to ~1,600, GA under ~100",
                     f"p99 GA {fmt(ga['pooled_p99'])}, HQL {fmt(hql['pooled_p99'])}; max GA "
                     f"{fmt(ga['pooled_max'])}, HQL {fmt(hql['pooled_max'])}", _two(tails),
                     "holds: HQL's p99 and max both larger; partly: one", command))
    return out + obstacle_claims(level, data["obstacles"]["per_method"], command)


def _two(tests: tuple[bool, bool]) -> str:
    return HOLDS if all(tests) else PARTLY if any(tests) else FAILS


def obstacle_claims(level: str, pm: dict[str, Any], command: str) -> list[Claim]:
    tag = f"[{level}]"
    ga, hql = pm["gpomdp"], pm["hql"]
    worlds = [w for w in ga["by_world"] if w != "7x7"]
    wins = sum(ga["by_world"][w]["mean_of_means"] < hql["by_world"][w]["mean_of_means"]
               for w in worlds)
    worst = (ga["by_world"][ga["worst_world"]]["mean_of_means"],
             hql["by_world"][hql["worst_world"]]["mean_of_means"])
    out = [Claim(f"F7-adapts-{level}", "V-B, Fig. 7",
                 f"gradient ascent copes with unseen obstacles better than HQL {tag}",
                 "GA worst ~13,000-20,000, HQL worst over 100,000",
                 f"GA better in {wins} of {len(worlds)} worlds; worst world GA "
                 f"{fmt(worst[0])}, HQL {fmt(worst[1])}",
                 _two((worst[0] < worst[1], 2 * wins > len(worlds))),
                 "holds: GA's worst world better and GA better in most worlds; partly: one",
                 command)]
    out.append(Claim(f"F7-ga-worst-{level}", "V-B, Fig. 7",
                     f"GA's hardest obstacle is the block near its corner {tag}",
                     "near-corner block", ga["worst_world"],
                     HOLDS if ga["worst_world"] == "near-corner-block" else FAILS,
                     "holds: GA's worst obstacle world (mean of group means) is it", command))
    out.append(Claim(f"F7-hql-worst-{level}", "V-B, Fig. 7",
                     f"HQL's hardest obstacle is a wall {tag}", "horizontal wall",
                     hql["worst_world"],
                     HOLDS if hql["worst_world"].endswith("wall") else FAILS,
                     "holds: HQL's worst obstacle world is a wall", command))
    out.append(Claim(f"F7-ga-completes-{level}", "V-B, Fig. 7",
                     f"every GA group completes the shape in every world {tag}",
                     "all GA groups completed (about 13,000 steps)",
                     "all completed" if ga["all_completed"] else
                     f"{sum(w['censored'] for w in ga['by_world'].values())} episodes "
                     "censored at the step cap",
                     HOLDS if ga["all_completed"] else FAILS,
                     "holds: no censored GA episode in any world", command))
    return out


# --- section V-C ------------------------------------------------------------------------

def modelbased_claims(rows: list[dict[str, Any]], command: str) -> list[Claim]:
    def best(world: str, horizon: int, methods: tuple[str, ...]) -> float:
        values = [r["value"] for r in rows if r["world"] == world and r["horizon"] == horizon
                  and r["method"] in methods and math.isfinite(r["value"])]
        return max(values, default=math.nan)

    out = []
    h2 = best("3x3", 2, ("jesp", "diceps"))
    out.append(Claim("VC-3x3-approx", "V-C", "approximate planners find value above 1 on "
                     "line2 3x3 at h = 2", "GMAA-AM and DICEPS above 1",
                     f"best of JESP, DICEPS {h2:.3f}" if math.isfinite(h2) else "-",
                     UNMEASURED if math.isnan(h2) else HOLDS if h2 > 1 else FAILS,
                     "holds: the best approximate value > 1", command))
    brute = [r for r in rows if r["world"] == "5x5" and r["method"] == "brute"]
    unfinished = [r["horizon"] for r in brute if r["status"] != "finished"]
    out.append(Claim("VC-5x5-exact", "V-C", "exact planning fails on line2 5x5",
                     "no exact solver can process it",
                     f"brute force unfinished from h = {min(unfinished)}" if unfinished
                     else "brute force finished every horizon run",
                     UNMEASURED if not brute else HOLDS if unfinished else FAILS,
                     "holds: brute force does not finish some horizon in its budget", command))
    horizons = sorted({r["horizon"] for r in rows if r["world"] == "5x5"})
    if horizons:
        h = horizons[-1]
        planners = best("5x5", h, ("brute", "jesp", "diceps"))
        policy = best("5x5", h, ("policy",))
        verdict = HOLDS if policy >= planners or math.isnan(planners) else (
            PARTLY if policy >= 0.9 * planners else FAILS)
        out.append(Claim("VC-5x5-better", "V-C", "the learned policy beats the planners on "
                         f"line2 5x5 (h = {h})", "policy gradients significantly better",
                         f"policy {policy:.3f}, best planner {planners:.3f}", verdict,
                         "holds: policy >= best planner value; partly: >= 90 %", command))
    return out


def claims(results: dict[str, Any], command: str) -> list[Claim]:
    """Every claim of a reproduction's results; ``command`` is the one that reran them."""
    out = table_claims(results["table1"], command)
    shares = {s: v["in_corner"] for s, v in results["figures"]["fig3"].items()}
    out.append(corner_claim("F3-corner-table1", shares, "Table I groups of 2, 4, 5 agents",
                            command))
    for level, data in results["levels"].items():
        if level != "figures":
            out += level_claims(level, data, command)
    out += modelbased_claims(results["modelbased"], command)
    return out
