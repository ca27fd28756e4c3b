"""The whole paper with one command: ``shapeform reproduce --out DIR --budget NAME``.

``reproduce(out, budget)`` runs every experiment of the paper at one of the ``BUDGETS``
and writes one report (``studies.reproduce_report``) with the paper's value beside ours:

1. Tables I and II (``studies.table1``), every row and seed; the policies are copied,
   compressed, to ``DIR/policies`` and listed in ``DIR/table1.csv``;
2. the drawn figures (``shapeform.figures``): Fig. 1, Fig. 2 (learning curves from the
   untrained group on), Fig. 3 (where trained groups of 2, 4 and 5 agents form), Fig. 4
   (a filmstrip of square4) and an animation;
3. the comparisons of Figs. 5-7 (``studies.consistency``, ``studies.obstacles``) at two
   training levels of gradient ascent: ``paper`` (Algorithm 1 as the paper ran it, the
   ablation's step 0: per-agent schedule, one table per agent, a fixed T, none of our
   safeguards, 10 iterations) and ``plateau`` (our defaults
   for the Table I time of square4, and never less than the slowest HQL group took); the
   HQL groups are trained once and serve both levels;
4. section V-C (``studies.modelbased``), with a line2 policy trained in 3x3 and Table I's
   line2 policy in 5x5;
5. the ablation (``studies.ablation``);
6. the claims (``studies.claims``), ``report.md``, ``report.html`` and ``config.json``.

Every training goes through ``learn.run.ensure_trained``: run again, ``reproduce`` reuses
the finished run folders under ``DIR/runs`` and resumes an unfinished one, so an
interrupted reproduction continues where it stopped. ``log`` gets a line per stage and
per run as it ends.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from shapeform.atomic import write_json_atomic
from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.learn.config import ONE_CHAIN, VERSION_0_1, TrainConfig
from shapeform.learn.run import ensure_trained, train_job
from shapeform.parallel import make_executor
from shapeform.policy import load_policy, save_policy
from shapeform.studies import (
    ablation,
    consistency,
    deeprl_peers,
    frame,
    modelbased,
    obstacles,
    table1,
)
from shapeform.studies.limits import Limit, exact_value, limit
from shapeform.studies.reporting import write_csv
from shapeform.studies.reproduce_figures import draw_comparison_figures, draw_table_figures
from shapeform.studies.reproduce_more import (
    EVALUATIONS,
    V_C_3X3_POLICY,
    fig2_jobs,
    paper_changes,
    run_equal_information,
    run_fig2_paper,
    run_level_b_apart,
    run_roles,
    ship_policies,
)
from shapeform.studies.reproduce_report import LEVEL_TITLES, LEVEL_WORDS, LEVELS, write_report
from shapeform.world import load_shape

PAPER_BEFORE = {"line2": "27", "square4": "9,290", "line4": "9,361", "plus5": "75,896",
                "ring8": "129,504"}
"""Table I's "before training" column."""
PAPER_TABLE2 = {"square4": {"0.5": "44", "0.9": "100"}, "line4": {"0.5": "37", "0.9": "82"}}
TABLE2_BETA = 0.5
TABLE_PRESETS = ("defaults", "paper")
"""Tables I and II are measured at our defaults and at the paper preset."""
TABLE1_COLUMNS = ("shape", "world", "seed", "beta", "preset", "policy", "before_mean", "after_mean",
                  "after_sem", "after_ci_low", "after_ci_high", "censored", "episodes",
                  "max_steps", "train_seconds", "iterations", "paper_before", "paper_after",
                  "paper_table2", "paper_time", "limit", "exact_after", "above_limit")


