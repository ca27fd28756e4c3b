"""The reproduction's report: ``report.md``, a self-contained ``report.html`` (figures
embedded as data URIs: ``reporting.to_html``) and ``claims.csv``, all from a
reproduction's measured results."""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from shapeform.atomic import write_text_atomic
from shapeform.studies import ablation, claims, claims_text, deeprl_peers
from shapeform.studies.reporting import fmt, markdown_table, to_html, write_csv

TITLE = "Model-Free Policy Gradients for Multi-Agent Shape Formation: the reproduction"
LEVELS = ("paper", "plateau")
"""The two training levels of gradient ascent in Figs. 5-7 (``studies.reproduce``)."""
LEVEL_WORDS = {"paper": "(a) the paper's: Algorithm 1 as the paper ran it (`--preset "
               "paper`: per-agent schedule, one table per agent, fixed T, no safeguards), "
               "10 iterations",
               "plateau": "(b) trained to its plateau: our defaults, the Table I time of "
               "square4 and at least HQL's wall time"}


LEVEL_TITLES = {"paper": "level (a), GA at the paper preset, 10 iterations",
                "plateau": "level (b), GA at our defaults to its plateau"}
"""The training level in a figure's title."""


def command_of(results: dict[str, Any]) -> str:
    c = results["config"]
    extra = f" --backend {c['backend']} --workers {c['workers']}" \
        if c["backend"] != "serial" else ""
    return f"shapeform reproduce --budget {c['budget']['name']} --out DIR{extra}"


def _interval(r: dict[str, Any]) -> str:
    return f"{fmt(r['after_mean'])} [{fmt(r['after_ci_low'])}, {fmt(r['after_ci_high'])}]"


def _limit_cells(mine: list[dict[str, Any]]) -> tuple[str, str]:
    """The row's limit and every seed's exact distance above it ("-": no limit here)."""
    if mine[0]["limit"] in ("", None):
        return "-", "-"
    return (fmt(mine[0]["limit"]),
            "; ".join(f"{100 * r['above_limit']:+.1f} %" for r in mine))


PAPER_TABLE2 = {"square4": ("44", "100"), "line4": ("37", "82")}
"""Table II's steps to goal at beta 0.5 and 0.9."""
PRESET_TITLES = {"defaults": "our defaults", "paper": "the paper preset (`--preset paper`)"}


def table1_section(table: list[dict[str, Any]]) -> list[str]:
    out: list[str] = []
    presets = list(dict.fromkeys(r.get("preset", "defaults") for r in table))
    for k, preset in enumerate(presets):
        mine = [r for r in table if r.get("preset", "defaults") == preset]
        out += _table1_part(mine, preset, intro=k == 0)
    short = {"defaults": "our defaults", "paper": "paper preset"}
    head2 = ("shape", "paper: beta 0.5 / 0.9", *(f"{short[p]}, beta {b}" for p in presets
                                                  for b in ("0.5", "0.9")))
    lines2 = []
    for shape in ("square4", "line4"):
        cells = [shape, " / ".join(PAPER_TABLE2[shape])]
        for preset in presets:
            for beta in ("0.5", "0.9"):
                rows = [r for r in table if r["shape"] == shape and r["beta"] == beta
                        and r.get("preset", "defaults") == preset]
                cells.append("; ".join(_interval(r) for r in rows) or "-")
        lines2.append(cells)
    return out + ["## Table II: the GPOMDP discount beta", "",
                  ("Table II's claim is about how the paper's algorithm converges, so it is "
                   "measured at the paper preset as well as at our defaults, each seed for "
                   "Table I's training time."), "", markdown_table(head2, lines2), ""]


