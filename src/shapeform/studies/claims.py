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

from shapeform.studies.reporting import fmt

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

PRESET_TAGS = {"defaults": "ours", "paper": "paper"}
PRESET_WORDS = {"defaults": "our defaults", "paper": "the paper preset"}


def table_claims(table: list[dict[str, Any]], command: str) -> list[Claim]:
    """Table I's claims per preset (``-ours``: our defaults; ``-paper``: the paper preset,
    the same training time) and Table II's, per preset."""
    out = []
    presets = list(dict.fromkeys(r.get("preset", "defaults") for r in table))
    for preset in presets:
        tag, words = PRESET_TAGS[preset], PRESET_WORDS[preset]
        main = [r for r in table if r["beta"] == "0.9" and r.get("preset", "defaults") == preset]
        for shape in dict.fromkeys(r["shape"] for r in main):
            mine = [r for r in main if r["shape"] == shape]
            after, before = _mean([r["after_mean"] for r in mine]), mine[0]["before_mean"]
            paper = _num(mine[0]["paper_after"])
            factor = min(10.0, _num(mine[0]["paper_before"]) / paper)
            verdict = HOLDS if after * factor <= before else PARTLY if after < before else FAILS
            censored = sum(r.get("censored", 0) for r in mine)
            note = f", {censored} censored: a lower bound" if censored else ""
            out.append(Claim(
                f"T1-{shape}-learns-{tag}", "V-A, Table I", f"training improves {shape} on "
                f"the untrained group [{words}]",
                f"{mine[0]['paper_before']} -> {mine[0]['paper_after']}",
                f"{fmt(before)} -> {fmt(after)} (mean of {len(mine)} seeds{note})", verdict,
                f"holds: at least {factor:.1f}x fewer steps (the paper's factor, at most 10); "
                "partly: fewer", command))
            verdict = HOLDS if after <= paper else PARTLY if after <= 2 * paper else FAILS
            seconds = max(r["train_seconds"] for r in mine)
            out.append(Claim(
                f"T1-{shape}-level-{tag}", "V-A, Table I",
                f"{shape} reaches the paper's steps to goal [{words}]",
                f"{mine[0]['paper_after']} in {mine[0]['paper_time']}",
                f"{fmt(after)} in at most {seconds:,.0f} s{note}", verdict,
                "holds: ours <= paper's; partly: <= 2x the paper's", command))
        out.append(beta_claim([r for r in table if r.get("preset", "defaults") == preset],
                              command, preset))
    return out