@dataclass(frozen=True)
class Budget:
    """How big every experiment of a reproduction is."""

    name: str
    time_scale: float
    """Table I's time limits times this."""
    seeds: tuple[int, ...]
    train: dict[str, Any] = field(default_factory=dict)
    """Flat ``TrainConfig`` fields every training run of the reproduction gets: one chain
    per estimate (``ONE_CHAIN``, as the committed reproduction ran; its groups already run
    one per worker) and, for the small budgets, smaller estimates and evaluations."""
    before_episodes: int = 1000
    groups: int = 5
    obstacle_groups: int = 3
    study_episodes: int = 100
    study_max_steps: int = 10_000_000
    hql_steps: int = 5_000_000
    paper_iterations: int = 10
    corner_episodes: int = 500
    figure_episodes: int = 1000
    ablation_seconds: float = 300.0
    ablation_seeds: tuple[int, ...] = (0, 1, 2)
    ablation_shapes: tuple[str, ...] = ablation.ABLATION_SHAPES
    ablation_fixed_t: int = ablation.PAPER_FIXED_T
    ablation_obstacle_episodes: int = 100
    """Random starts per world when the ablation's square4 runs are scored on the obstacle
    study."""
    ablation_changes: dict[str, Any] = field(default_factory=dict)
    """Flat fields of the ablation's runs (on top of ``train``): smaller evaluations (its
    untrained-like early groups make full evaluations the bulk of its time) and, for a
    short budget, a cap on T (``t_max``) under which one iteration of adaptive T at a
    barely trained ring8 fits the budget. Every step of the ablation gets the same."""
    paper_rows: tuple[str, ...] = tuple(table1.ROWS)
    """Table I's rows trained at the paper preset too (Table II's at both betas)."""
    fig2_runs: tuple[tuple[str, int, tuple[int, ...]], ...] = (
        ("line4", 30, (0, 1, 2, 3, 4)), ("ring8", 20, (0, 1, 2)))
    """Fig. 2 at the paper preset: the shapes, their iterations (the paper's) and seeds."""
    modelbased_horizons: tuple[int, ...] = tuple(range(1, 9))
    modelbased_seconds: float = 600.0
    line2_3x3_seconds: float = 60.0


_SMALL = {"t_min": 5_000, "t_max": 40_000, "max_brackets": 3, "eval_episodes": 20,
          "eval_budget": 200_000, "final_eval_episodes": 100, "eval_max_steps": 20_000}
BUDGETS = {
    "smoke": Budget("smoke", time_scale=0.002, seeds=(0,), train={**_SMALL, **ONE_CHAIN},
                    before_episodes=50,
                    groups=2, obstacle_groups=1, study_episodes=20, study_max_steps=20_000,
                    hql_steps=20_000, paper_iterations=1, corner_episodes=30,
                    figure_episodes=50, ablation_seconds=0.3, ablation_seeds=(0,),
                    ablation_shapes=("square4",), ablation_fixed_t=20_000,
                    fig2_runs=(("line4", 1, (0,)), ("ring8", 1, (0,))),
                    ablation_obstacle_episodes=5, paper_rows=("square4",),
                    modelbased_horizons=(1, 2), modelbased_seconds=0.4,
                    line2_3x3_seconds=0.5),
    "quick": Budget("quick", time_scale=0.1, seeds=(0, 1, 2), train=dict(ONE_CHAIN),
                    before_episodes=300,
                    groups=5, obstacle_groups=3, study_episodes=100,
                    study_max_steps=1_000_000, hql_steps=5_000_000, corner_episodes=300,
                    figure_episodes=500, ablation_seconds=10.0, ablation_obstacle_episodes=30,
                    paper_rows=("line2", "square4", "line4"),
                    fig2_runs=(("line4", 30, (0, 1, 2, 3, 4)), ("ring8", 20, (0,))),
                    ablation_changes={"eval_episodes": 50, "eval_budget": 200_000,
                                      "final_eval_episodes": 300, "eval_max_steps": 200_000,
                                      "t_max": 2_000_000},
                    modelbased_horizons=(1, 2, 3), modelbased_seconds=10.0,
                    line2_3x3_seconds=10.0),
    "paper": Budget("paper", time_scale=1.0, seeds=(0, 1, 2), train=dict(ONE_CHAIN)),
}


def _progress(log: Callable[[str], None], stages: list[str]) -> Callable[[str], None]:
    """A logger of stages: ``[k/N] name`` with the time since the reproduction began."""
    began = time.perf_counter()

    def stage(name: str) -> None:
        log(f"[{stages.index(name) + 1}/{len(stages)}] {name} "
            f"(at {time.perf_counter() - began:.0f} s)")

    return stage


PRETRAIN = "the independent runs, longest first"
STAGES = [PRETRAIN, "Tables I and II", "Figs. 1-4 and the animation", "Figs. 5-7 at two levels",
          "level (b) taken apart", "section V-C", "ablation", "claims and report"]