def _table1_part(table: list[dict[str, Any]], preset: str, intro: bool) -> list[str]:
    """Table I at one preset (``intro``: with the paragraph that explains the columns)."""
    head = ("shape", "world", "paper: before", "ours: before", "paper: after",
            "ours: after per seed, mean [95 % CI]", "limit (exact)",
            "ours above the limit, per seed", "paper: time", "ours: training time")
    lines, main = [], [r for r in table if r["beta"] == "0.9"]
    for shape in dict.fromkeys(r["shape"] for r in main):
        mine = [r for r in main if r["shape"] == shape]
        censored = mine[0]["before_censored"]
        before = fmt(mine[0]["before_mean"]) + (f" ({censored} censored: a lower bound)"
                                                 if censored else "")
        lines.append((shape, mine[0]["world"], mine[0]["paper_before"], before,
                      mine[0]["paper_after"], "; ".join(_interval(r) for r in mine),
                      *_limit_cells(mine), mine[0]["paper_time"],
                      " / ".join(f"{r['train_seconds']:,.0f} s" for r in mine)))
    text = ("Mean steps to goal over the final evaluation's random starts, with a 95 % "
            "interval (mean +- 1.96 standard errors) per seed; \"before\" is the untrained "
            "group. Censored episodes count at the step cap (the mean is then a lower "
            "bound). The limit is the best memoryless policy's exact steps to goal "
            "(`shapeform exact --optimize`: continuations from the uniform policy and "
            "from random tables, the groups' kind of table), "
            "where the task's chain fits in memory; a seed's distance above it is "
            "its policy's exact value against it. Every group's policy is in `policies/` "
            "and listed in `table1.csv` with its evaluation's step cap (`max_steps`): "
            "`shapeform eval --policy DIR/POLICY --episodes 2000 --max-steps MAX_STEPS "
            "--seed 1` re-evaluates it on new starts.") if intro else (
            "The same rows trained for the same time with `--preset paper` (no exact "
            "limits: one table per agent).")
    return [f"## Table I: steps to goal before and after training, {PRESET_TITLES[preset]}",
            "", text, "", markdown_table(head, lines), ""]


PEERS_BEFORE = "## Fig. 1:"
"""The section the deep-RL peers' section stands before (after Tables I and II)."""


def peers_section(results: dict[str, Any]) -> list[str]:
    """The deep-RL peers (``studies.deeprl_peers``): the committed runs recorded in
    ``results["deeprl"]`` (read now from ``deeprl_peers.COMMITTED`` for results without
    them), beside this reproduction's Table I."""
    peers = results["deeprl"] if "deeprl" in results else deeprl_peers.collect()
    return deeprl_peers.section(peers, results["table1"])


def embed(path: Path, depth: int) -> list[str]:
    """A study's markdown summary inside the report: its title dropped, its headings
    moved ``depth`` levels down."""
    if not path.is_file():
        return [f"(missing: `{path.name}`)", ""]
    lines = path.read_text(encoding="utf-8").splitlines()
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    return ["#" * depth + line if line.startswith("#") else line for line in lines] + [""]


