"""The parts of ``shapeform reproduce`` that issue 21 added: Fig. 2 at the paper preset,
the paper preset's fields under a budget, level (b) taken apart, section V-C at equal
information, and the shipping of every evaluated policy."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from shapeform.decpomdp.model import shape_formation_model
from shapeform.learn import rundir
from shapeform.learn.config import TrainConfig, preset_changes
from shapeform.learn.run import train_job
from shapeform.parallel import make_executor
from shapeform.policy import load_policy, save_policy
from shapeform.studies import factorial, modelbased, roles, table1
from shapeform.studies.equal_info import blind_start_value
from shapeform.studies.reporting import write_csv
from shapeform.studies.reproduce_report import LEVELS
from shapeform.world import load_shape, load_world

Budget = Any
"""``studies.reproduce.Budget`` (not imported: ``reproduce`` imports this module)."""

V_C_3X3_POLICY = "policies/line2-3x3-seed0.npz"
"""Section V-C's line2 policy in 3x3 (trained by the reproduction; 5x5's is Table I's)."""
EVALUATIONS = Path("runs") / "evaluations"
"""Where the reproduction keeps its groups' obstacle-world evaluations
(``studies.groups.evaluate_group``'s cache): both levels' obstacle studies evaluate the same
HQL and untrained groups, and the factorial level (b)'s groups, on the same starts."""


def paper_changes(b: Budget) -> dict[str, Any]:
    """The paper preset's fields (``--preset paper``) under the budget's (the smoke
    budget's smaller searches and evaluations; the quick and paper budgets set only one
    chain, as the preset does), with the budget's fixed ``T`` (the paper's 300,000 but for
    the smoke budget)."""
    return {**preset_changes("paper"), **b.train, "estimate_steps": b.ablation_fixed_t}


def fig2_jobs(out: Path, b: Budget) -> tuple[list[tuple[str, int]], list[tuple[TrainConfig, str]]]:
    """Fig. 2's runs at the paper preset: their (shape, seed) and (configuration, folder)."""
    jobs, keys = [], []
    for shape, iterations, seeds in b.fig2_runs:
        for seed in seeds:
            config = TrainConfig.from_flat(
                {**paper_changes(b), "shape": shape, "world": table1.ROWS[shape].world,
                 "seed": seed, "iterations": iterations}, "Fig. 2 at the paper preset")
            jobs.append((config, str(out / "runs" / "fig2-paper" / f"{shape}-seed{seed}")))
            keys.append((shape, seed))
    return keys, jobs