def beta_claim(table: list[dict[str, Any]], command: str,
               preset: str = "defaults") -> Claim:
    """Table II: beta 0.5 gives better policies than beta 0.9 (square4 and line4), at one
    preset (the paper's claim is about how its algorithm converges)."""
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
        ours.append(f"{shape}: {fmt(a)} vs {fmt(b)} ({len(low)} and {len(high)} seeds)")
        paper.append(f"{shape}: {low[0]['paper_table2']} vs {high[0]['paper_table2']}")
    verdict = (UNMEASURED if not tested else HOLDS if better == tested
               else PARTLY if better else FAILS)
    return Claim(f"T2-beta-{PRESET_TAGS[preset]}", "V-A, Table II",
                 f"beta 0.5 gives better policies than beta 0.9 [{PRESET_WORDS[preset]}]",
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
    out.append(spread_claim(level, ga, hql, command))
    out.append(tails_claim(level, ga, hql, command))
    return out + obstacle_claims(level, data["obstacles"]["per_method"], command)


def _ci(m: dict[str, Any], key: str) -> tuple[float, float]:
    lo, hi = m.get(f"{key}_ci", (math.nan, math.nan))
    return float(lo), float(hi)


def _ci_text(m: dict[str, Any], key: str, scale: float = 1.0, digits: int = 2) -> str:
    lo, hi = _ci(m, key)
    return (f"{scale * m[key]:.{digits}f} [{scale * lo:.{digits}f}, {scale * hi:.{digits}f}]")


def _interval_verdict(ga: tuple[float, float], hql: tuple[float, float],
                      ga_point: float, hql_point: float) -> str:
    """holds: HQL's interval wholly above GA's; partly: HQL's point above GA's (the
    intervals overlap); else does not hold."""
    if hql[0] > ga[1]:
        return HOLDS
    return PARTLY if hql_point > ga_point else FAILS


def spread_claim(level: str, ga: dict[str, Any], hql: dict[str, Any], command: str) -> Claim:
    """Fig. 5: HQL's groups differ more from each other, judged on the coefficient of
    variation of the group means with its two-level bootstrap interval."""
    verdict = (_interval_verdict(_ci(ga, "group_mean_cv"), _ci(hql, "group_mean_cv"),
                                 ga["group_mean_cv"], hql["group_mean_cv"])
               if "group_mean_cv_ci" in ga else UNMEASURED)
    return Claim(f"F5-spread-{level}", "V-B, Fig. 5",
                 f"HQL groups differ more from each other [{level}]", "HQL's spread larger",
                 f"CV of group means [95 % bootstrap] GA {_ci_text(ga, 'group_mean_cv')}, HQL "
                 f"{_ci_text(hql, 'group_mean_cv')}; max/min GA {ga['group_mean_ratio']:.2f}, "
                 f"HQL {hql['group_mean_ratio']:.2f}", verdict,
                 "holds: HQL's CV interval wholly above GA's; partly: HQL's CV larger but the "
                 "intervals overlap (groups and episodes resampled)", command)


def tails_claim(level: str, ga: dict[str, Any], hql: dict[str, Any], command: str) -> Claim:
    """Fig. 5: HQL has longer tails, judged on the pooled p99 and the share of episodes
    over 100 steps with bootstrap intervals, not on the single longest episode."""
    if "pooled_p99_ci" not in ga:
        return Claim(f"F5-tails-{level}", "V-B, Fig. 5", f"HQL has longer tails [{level}]",
                     "HQL outliers to ~1,600, GA under ~100", "-", UNMEASURED, "-", command)
    p99 = _interval_verdict(_ci(ga, "pooled_p99"), _ci(hql, "pooled_p99"),
                            ga["pooled_p99"], hql["pooled_p99"])
    over = _interval_verdict(_ci(ga, "share_over_100"), _ci(hql, "share_over_100"),
                             ga["share_over_100"], hql["share_over_100"])
    order = (FAILS, PARTLY, HOLDS)
    verdict = order[min(order.index(p99), order.index(over))]
    return Claim(f"F5-tails-{level}", "V-B, Fig. 5", f"HQL has longer tails [{level}]",
                 "HQL outliers to ~1,600, GA under ~100",
                 f"pooled p99 [95 % bootstrap] GA {_ci_text(ga, 'pooled_p99', digits=0)}, "
                 f"HQL {_ci_text(hql, 'pooled_p99', digits=0)}; episodes over 100 steps GA "
                 f"{_ci_text(ga, 'share_over_100', 100, 1)} %, HQL "
                 f"{_ci_text(hql, 'share_over_100', 100, 1)} %; longest GA "
                 f"{fmt(ga['pooled_max'])}, HQL {fmt(hql['pooled_max'])}", verdict,
                 "holds: HQL's p99 and share over 100 steps both have intervals wholly above "
                 "GA's; partly: both larger, or one clearly; the longest episode is shown, "
                 "not judged", command)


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
    obstacle_censored = sum(w["censored"] for k, w in ga["by_world"].items() if k != "7x7")
    empty_censored = ga["by_world"].get("7x7", {}).get("censored", 0)
    out.append(Claim(f"F7-ga-completes-{level}", "V-B, Fig. 7",
                     f"every GA group completes the shape in every obstacle world {tag}",
                     "all GA groups completed the shape in the obstacle worlds (at worst "
                     "about 13,000 steps)",
                     f"{obstacle_censored} obstacle-world episodes censored at the step cap"
                     f" (and {empty_censored} in the empty world, which the claim is not "
                     "about)",
                     HOLDS if obstacle_censored == 0 else FAILS,
                     "holds: no censored GA episode in any of the five obstacle worlds",
                     command))
    return out


# --- section V-C ------------------------------------------------------------------------

def modelbased_claims(rows: list[dict[str, Any]], command: str) -> list[Claim]:
    def best(world: str, horizon: int, methods: tuple[str, ...]) -> float:
        values = [r["value"] for r in rows if r["world"] == world and r["horizon"] == horizon
                  and r["method"] in methods and math.isfinite(r["value"])]
        return max(values, default=math.nan)

    def fmt(value: float) -> str:
        return f"{value:.3f}" if math.isfinite(value) else "-"

    out = []
    # The paper's approximate solvers, under their names; JESP is reported as an extra.
    am, ce, jesp = (best("3x3", 2, (m,)) for m in ("gmaa-am", "diceps", "jesp"))
    h2 = max((v for v in (am, ce) if math.isfinite(v)), default=math.nan)
    out.append(Claim("VC-3x3-approx", "V-C", "approximate planners find value above 1 on "
                     "line2 3x3 at h = 2", "GMAA-AM and DICEPS above 1",
                     f"GMAA-AM {fmt(am)}, DICEPS {fmt(ce)} (JESP {fmt(jesp)})"
                     if math.isfinite(h2) else "-",
                     UNMEASURED if math.isnan(h2) else
                     HOLDS if min(v for v in (am, ce) if math.isfinite(v)) > 1 else
                     PARTLY if h2 > 1 else FAILS,
                     "holds: GMAA-AM and DICEPS each > 1; partly: one of them", command))
    brute = [r for r in rows if r["world"] == "5x5" and r["method"] == "brute"]
    unfinished = [r["horizon"] for r in brute if r["status"] != "finished"]
    certified = [r["horizon"] for r in rows if r["world"] == "5x5"
                 and r["method"] == "gmaa-ice" and r["status"] == "finished"]
    measured = (f"brute force unfinished from h = {min(unfinished)}" if unfinished
                else "brute force finished every horizon run")
    if certified:
        measured += f"; GMAA*-ICE certified the optimum at h = {max(certified)}"
        measured += " and below" if max(certified) > min(certified) else ""
    out.append(Claim("VC-5x5-exact", "V-C", "exact planning fails on line2 5x5",
                     "no exact solver can process it", measured,
                     UNMEASURED if not brute else HOLDS if unfinished else FAILS,
                     "holds: brute force does not finish some horizon in its budget", command))
    horizons = sorted({r["horizon"] for r in rows if r["world"] == "5x5"})
    if horizons:
        h = horizons[-1]
        planners = best("5x5", h, ("brute", "jesp", "diceps", "gmaa-am", "gmaa-ice"))
        policy = best("5x5", h, ("policy",))
        verdict = HOLDS if policy >= planners or math.isnan(planners) else (
            PARTLY if policy >= 0.9 * planners else FAILS)
        out.append(Claim("VC-5x5-better", "V-C", "the learned policy beats the planners on "
                         f"line2 5x5 (h = {h})", "policy gradients significantly better",
                         f"policy {policy:.3f}, best planner {planners:.3f}", verdict,
                         "holds: policy >= best planner value; partly: >= 90 %", command))
    return out