def levels_section(root: Path, results: dict[str, Any]) -> list[str]:
    levels = {k: v for k, v in results["levels"].items() if k != "figures"}
    head = ("level", "gradient ascent: configuration changes", "GA training (longest)",
            "GA simulated steps per group (mean)", "HQL training (longest)", "GA pooled median", "HQL pooled median",
            "GA worst obstacle world", "HQL worst obstacle world")
    lines = []
    for level, data in levels.items():
        pm, om = data["consistency"]["per_method"], data["obstacles"]["per_method"]
        changes = ", ".join(f"{k}={v}" for k, v in data["overrides"].items()
                            if k not in results["config"]["budget"]["train"])
        lines.append((LEVEL_WORDS[level], changes, f"{data['pg_seconds']:,.1f} s",
                      f"{data.get('pg_simulated', float('nan')):,.0f}",
                      f"{data['hql_seconds']:,.1f} s", fmt(pm["gpomdp"]["pooled_median"]),
                      fmt(pm["hql"]["pooled_median"]), om["gpomdp"]["worst_world"],
                      om["hql"]["worst_world"]))
    figs = results["levels"]["figures"]
    out = ["## Figs. 5-7: consistency and unseen obstacles, at two training levels", "",
           ("The paper trained its gradient-ascent groups for 10 iterations of Algorithm 1 "
            "(\"about 12,000,000 computations toward gradient estimates\" per agent, "
            "\"about 40\" updates) and HQL for 5,000,000 steps. Level (a) repeats that; "
            "level (b) gives gradient ascent our defaults and at least HQL's wall-clock "
            "time, so that neither method is compared under-trained. Each claim gets a "
            "verdict at each level (the claims table)."), "",
           markdown_table(head, lines), ""]
    for level in levels:
        suffix = "" if level == "paper" else f"-{level}"
        out += [f"### Level {LEVEL_WORDS[level]}", "",
                f"![Fig. 5, level {level}]({figs['fig5' + suffix]})", "",
                f"![Fig. 7, level {level}]({figs['fig7' + suffix]})", ""]
        for study in ("consistency", "obstacles"):
            out += [f"#### {study.capitalize()} (`studies/{level}/{study}/summary.md`)", ""]
            out += embed(root / "studies" / level / study / "summary.md", 3)
    shown = figs.get("fig6_groups", [])
    text = "; ".join(
        f"{LABELS_SHORT[m]} group 0 of level {shown[0]['level']}: " + ", ".join(
            f"{g['world']} {g['unfinished']} of {g['episodes']}" for g in shown
            if g["method"] == m) for m in dict.fromkeys(g["method"] for g in shown))
    out += ["### Fig. 6: the obstacle worlds and the formations groups ended in most often",
            "", (f"Each row is one group, its corner worlds drawn at its preferred corner; each "
                 "panel counts where the group's episodes formed the square. Episodes that "
                 f"never finished (censored at the cap): {text or '-'}."), "",
            f"![Fig. 6]({figs['fig6']})", ""]
    return out


LABELS_SHORT = {"gpomdp": "gradient ascent", "hql": "HQL"}


def fig2_section(results: dict[str, Any]) -> list[str]:
    """Fig. 2 at the paper preset: each run's per-iteration evaluations, the median of the
    final ones, and whether any seed ran away (an evaluation after iteration 5 over 10x the
    seed's best so far)."""
    runs = results.get("fig2_paper", [])
    out = ["## Fig. 2: learning curves from the untrained group on", "",
           ("Solid: Table I's runs at our defaults (time-limited). Dashed: the paper preset "
            "(`--preset paper`) for the paper's 30 (line4) and 20 (ring8) iterations. Black "
            "crosses: the ends of the paper's own curves, read off its plot (about 1e4 to "
            "25 for line4, 1e5 to 5e3 for ring8)."), "", "![Fig. 2](figures/fig2.png)", ""]
    if not runs:
        return out
    head = ("shape", "seeds", "last per-iteration evaluation per seed",
            "median of the last", "final evaluation (best policy) per seed",
            "seeds that ran away after iteration 5", "paper (read off Fig. 2)")
    lines = []
    for shape in dict.fromkeys(r["shape"] for r in runs):
        mine = [r for r in runs if r["shape"] == shape]
        last = [r["curve"][-1] for r in mine]
        away = 0
        for r in mine:
            best = math.inf
            for i, v in enumerate(r["curve"], start=1):
                away_here = i > 5 and v > 10 * best
                best = min(best, v)
                if away_here:
                    away += 1
                    break
        lines.append((shape, len(mine), ", ".join(fmt(v) for v in last),
                      fmt(float(np.median(last))),
                      ", ".join(fmt(r["final_mean"]) + (f" ({r['final_censored']} censored)"
                                                       if r["final_censored"] else "")
                                for r in mine), away,
                      {"line4": "about 25 after 30", "ring8": "about 5,000 after 20"}.get(
                          shape, "-")))
    return out + ["The paper preset's runs:", "", markdown_table(head, lines), ""]