def reproduce(out: str | Path, budget: str = "smoke", backend: str = "serial",
              workers: int = 0, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every experiment at ``budget`` into ``out``; returns the results."""
    if budget not in BUDGETS:
        raise ShapeformError(f"unknown budget {budget!r} (use {'|'.join(BUDGETS)})")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ShapeformError(f"{out}: exists and is not a folder")
    b = BUDGETS[budget]
    stage = _progress(log, STAGES)
    began = time.perf_counter()
    results: dict[str, Any] = {"budget": asdict(b), "seconds": {}}

    def timed(name: str, fn: Callable[[], Any]) -> Any:
        stage(name)
        start = time.perf_counter()
        value = fn()
        results["seconds"][name] = time.perf_counter() - start
        return value

    execution = {"backend": backend, "workers": workers}
    results["pretrain"] = timed(PRETRAIN, lambda: pretrain(out, b, execution, log))
    results["table1"] = timed(STAGES[1], lambda: run_tables(out, b, execution, log))
    results["fig2_paper"] = run_fig2_paper(out, b, execution, log, results["table1"])
    results["figures"] = timed(STAGES[2], lambda: draw_table_figures(
        out, [r for r in results["table1"] if r["preset"] == "defaults"],
        b.figure_episodes, b.train.get("eval_max_steps"), results["fig2_paper"]))
    results["levels"] = timed(STAGES[3], lambda: run_levels(out, b, execution, log))
    results["roles"] = run_roles(b, results["levels"])
    results["factorial"] = timed(STAGES[4], lambda: run_level_b_apart(
        out, b, execution, log, results["levels"]))
    results["modelbased"] = timed(STAGES[5], lambda: run_modelbased(out, b, log))
    results["modelbased_equal"] = run_equal_information(b, {
        "3x3": str(out / V_C_3X3_POLICY),
        "5x5": str(out / "policies" / "line2-beta0.9-seed0.npz")})
    results["ablation"] = timed(STAGES[6], lambda: run_ablation(out, b, execution, log))
    results["policies"] = ship_policies(out, results)
    results["deeprl"] = deeprl_peers.collect()  # committed, not run here
    stage(STAGES[7])
    results["seconds"]["total"] = time.perf_counter() - began
    results["config"] = {"out": str(out), "budget": asdict(b), **execution,
                         "commit": rundir_commit()}
    write_json_atomic(out / "config.json", results["config"])
    write_json_atomic(out / "results.json", _json_safe(results))
    written = write_report(out, results)
    log(f"wrote {', '.join(str(p) for p in written)} in "
        f"{time.perf_counter() - began:.0f} s")
    return results


def rundir_commit() -> str:
    """The source's git commit (read-only ``git rev-parse``), or '' outside a clone."""
    try:
        done = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return ""
    return done.stdout.strip() if done.returncode == 0 else ""


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


# --- one pool for the runs that depend on nothing ---------------------------------------

def table_settings(b: Budget) -> list[tuple[str, float | None, tuple[str, ...], dict[str, Any]]]:
    """Tables I and II's settings: (preset, beta or None for the default 0.9, rows, flat
    changes): Table I's rows at beta 0.9 and Table II's at ``TABLE2_BETA``, each at our
    defaults (every row) and at the paper preset (``b.paper_rows``)."""
    settings = []
    for preset in TABLE_PRESETS:
        for beta, shapes in ((None, tuple(table1.ROWS) if preset == "defaults"
                              else b.paper_rows), (TABLE2_BETA, tuple(PAPER_TABLE2))):
            changes = paper_changes(b) if preset == "paper" else dict(b.train)
            if beta is not None:
                changes["beta"] = beta
            settings.append((preset, beta, shapes, changes))
    return settings


def line2_3x3_config(b: Budget) -> TrainConfig:
    """Section V-C's line2 policy in 3x3: its run's configuration."""
    return TrainConfig.from_flat({**b.train, "shape": "line2", "world": "3x3", "seed": 0,
                                  "time_limit": b.line2_3x3_seconds}, "line2 3x3")


def independent_jobs(out: Path, b: Budget) -> list[tuple[TrainConfig, str]]:
    """Every training run of the reproduction that depends on no other run's result, as
    the parts that use it build it: Tables I and II, Fig. 2 at the paper preset, the
    ablation and V-C's line2 in 3x3. (Figs. 5-7's groups stay with their studies: level
    (b)'s time is HQL's.) Serial inside: each runs on one worker."""
    jobs: list[tuple[TrainConfig, str]] = []
    for _, _, shapes, changes in table_settings(b):
        plan = table1.plan_runs(out / "runs" / "table1", shapes, b.seeds, changes, b.time_scale)
        jobs += [(config, str(folder)) for config, folder in plan.values()]
    jobs += fig2_jobs(out, b)[1]
    jobs += ablation_study(out, b).plan()
    jobs.append((line2_3x3_config(b), str(out / "runs" / "line2-3x3")))
    return [(c.replace(backend="serial", workers=0), f) for c, f in jobs]


def expected_seconds(config: TrainConfig) -> float:
    """A rough cost of a run, to start the longest first: its time limit (and a third more
    for its evaluations), else its iterations at about 3.5 s per iteration of 4 agents at
    ``T`` = 300,000, growing with the square of the agents (each agent's search simulates
    all of them) and with ``T``; an HQL run at about 1 s per million steps."""
    if config.time_limit > 0:
        return 1.33 * config.time_limit
    if config.method == "hql":
        return config.hql.steps / 1e6
    agents = load_shape(config.shape).n
    t = config.gpomdp.estimate_steps or config.gpomdp.t_max
    return config.iterations * 3.5 * (agents / 4) ** 2 * t / 300_000


def pretrain(out: Path, b: Budget, execution: dict, log) -> dict[str, Any]:
    """Train every unfinished run of ``independent_jobs`` in one pool, the longest
    expected first (``expected_seconds``), so that no core waits at the end of a stage
    while the other finishes its last run; the stages then reuse the finished runs (the
    same configurations and folders: the same numbers as training them in the stages).
    Returns how many runs it trained and the seconds it expected."""
    jobs = [j for j in independent_jobs(out, b) if rundir.state(*j) != "finished"]
    jobs.sort(key=lambda j: -expected_seconds(j[0]))
    with make_executor(**execution) as executor:
        executor.map(train_job, jobs, on_result=lambda i, r: log(
            f"{Path(jobs[i][1]).relative_to(out)}: trained "
            f"({r[0]['wall_seconds']:.0f} s training, {r[1]:.0f} s with evaluations)"))
    return {"runs": len(jobs), "expected_seconds": sum(expected_seconds(c) for c, _ in jobs)}


# --- Tables I and II --------------------------------------------------------------------

def run_tables(out: Path, b: Budget, execution: dict, log) -> list[dict[str, Any]]:
    """Train Table I (beta 0.9, the default) and Table II's beta 0.5 rows, each at our
    defaults and at the paper preset (``learn.config.PRESETS["paper"]``, the same time);
    copy the policies to ``out/policies`` and write ``out/table1.csv``; returns one dict a
    run. The exact limits are computed for our defaults' rows (one shared table)."""
    rows, limits = [], {}
    for preset, beta, shapes, changes in table_settings(b):
        with make_executor(**execution) as executor:
            results = table1.train_table1(out / "runs" / "table1", shapes, b.seeds, changes,
                                          b.time_scale, b.before_episodes, executor,
                                          runs_at_once=True, log=log)
        for r in results:
            config = rundir.read_config(r.folder)
            key = (r.shape, config.gpomdp.shared_policy)
            if preset == "defaults" and key not in limits:
                limits[key] = limit(r.shape, r.world, key[1], out / "limits")
            rows.append(table_row(out, r, config, beta, limits.get(key)
                                  if preset == "defaults" else None, preset))
    write_csv(out / "table1.csv", TABLE1_COLUMNS, [[r[k] for k in TABLE1_COLUMNS]
                                                   for r in rows])
    return rows


def table_row(out: Path, r: table1.RunResult, config: TrainConfig, beta: float | None,
              best: Limit | None = None, preset: str = "defaults") -> dict[str, Any]:
    """One trained group (``config``: its run's) as ``table1.csv`` lists it; its policy
    copied (compressed). With the row's limit ``best``: the limit, the policy's exact steps
    to goal and how far (a fraction) it is above the limit; else those three are empty."""
    s = r.summary
    beta_text = f"{config.gpomdp.beta:g}"
    tag = "" if preset == "defaults" else f"-{preset}"
    name = f"policies/{r.shape}-beta{beta_text}{tag}-seed{r.seed}.npz"
    policy = load_policy(Path(r.folder) / rundir.POLICY)
    save_policy(out / name, policy)
    exact = exact_value(r.shape, r.world, policy) if best is not None else None
    half = 1.96 * s["steps_to_goal_sem"]
    row = table1.ROWS[r.shape]
    paper = PAPER_TABLE2[r.shape][beta_text] if beta is not None else row.paper_after
    return {"shape": r.shape, "world": r.world, "seed": r.seed, "beta": beta_text,
            "preset": preset,
            "policy": name, "folder": r.folder, "before_mean": r.before["mean"],
            "before_censored": r.before["censored"], "after_mean": s["steps_to_goal_mean"],
            "after_sem": s["steps_to_goal_sem"],
            "after_ci_low": s["steps_to_goal_mean"] - half,
            "after_ci_high": s["steps_to_goal_mean"] + half, "censored": s["censored"],
            "episodes": s["final_eval_episodes"], "max_steps": config.eval.max_steps,
            "train_seconds": s["wall_seconds"],
            "iterations": s["iterations"], "time_limit": config.time_limit,
            "paper_before": PAPER_BEFORE[r.shape], "paper_after": paper,
            "paper_table2": PAPER_TABLE2.get(r.shape, {}).get(beta_text, ""),
            "paper_time": row.paper_time,
            "limit": best.value if best is not None else "",
            "exact_after": exact if exact is not None else "",
            "above_limit": exact / best.value - 1.0 if exact is not None else ""}


# --- Figs. 5-7 at two training levels ---------------------------------------------------

def level_overrides(level: str, b: Budget, hql_seconds: float) -> dict[str, Any]:
    """The gradient-ascent groups' configuration changes at ``level``."""
    if level == "paper":
        return {**paper_changes(b), "iterations": b.paper_iterations}
    budget = table1.ROWS["square4"].time_limit * b.time_scale
    ours = {k: v for k, v in TrainConfig().flat().items() if k in VERSION_0_1}
    return {**b.train, **ours, "shared_policy": True, "schedule": "joint", "iterations": 0,
            "time_limit": max(budget, hql_seconds)}


def hql_wall_seconds(runs_dir: Path, groups: int) -> float:
    """The longest training time of the HQL groups in ``runs_dir``."""
    times = [rundir.read_summary(runs_dir / f"hql-{g}")["wall_seconds"] for g in range(groups)
             if rundir.is_finished(runs_dir / f"hql-{g}")]
    return max(times, default=0.0)


def share_hql_groups(source: Path, target: Path, groups: int) -> None:
    """Let ``target`` reuse ``source``'s finished HQL groups (symbolic links)."""
    target.mkdir(parents=True, exist_ok=True)
    for g in range(groups):
        link, real = target / f"hql-{g}", source / f"hql-{g}"
        if not link.exists() and rundir.is_finished(real):
            link.symlink_to(Path("..") / source.name / real.name, target_is_directory=True)


def run_levels(out: Path, b: Budget, execution: dict, log) -> dict[str, Any]:
    """Figs. 5 and 7 at both levels; the HQL groups trained at the first, reused at the
    second."""
    levels: dict[str, Any] = {}
    hql = {**b.train, "hql_steps": b.hql_steps}
    hql_seconds = 0.0
    for level in LEVELS:
        runs_dir = out / "runs" / f"groups-{level}"
        if level != LEVELS[0]:
            share_hql_groups(out / "runs" / f"groups-{LEVELS[0]}", runs_dir, b.groups)
        pg = level_overrides(level, b, hql_seconds)
        study = out / "studies" / level
        log(f"Figs. 5-7, level {LEVEL_WORDS[level]}")
        fig5 = consistency.run_consistency(
            study / "consistency", b.groups, b.study_episodes, 0, b.study_max_steps,
            pg_overrides=pg, hql_overrides=hql, log=log, runs_dir=runs_dir,
            executor=make_executor(**execution), label=LEVEL_TITLES[level])
        hql_seconds = hql_wall_seconds(runs_dir, b.groups)
        fig7 = obstacles.run_obstacles(
            study / "obstacles", b.obstacle_groups, b.study_episodes, 0, b.study_max_steps,
            [runs_dir], b.corner_episodes, {"gpomdp": pg, "hql": hql}, log=log,
            runs_dir=runs_dir, executor=make_executor(**execution), label=LEVEL_TITLES[level],
            cache=out / EVALUATIONS)
        levels[level] = {"consistency": fig5, "obstacles": fig7, "overrides": pg,
                         "hql_seconds": hql_seconds, "runs_dir": str(runs_dir),
                         "pg_seconds": _longest(runs_dir, "gpomdp", b.groups),
                         "pg_simulated": _mean_simulated(runs_dir, "gpomdp", b.groups),
                         "hql_steps": _mean_simulated(runs_dir, "hql", b.groups)}
    levels["figures"] = draw_comparison_figures(out, levels, b.figure_episodes,
                                                b.study_max_steps)
    return levels


def _mean_simulated(runs_dir: Path, method: str, groups: int) -> float:
    """The mean simulated steps of training (all agents' estimates) of the groups."""
    steps = [rundir.read_summary(runs_dir / f"{method}-{g}")["simulated_steps"]
             for g in range(groups) if rundir.is_finished(runs_dir / f"{method}-{g}")]
    return sum(steps) / len(steps) if steps else math.nan


def _longest(runs_dir: Path, method: str, groups: int) -> float:
    times = [rundir.read_summary(runs_dir / f"{method}-{g}")["wall_seconds"]
             for g in range(groups) if rundir.is_finished(runs_dir / f"{method}-{g}")]
    return max(times, default=math.nan)


# --- section V-C and the ablation -------------------------------------------------------

def run_modelbased(out: Path, b: Budget, log) -> list[dict[str, Any]]:
    """The planners against a line2 policy in 3x3 (trained here) and in 5x5 (Table I's)."""
    folder = out / "runs" / "line2-3x3"
    ensure_trained(line2_3x3_config(b), folder)
    named = out / V_C_3X3_POLICY          # the study labels a policy by its file's name
    named.parent.mkdir(parents=True, exist_ok=True)
    save_policy(named, load_policy(folder / rundir.POLICY))
    policies = {"3x3": str(named), "5x5": str(out / "policies" / "line2-beta0.9-seed0.npz")}
    study = modelbased.StudyConfig(out=str(out / "studies" / "modelbased"),
                                   time_limit=b.modelbased_seconds,
                                   horizons=b.modelbased_horizons, policies=policies)
    rows = modelbased.run_study(study, log=log)
    return [asdict(r) for r in rows]


def ablation_study(out: Path, b: Budget) -> ablation.Ablation:
    """The ablation at the budget (its runs under ``out/runs/ablation``)."""
    return ablation.Ablation(out / "runs" / "ablation", b.ablation_shapes, b.ablation_seeds,
                             b.ablation_seconds, {**b.train, **b.ablation_changes},
                             b.ablation_fixed_t)


def run_ablation(out: Path, b: Budget, execution: dict, log) -> dict[str, Any]:
    results = frame.run(ablation_study(out, b), out / "studies" / "ablation", make_executor(**execution), log)
    runs, rows = results.data, results.summary["rows"]
    shutil.copyfile(out / "studies" / "ablation" / "ablation.png",
                    out / "figures" / "ablation.png")
    cap = {**b.train, **b.ablation_changes}.get("eval_max_steps", b.study_max_steps)
    obstacle_rows = ablation.score_obstacles(
        out / "runs" / "ablation", runs, b.ablation_obstacle_episodes, cap,
        b.corner_episodes, make_executor(**execution))
    write_csv(out / "studies" / "ablation" / "obstacles.csv", tuple(obstacle_rows[0]),
              [tuple(r.values()) for r in obstacle_rows])
    return {"rows": rows, "seconds": b.ablation_seconds,
            "changes": {**b.train, **b.ablation_changes}, "runs": [asdict(r) for r in runs],
            "obstacles": obstacle_rows}