def run_fig2_paper(out: Path, b: Budget, execution: dict, log,
                   table: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Fig. 2 at the paper preset: line4 in 7x7 and ring8 in 5x5 for the paper's
    iterations and the budget's seeds (``fig2_runs``), one run per worker. Returns one dict a run:
    shape, world, seed, folder, the untrained mean (``table``'s), every per-iteration
    evaluation, and the final evaluation."""
    keys, jobs = fig2_jobs(out, b)
    with make_executor(**execution) as executor:
        summaries = executor.map(train_job, jobs, on_result=lambda i, r: log(
            f"Fig. 2, paper preset, {keys[i][0]} seed {keys[i][1]}: "
            f"{r[0]['steps_to_goal_mean']:.1f} after {r[0]['iterations']} iterations"))
    before = {r["shape"]: r["before_mean"] for r in table}
    rows = []
    for (shape, seed), (config, folder), (summary, _) in zip(keys, jobs, summaries):
        curve = [r["eval_steps_mean"] for r in rundir.read_history(folder)]
        rows.append({"shape": shape, "world": config.world, "seed": seed, "folder": folder,
                     "before_mean": before[shape], "curve": curve,
                     "final_mean": summary["steps_to_goal_mean"],
                     "final_censored": summary["censored"]})
    return rows


def run_level_b_apart(out: Path, b: Budget, execution: dict, log,
                      levels: dict[str, Any]) -> dict[str, Any]:
    """The factorial on the obstacle study (``studies.factorial``): the paper preset
    trained as long as level (b), level (b) itself (its groups reused), and level (b) with
    one change each, ``b.obstacle_groups`` groups each, the same seeds and starts."""
    plateau = levels["plateau"]["overrides"]
    paper = {**paper_changes(b), "iterations": 0, "time_limit": plateau["time_limit"]}
    arm_list = factorial.arms(paper, plateau)
    rows = factorial.run_factorial(
        out / "studies" / "factorial", arm_list, b.obstacle_groups, b.study_episodes, 0,
        b.study_max_steps, b.corner_episodes, out / "runs" / "factorial",
        make_executor(**execution), log, reuse={"ours": Path(levels["plateau"]["runs_dir"])},
        cache=out / EVALUATIONS)
    return {"rows": rows, "arms": [asdict(a) for a in arm_list],
            "summary": factorial.arm_summary(rows)}


ROLE_MAX_STEPS = 100_000
"""The step cap of the together/apart/copies evaluations (a made-up group may deadlock:
its censored episodes are counted)."""


def run_roles(b: Budget, levels: dict[str, Any]) -> dict[str, Any]:
    """Per training level, ``studies.roles`` on its Fig. 5 gradient-ascent groups (each at
    its preferred corner): table distances together and apart, the together/apart/copies
    groups on ``b.study_episodes`` starts, and each group's places over
    ``b.corner_episodes`` episodes."""
    out = {}
    for level in LEVELS:
        runs_dir = Path(levels[level]["runs_dir"])
        members = [roles.Member(g["group"], g["preferred_corner"],
                                load_policy(runs_dir / f"gpomdp-{g['group']}" / rundir.POLICY))
                   for g in levels[level]["consistency"]["per_group"]
                   if g["method"] == "gpomdp"]
        out[level] = roles.study(members, b.study_episodes, 0,
                                 min(ROLE_MAX_STEPS, b.study_max_steps), b.corner_episodes)
    return out


def run_equal_information(b: Budget, policies: dict[str, str]) -> list[dict[str, Any]]:
    """Section V-C at equal information (``studies.equal_info``): per world and horizon the
    policy's exact value with its first action blind to the start state, and the model's
    size (states, transitions)."""
    out = []
    for world, path in policies.items():
        model = shape_formation_model(load_world(world), load_shape("line2"))
        probs, _ = modelbased.policy_probabilities(path, model)
        for h in b.modelbased_horizons:
            out.append({"world": world, "horizon": h, "policy": path,
                        "blind_value": blind_start_value(model, probs, h),
                        "states": model.n_states, "transitions": len(model.trans[0])})
    return out


def ship_policies(out: Path, results: dict[str, Any]) -> list[dict[str, str]]:
    """Copy every policy the report evaluates besides Table I's (already in
    ``policies/``) into ``out/policies`` (compressed; a shared table stored once:
    ``policy.save_policy``): the Fig. 5-7 groups of both levels, the factorial's groups, the
    paper preset's Fig. 2 runs and the V-C 3x3 policy; list them all in
    ``policies/index.csv`` (file, what it is, the run folder it came from)."""
    items = [(r["policy"], (f"Table I/II {r['shape']} beta {r['beta']} {r['preset']} seed "
              f"{r['seed']}"), r["folder"]) for r in results["table1"]]
    for level in LEVELS:
        runs_dir = Path(results["levels"][level]["runs_dir"])
        for folder in sorted(runs_dir.glob("*-*")):
            if rundir.is_finished(folder):
                items.append((f"policies/{level}/{folder.name}.npz",
                              f"Figs. 5-7 level {level} {folder.name}", str(folder)))
    for arm in results.get("factorial", {}).get("arms", []):
        for r in results["factorial"]["rows"]:
            if r["arm"] == arm["name"] and r["world"] == "7x7":
                folder = (Path(results["levels"]["plateau"]["runs_dir"]) if arm["name"] == "ours"
                          else out / "runs" / "factorial" / arm["name"]) / f"gpomdp-{r['group']}"
                items.append((f"policies/factorial/{arm['name']}-{r['group']}.npz",
                              f"level (b) taken apart: {arm['name']} group {r['group']}",
                              str(folder)))
    for r in results.get("fig2_paper", []):
        items.append((f"policies/fig2-paper/{r['shape']}-seed{r['seed']}.npz",
                      f"Fig. 2 paper preset {r['shape']} seed {r['seed']}", r["folder"]))
    items.append((V_C_3X3_POLICY, "section V-C line2 3x3", str(out / "runs" / "line2-3x3")))
    for name, _, folder in items:
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        save_policy(out / name, load_policy(Path(folder) / rundir.POLICY))
    write_csv(out / "policies" / "index.csv", ("file", "what", "run_folder"),
              [(n, w, str(Path(f).relative_to(out)) if Path(f).is_relative_to(out) else f)
               for n, w, f in items])
    return [{"file": n, "what": w} for n, w, _ in items]