def factorial_section(root: Path, results: dict[str, Any]) -> list[str]:
    """Level (b) taken apart: the factorial's table and what its numbers say."""
    data = results.get("factorial")
    if not data:
        return []
    summary = data["summary"]
    order = sorted(summary, key=lambda a: summary[a]["obstacle_censored_share"])
    head = ("arm", "smallest P(chosen) over its groups", "mean P(chosen)", "mean floor",
            "mean entropy (nats)", "obstacle worlds: censored", "empty world: censored",
            "obstacle worlds: mean of group means")
    lines = [(a, f"{summary[a]['min_chosen']:.4f}", f"{summary[a]['mean_chosen']:.3f}",
              f"{summary[a]['mean_floor']:.2e}", f"{summary[a]['mean_entropy']:.3f}",
              f"{100 * summary[a]['obstacle_censored_share']:.1f} %",
              f"{100 * summary[a]['empty_censored_share']:.1f} %",
              fmt(summary[a]["obstacle_mean"])) for a in order]
    ent = [summary[a]["mean_entropy"] for a in order]
    cen = [summary[a]["obstacle_censored_share"] for a in order]
    rho = _spearman(ent, cen)
    least, most = order[0], order[-1]
    text = (f"Ordered by the share of obstacle-world episodes censored, from {least} "
            f"({100 * summary[least]['obstacle_censored_share']:.1f} %) to {most} "
            f"({100 * summary[most]['obstacle_censored_share']:.1f} %). Across the arms, the "
            f"rank correlation of mean entropy with that share is {rho:+.2f} (negative: the "
            "more deterministic arms deadlock more).")
    return (["## Level (b) taken apart", "", text, "", markdown_table(head, lines), ""]
            + embed(root / "studies" / "factorial" / "factorial.md", 2))


def _spearman(a: list[float], b: list[float]) -> float:
    if len(a) < 3:
        return math.nan
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def differences(items: list[claims.Claim], results: dict[str, Any]) -> list[str]:
    """Where ours differ from the paper's, and why where an experiment shows it."""
    out = ["## Where our results differ from the paper's", ""]
    missed = [c for c in items if c.verdict != claims.HOLDS]
    if not missed:
        return out + ["Every claim holds here.", ""]
    verdicts = {c.id: c.verdict for c in items}
    for c in missed:
        why = ""
        for a, b in (("-paper", "-plateau"), ("-plateau", "-paper")):
            if c.id.endswith(a) and verdicts.get(c.id[: -len(a)] + b) == claims.HOLDS:
                why = (" At the other training level it holds; the levels differ in the "
                       "learner's settings as well as in training time (see 'Level (b) "
                       "taken apart').")
        out.append(f"- **{c.id}** ({c.verdict}): {c.claim}. Paper: {c.paper}; ours: "
                   f"{c.ours}.{why}")
    rows = results["ablation"]["rows"]
    carried = [f"{r['label']} on {r['shape']} (x{r['factor']:.2f})" for r in rows
               if r["carries"]]
    if carried:
        out += ["", ("Why our Table I differs from the paper's (the ablation, equal "
                     f"wall-clock time): the changes that carry it are {'; '.join(carried)}.")]
    return out + [""]


BEYOND = (
    ("What real robots need", "docs/requirements.md",
     "shapeform study requirements --out docs/requirements/study --backend processes",
     ("Table I's trained groups, the robust and the HQL square4 groups, and square4 groups "
      "trained with each perturbation, under slips, sensor misses and ghosts, wall misses, "
      "asynchrony and stalls at 0-20 %: the largest level each still works at, and what a "
      "robot builder must guarantee")),
)
"""Studies beyond the paper: (title, the committed page in the repository, the command
that made it, what it measures). The report links to them; the reproduction does not
rerun them."""


def beyond_section() -> list[str]:
    """The studies beyond the paper, each a link to its committed page."""
    out = ["## Studies beyond the paper", "",
           ("Not part of the reproduction and not rerun by it: each is committed in the "
            "repository with the command that made it."), ""]
    for title, page, command, what in BEYOND:
        out.append(f"- **{title}**: [{page}]({page}) (in the repository; `{command}`): "
                   f"{what}.")
    return out + [""]


def report_markdown(out: Path, results: dict[str, Any], items: list[claims.Claim]) -> str:
    c, t = results["config"], results["seconds"]
    ep = results["figures"]["episode"]
    abl = results["ablation"]
    lines = [f"# {TITLE}", "",
             (f"Budget **{c['budget']['name']}** (Table I times x {c['budget']['time_scale']:g}, "
              f"seeds {', '.join(map(str, c['budget']['seeds']))}), commit "
              f"`{c['commit'] or 'unknown'}`, backend {c['backend']}; made by `"
              f"{command_of(results)}` (this invocation: {t['total']:,.0f} s, reusing any "
              "finished run folders). Every number below is measured by that command; the "
              "verdicts are computed from them (`claims.csv`). The paper's figures for its "
              "Figs. 2, 5 and 7 are *read off its plots* (the text does not carry them), so "
              "they are approximate; its tables' figures are quoted."), "",
             "## Claims", "",
             markdown_table(("claim", "section", "paper", "ours", "verdict"),
                            [(x.claim, x.section, x.paper, x.ours, f"**{x.verdict}**")
                             for x in items]), ""]
    lines += differences(items, results)
    lines += table1_section(results["table1"])
    lines += peers_section(results)
    lines += ["## Fig. 1: eight agents forming a square, and some agents' views", "",
              "![Fig. 1](figures/fig1.png)", "",
              *fig2_section(results),
              *(embed(out / "fidelity" / "README.md", 1)
                if (out / "fidelity" / "README.md").is_file() else []),
              "## Fig. 3: where trained groups of 2, 4 and 5 agents form their shape", "",
              "![Fig. 3](figures/fig3.png)", ""]
    if ep:
        lines += ["## Fig. 4: one square4 episode, each agent's chosen action", "",
                  (f"Policy `{ep['policy']}`, seed {ep['seed']}: {ep['steps']} steps"
                   f"{'' if ep['reached'] else ' (not formed within the cap)'}."), "",
                  "![Fig. 4](figures/fig4.png)", "",
                  ("The same episode, animated (`shapeform show --policy "
                  f"{ep['policy']} --seed {ep['seed']} --out episode.gif`):"), "",
                  "![episode](figures/episode.gif)", ""]
    lines += levels_section(out, results)
    lines += factorial_section(out, results)
    lines += ["## Section V-C: model-based planners against a learned policy", "",
              "![V-C](figures/modelbased.png)", ""]
    lines += embed(out / "studies" / "modelbased" / "modelbased.md", 1)
    lines += ["## Ablation: what makes our Table I", "",
              ablation.markdown(abl["rows"], abl["seconds"]),
              *([("Every run of every step also had "
                  + ", ".join(f"`{k}={v}`" for k, v in abl["changes"].items())
                  + " (this budget's smaller evaluations and cap on T)."), ""]
                if abl.get("changes") else []),
              "![ablation](figures/ablation.png)", "",
              *([ablation.obstacle_markdown(abl["obstacles"])] if abl.get("obstacles") else []),
              *beyond_section(),
              "## Time per stage", "",
              markdown_table(("stage", "seconds"),
                             [(k, f"{v:,.0f}") for k, v in t.items()]), ""]
    return "\n".join(lines)


def write_report(out: Path, results: dict[str, Any]) -> list[Path]:
    """Write ``claims.csv``, ``report.md`` and ``report.html``; returns their paths."""
    source = out / "studies" / "modelbased" / "modelbased.png"
    if source.is_file():
        shutil.copyfile(source, out / "figures" / "modelbased.png")
    items = claims_text.claims(results, command_of(results))
    write_csv(out / "claims.csv", claims.header(), claims.rows(items))
    text = report_markdown(out, results, items)
    write_text_atomic(out / "report.md", text)
    write_text_atomic(out / "report.html", to_html(text, out, TITLE))
    return [out / "report.md", out / "report.html", out / "claims.csv"]
