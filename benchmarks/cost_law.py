"""The cost law: how the steps to the goal, the training time and the simulator's speed grow
with the number of agents at a fixed density (issue 24).

    python -m benchmarks cost_law [--agents 4 9 16 25 36 64]
        [--worlds 7x7 11x11 14x14 18x18 21x21 28x28] [--policy N=FILE ...]
        [--runs N=DIR,DIR ...] [--probes N=FOLDER/STAGE:FILE,...] [--episodes 1000]
        [--probe-episodes 200] [--bound 1000] [--steps 2000000]
        [--plot FILE.png] [--json FILE.json]

For each ``n`` of ``--agents`` (the filled square of ``n`` agents; the world of the same
place in ``--worlds``, by default about 8 % of the cells taken, the paper's density) it
measures, in this one run:

- **steps**: the mean steps to the exact square of the policy (``--policy N=FILE``, by
  default ``DEFAULTS``' committed file) from ``--episodes`` uniformly random starts (seed
  ``--seed``, capped at ``--max-steps``; the censored count is printed), and the
  centralised lower bound (``shapeform.lower_bound``, over ``--bound`` random starts) and
  ours / bound;
- **training**: read from the policy's curriculum run folders (``--runs N=DIR,DIR``: every
  ``train --curriculum`` folder of its lineage in order, the first table's run first, e.g.
  the 16-agent ladder before the 25-agent stage), the training seconds, summed over the
  stages, until the policy's mean in its world was first at most ``2 x`` the mean measured
  above (``time_to_factor``: a stage's per-iteration evaluations if its history is in the
  folder, else its final evaluation, and the committed policies of earlier stages, e.g. the
  16-agent 8x8 table, evaluated in the world with ``n`` agents: ``--probes``, on
  ``--probe-episodes`` starts; a crossing seen only at a stage's end is an interval); the
  simulated agent-steps to the same point (``n`` times the group steps of every stage:
  the work, free of the machine's load), the CPU seconds to the same point (the runs'
  ``cpu_seconds``, history and summaries; "n/a" if a stage before it did not record them:
  runs made before that column) and, from ``time``'s ``user`` + ``sys`` lines in the last
  curriculum folder's ``train.log`` (the whole command, evaluations included), its CPU
  beside its training seconds ("last CPU/s");
- **speed**: the training run's simulator (``kernels.continuing_run``, the run a GPOMDP
  estimate simulates) with the policy's table, ``--steps`` group steps in that world:
  group steps per second and agent-steps per second (group steps times ``n``), the best of
  ``--repeat`` timed runs.

Then it fits each quantity to a power law, ``y = c n^b``, by least squares on
``log y`` against ``log n`` (``fit_power``: the exponent ``b`` with its standard error
from the residuals), and with ``--plot`` draws them on log-log axes with the fitted lines.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from benchmarks.goal_tests import time_training_run
from benchmarks.machine import describe
from shapeform.atomic import write_text_atomic
from shapeform.errors import ShapeformError
from shapeform.evaluate import steps_to_goal
from shapeform.lower_bound import expected_bound
from shapeform.output import check_output
from shapeform.policy import load_policy
from shapeform.task import make_task
from shapeform.world import load_shape, load_world, parse_shape

ROOT = Path(__file__).resolve().parent.parent
LG = "docs/large-groups"
LADDER = f"{LG}/run"
DEFAULTS: dict[int, tuple[str, str, tuple[str, ...], dict[str, str]]] = {
    4: ("7x7", f"{LG}/square4-7x7.npz", (f"{LG}/square9-run",), {}),
    9: ("11x11", f"{LG}/square9-11x11.npz", (f"{LG}/square9-run",),
        {"square9-run/01-7x7-square4": f"{LG}/square4-7x7.npz"}),
    16: ("14x14", f"{LG}/square16-14x14.npz", (LADDER,),
         {"run/05-6x6": f"{LG}/square16-6x6.npz", "run/06-8x8": f"{LG}/square16-8x8.npz"}),
    25: ("18x18", f"{LG}/square25-18x18.npz", (LADDER, f"{LG}/square25-run"),
         {"run/07-14x14": f"{LG}/square16-14x14.npz"}),
    36: ("21x21", f"{LG}/square36-21x21.npz", (LADDER, f"{LG}/square25-run",
                                                f"{LG}/square36-run"),
         {"run/07-14x14": f"{LG}/square16-14x14.npz",
          "square25-run/01-18x18": f"{LG}/square25-18x18.npz"}),
    64: ("28x28", f"{LG}/square64-28x28.npz", (LADDER, f"{LG}/square25-run",
                                                f"{LG}/square64-run",
                                                f"{LG}/square64-tune-run"),
         {"square25-run/01-18x18": f"{LG}/square25-18x18.npz"}),
}
"""n: (world at about 8 %, the committed policy, its lineage of curriculum run folders, the
committed policies some earlier stages returned: ``"<folder>/<stage>": file``, evaluated in
the world with ``n`` agents to place the training time more closely)."""
FACTOR = 2.0
"""The training time is read to a mean of at most ``FACTOR`` times the final one."""
PROBE_CAP = 20
"""A probe's episodes are capped at ``PROBE_CAP`` times the threshold: it only has to
tell above from below (a censored mean is a floor: above the threshold, it is above)."""


@dataclass(frozen=True)
class Stage:
    """One finished curriculum stage, as its run folder records it."""

    folder: Path          # the curriculum folder
    name: str             # the stage's folder name (``01-5x5``)
    world: str
    n_agents: int
    seconds: float        # training seconds
    steps: int            # simulated group steps
    final_mean: float     # its final evaluation, steps to the exact shape
    final_censored: int
    history: list[dict[str, float]]  # per-iteration rows; empty if not in the folder
    cpu: float = math.nan  # CPU seconds of its iterations (summary.json); nan: not recorded


@dataclass(frozen=True)
class Reached:
    """When a lineage's policy first had a mean of at most the threshold in its world:
    ``low`` to ``high`` training seconds (equal when a per-iteration evaluation shows it,
    an interval when only a stage's final evaluation does) and the agent-steps simulated
    by then (at ``high``), and the CPU seconds by then (the runs' ``cpu_seconds``, at
    ``high``; nan if a stage before did not record it)."""

    low: float
    high: float
    agent_steps: float
    where: str
    cpu: float = math.nan


def fit_power(n: list[float] | np.ndarray, y: list[float] | np.ndarray
              ) -> tuple[float, float, float]:
    """``(b, se_b, c)`` of the least-squares line ``log y = log c + b log n``: the
    exponent of ``y = c n^b``, its standard error from the residuals (``nan`` with two
    points) and the prefactor. Needs two or more distinct ``n`` and positive ``y``."""
    x, v = np.log(np.asarray(n, dtype=float)), np.asarray(y, dtype=float)
    if len(x) != len(v) or len(x) < 2 or len(set(x.tolist())) < 2:
        raise ShapeformError("a power-law fit needs two or more distinct group sizes")
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ShapeformError("a power-law fit needs positive finite values")
    v = np.log(v)
    xm = x - x.mean()
    b = float((xm * (v - v.mean())).sum() / (xm * xm).sum())
    a = float(v.mean() - b * x.mean())
    if len(x) > 2:
        rss = float(((v - a - b * x) ** 2).sum())
        se = math.sqrt(rss / (len(x) - 2) / float((xm * xm).sum()))
    else:
        se = math.nan
    return b, se, math.exp(a)


def _history(folder: Path, name: str) -> list[dict[str, float]]:
    """A stage's history: ``DIR/<stage>/history.csv`` (a live run folder) or
    ``DIR/<stage>.history.csv`` (a committed one); empty if neither is there."""
    for path in (folder / name / "history.csv", folder / f"{name}.history.csv"):
        if path.is_file():
            with open(path, newline="", encoding="utf-8") as handle:
                return [{k: float(v) for k, v in row.items() if v != ""}
                        for row in csv.DictReader(handle)]
    return []


def _stage_cpu(folder: Path, name: str) -> float:
    """A stage's ``cpu_seconds`` from its summary (nan if it has none)."""
    for path in (folder / name / "summary.json", folder / f"{name}.summary.json"):
        if path.is_file():
            value = json.loads(path.read_text(encoding="utf-8")).get("cpu_seconds")
            return math.nan if value is None else float(value)
    return math.nan


def read_stages(folder: str | Path) -> list[Stage]:
    """The finished stages of a ``train --curriculum`` folder (``stages.csv``, the shapes
    from ``curriculum.json``), in order; refused in one line if the folder is not one."""
    folder = Path(folder)
    table, spec = folder / "stages.csv", folder / "curriculum.json"
    if not table.is_file() or not spec.is_file():
        raise ShapeformError(f"{folder}: not a curriculum run folder (no stages.csv and "
                             "curriculum.json)")
    shapes = {s["folder"]: s["config"]["shape"]
              for s in json.loads(spec.read_text(encoding="utf-8"))["stages"]}
    stages = []
    with open(table, newline="", encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            name = row["stage"]
            shape = shapes.get(name)
            if shape is None:
                raise ShapeformError(f"{folder}: stage {name} is not in curriculum.json")
            path = ROOT / shape
            n = load_shape(str(path) if path.is_file() else shape).n
            stages.append(Stage(folder, name, row["world"], n, float(row["wall_seconds"]),
                                int(float(row["simulated_steps"])),
                                float(row["steps_to_goal_mean"]), int(row["censored"]),
                                _history(folder, name), _stage_cpu(folder, name)))
    return stages


def time_to_factor(stages: list[Stage], world: str, n: int, threshold: float,
                   probes: dict[str, tuple[float, int]] | None = None) -> Reached | None:
    """The first measured point in ``stages`` (a lineage, in order) where the policy's mean
    steps to the exact shape with ``n`` agents in ``world`` was at most ``threshold``, in
    training seconds summed over the stages before it (``None`` if never). Measured: the
    per-iteration evaluations of a stage with ``n`` agents in ``world`` if its history is
    there (``wall_seconds`` and ``simulated_steps`` are cumulative within a stage), else
    its final evaluation; and ``probes``, a stage (``"<curriculum folder>/<stage>"``) whose
    returned policy was evaluated in ``world`` with ``n`` agents: ``(mean, censored)``. A
    censored evaluation does not count (its mean is a floor). A crossing seen only at a
    stage's end is an interval: from the last measured point above the threshold (0 if
    none) to that end."""
    probes = probes or {}
    before, work, above, cpu = 0.0, 0.0, 0.0, 0.0
    for s in stages:
        key = f"{s.folder.name}/{s.name}"
        if s.world == world and s.n_agents == n:
            for row in s.history:
                mean = row.get("eval_steps_mean", math.nan)
                if math.isfinite(mean) and mean <= threshold and not row.get(
                        "eval_censored", 0.0):
                    at = before + row["wall_seconds"]
                    return Reached(at, at, work + n * row["simulated_steps"],
                                   f"{key} iteration {row['iteration']:.0f}",
                                   cpu + row.get("cpu_seconds", math.nan))
                above = before + row["wall_seconds"]
        end = (None if s.history else (s.final_mean, s.final_censored)) \
            if s.world == world and s.n_agents == n else probes.get(key)
        if end is not None:
            if end[1] == 0 and end[0] <= threshold:
                return Reached(above, before + s.seconds, work + s.n_agents * s.steps,
                               f"{key} (its end: {end[0]:,.1f} in {world})", cpu + s.cpu)
            if end[0] > threshold:    # above (a censored mean, a floor, too)
                above = before + s.seconds
        before += s.seconds
        work += s.n_agents * s.steps
        cpu += s.cpu
    return None


def lineage_cpu(folders: list[Path]) -> float | None:
    """The CPU seconds (``user`` + ``sys`` of ``time``) of every folder's ``train.log``,
    summed; ``None`` if a folder's log has no such lines."""
    total = 0.0
    for folder in folders:
        log = folder / "train.log"
        text = log.read_text(encoding="utf-8") if log.is_file() else ""
        found = {k: 60 * float(m) + float(s) for k, m, s in
                 re.findall(r"^(user|sys)\s+(\d+)m([\d.]+)s\s*$", text, re.MULTILINE)}
        if set(found) != {"user", "sys"}:
            return None
        total += found["user"] + found["sys"]
    return total


def parse_mapping(items: list[str], flag: str) -> dict[int, str]:
    """``["N=VALUE", ...]`` as ``{N: VALUE}``; one line if an item is not of that form."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip().isdigit() or not value.strip():
            raise ShapeformError(f"{flag} {item!r}: give N=VALUE (a group size, then the "
                                 "path)")
        out[int(key)] = value.strip()
    return out


def parse_probes(text: str) -> dict[str, str]:
    """``"FOLDER/STAGE:FILE,..."`` as ``{"FOLDER/STAGE": FILE}`` (one line if malformed)."""
    out = {}
    for item in text.split(","):
        key, sep, file = item.partition(":")
        if not sep or "/" not in key or not file:
            raise ShapeformError(f"--probes {item!r}: give FOLDER/STAGE:FILE (a stage of the "
                                 "lineage, then the policy it returned)")
        out[key] = file
    return out


def read_rows(path: str) -> list[dict]:
    """The rows of an earlier run's ``--json`` file (refused in one line if it is not
    one)."""
    try:
        rows = json.loads(Path(path).read_text(encoding="utf-8"))["rows"]
        if not isinstance(rows, list) or not rows:
            raise ValueError("no rows")
        for r in rows:
            float(r["n"]), float(r["steps"]), float(r["steps_per_second"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ShapeformError(f"--from-json {path}: not a cost_law --json file "
                             f"({type(exc).__name__}: {str(exc)[:60]})") from None
    return sorted(rows, key=lambda r: r["n"])


def check_arguments(args: argparse.Namespace) -> None:
    """Refuse bad arguments before any work (one line each)."""
    if not args.agents:
        raise ShapeformError("--agents: give at least one group size")
    if any(n < 1 for n in args.agents) or len(set(args.agents)) != len(args.agents):
        raise ShapeformError("--agents: group sizes must be positive and distinct")
    if args.worlds is not None and len(args.worlds) != len(args.agents):
        raise ShapeformError(f"--worlds: {len(args.worlds)} worlds for {len(args.agents)} "
                             "group sizes; give one world per size")
    for flag in ("episodes", "probe_episodes", "steps", "max_steps", "repeat"):
        if getattr(args, flag) < 1:
            raise ShapeformError(f"--{flag.replace('_', '-')}: must be at least 1")
    if args.bound < 0:
        raise ShapeformError("--bound: must be 0 (none) or more")
    for n in args.agents:
        if n not in DEFAULTS and (n not in args.policy_of or n not in args.runs_of
                                  or args.worlds is None):
            raise ShapeformError(f"--agents {n}: no committed policy for {n} agents; give "
                                 f"--policy {n}=FILE, --runs {n}=DIR and --worlds")
    if args.plot:
        check_output(args.plot, "figure", "--plot")
    if args.json:
        check_output(args.json, "file", "--json", suffixes=(".json",))


def resolve(path: str) -> Path:
    """``path`` as given if it exists (or is absolute), else under the repository."""
    p = Path(path)
    return p if p.is_absolute() or p.exists() else ROOT / p


def measure(n: int, world_name: str, policy_path: str, runs: list[Path],
            probe_files: dict[str, str], args: argparse.Namespace) -> dict:
    """Every figure for one group size (the module docstring)."""
    policy = load_policy(resolve(policy_path))
    shape = parse_shape(policy.shape_ascii, source=policy_path)
    if shape.n != n:
        raise ShapeformError(f"{policy_path}: a policy for {shape.n} agents, not {n}")
    world = load_world(world_name)
    task = make_task(world, shape)
    result = steps_to_goal(task, policy, args.episodes, args.seed, args.max_steps)
    row: dict = {"n": n, "world": world_name, "density": n / world.n_free,
                 "policy": policy_path, "steps": result.mean, "steps_sem": result.sem,
                 "median": result.median, "censored": result.censored,
                 "episodes": result.episodes}
    if args.bound:
        row["bound"], row["bound_sem"] = expected_bound(world, shape, args.bound, args.seed)
        row["ratio"] = result.mean / row["bound"]
    stages = [s for folder in runs for s in read_stages(folder)]
    keys = {f"{s.folder.name}/{s.name}" for s in stages}
    probes, row["probes"] = {}, {}
    for key, file in probe_files.items():
        if key not in keys:
            raise ShapeformError(f"--probes {n}={key}: no such stage in the lineage "
                                 f"({', '.join(sorted(keys))})")
        cap = min(args.max_steps, int(PROBE_CAP * FACTOR * result.mean) + 1)
        r = steps_to_goal(task, load_policy(resolve(file)), args.probe_episodes, args.seed,
                          cap)
        probes[key] = (r.mean, r.censored)
        row["probes"][key] = {"policy": file, "mean": r.mean, "sem": r.sem,
                              "censored": r.censored, "episodes": r.episodes, "cap": cap}
    reached = time_to_factor(stages, world_name, n, FACTOR * result.mean, probes)
    row["lineage"] = [str(f) for f in runs]
    own = [k for k, s in enumerate(stages) if s.world == world_name and s.n_agents == n]
    if not own:
        raise ShapeformError(f"{', '.join(map(str, runs))}: no stage trains {n} agents in "
                             f"{world_name}")
    row["total_seconds"] = sum(s.seconds for s in stages[:own[-1] + 1])
    row["reached"] = asdict(reached) if reached else None
    row["cpu_seconds"] = lineage_cpu(runs)
    row["last_cpu_seconds"] = lineage_cpu(runs[-1:])
    row["last_seconds"] = sum(s.seconds for s in stages if s.folder == runs[-1])
    seconds = min(time_training_run(task, policy.theta[:1], args.steps, 0)[0]
                  for _ in range(args.repeat))
    row["steps_per_second"] = args.steps / seconds
    row["agent_steps_per_second"] = n * args.steps / seconds
    return row


def report(rows: list[dict]) -> list[str]:
    """The table and the fits, as printed."""
    header = (f"{'n':>3} {'world':>6} {'dens':>5} {'steps':>16} {'cens':>4} {'bound':>13} "
              f"{'ratio':>6} {'train s to 2x':>15} {'agent-steps':>11} {'lineage s':>9} "
              f"{'CPU s to 2x':>11} {'last CPU/s':>11} {'steps/s':>10} {'agent-st/s':>10}")
    lines = [header]
    for r in rows:
        reach = r["reached"]
        if reach is None:
            when, work = "not reached", "-"
        elif reach["low"] == reach["high"]:
            when, work = f"{reach['high']:,.1f}", f"{reach['agent_steps']:.3g}"
        else:
            when, work = f"{reach['low']:,.0f}-{reach['high']:,.0f}", \
                f"<={reach['agent_steps']:.3g}"
        bound = f"{r['bound']:.2f} +- {r['bound_sem']:.2f}" if "bound" in r else "-"
        ratio = f"{r['ratio']:.2f}" if "ratio" in r else "-"
        cpu_to = reach.get("cpu", math.nan) if reach else math.nan
        cpu = f"{cpu_to:,.1f}" if math.isfinite(cpu_to) else "n/a"
        last = (f"{r['last_cpu_seconds']:,.0f}/{r['last_seconds']:,.0f}"
                if r.get("last_cpu_seconds") is not None else "n/a")
        lines.append(f"{r['n']:>3} {r['world']:>6} {100 * r['density']:>4.1f}% "
                     f"{r['steps']:>8,.1f} +- {r['steps_sem']:<5,.1f} {r['censored']:>4} "
                     f"{bound:>13} {ratio:>6} {when:>15} {work:>11} "
                     f"{r['total_seconds']:>9,.0f} {cpu:>11} {last:>11} "
                     f"{r['steps_per_second']:>10.3g} "
                     f"{r['agent_steps_per_second']:>10.3g}")
    for r in rows:
        lines.append(f"  n={r['n']}: {r['policy']}; {FACTOR:g}x ({FACTOR * r['steps']:,.1f}) "
                     f"reached at {r['reached']['where'] if r['reached'] else '-'}; lineage "
                     f"{' + '.join(Path(f).name for f in r['lineage'])}")
        for key, probe in r["probes"].items():
            lines.append(f"    {key} returned {probe['policy']}: in {r['world']} with "
                         f"{r['n']} agents {probe['mean']:,.1f} +- {probe['sem']:,.1f} "
                         f"({probe['episodes']} starts, censored {probe['censored']} at "
                         f"{probe['cap']:,})")
    return lines


def fits(rows: list[dict]) -> dict[str, tuple[float, float, float]]:
    """The power-law fit of every quantity measured for all ``rows`` (at least two)."""
    quantities = {"steps": [r["steps"] for r in rows],
                  "bound": [r.get("bound", math.nan) for r in rows],
                  "ratio": [r.get("ratio", math.nan) for r in rows],
                  "train_seconds_to_2x": [r["reached"]["high"] if r["reached"] else math.nan
                                          for r in rows],
                  "agent_steps_to_2x": [r["reached"]["agent_steps"] if r["reached"]
                                        else math.nan for r in rows],
                  "steps_per_second": [r["steps_per_second"] for r in rows],
                  "agent_steps_per_second": [r["agent_steps_per_second"] for r in rows]}
    n = [r["n"] for r in rows]
    out = {}
    for name, values in quantities.items():
        if len(rows) >= 2 and all(math.isfinite(v) and v > 0 for v in values):
            out[name] = fit_power(n, values)
    return out


def plot(rows: list[dict], fitted: dict[str, tuple[float, float, float]], path: str) -> None:
    """Four log-log panels, each with its fitted line: the steps (and the bound), the
    training seconds and the agent-steps to a mean of at most ``FACTOR`` x the final one
    (an interval's lower end as an error bar), the simulator's speed."""
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    from shapeform.figures import pyplot, save_figure

    plt = pyplot()
    n = np.array([r["n"] for r in rows], dtype=float)
    grid = np.geomspace(n.min(), n.max(), 50)
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.4))

    def draw(ax, key: str, points: list[dict], values, label: str, style: str,
             err=None) -> None:
        fit = fitted.get(key)
        ax.errorbar([r["n"] for r in points], values, yerr=err, fmt=style, capsize=3,
                    label=label + (f": n^({fit[0]:.2f} +- {fit[1]:.2f})" if fit else ""))
        if fit:
            ax.plot(grid, fit[2] * grid ** fit[0], style[0] + "--", lw=1)

    draw(axes[0], "steps", rows, [r["steps"] for r in rows], "ours, mean steps", "bo",
         [r["steps_sem"] for r in rows])
    if all("bound" in r for r in rows):
        draw(axes[0], "bound", rows, [r["bound"] for r in rows], "centralised lower bound",
             "gs", [r["bound_sem"] for r in rows])
    axes[0].set_title("steps to the square (random starts)")
    reached = [r for r in rows if r["reached"]]
    high = np.array([r["reached"]["high"] for r in reached])
    low = np.array([r["reached"]["low"] for r in reached])
    draw(axes[1], "train_seconds_to_2x", reached, high, "wall seconds", "ro",
         [high - low, np.zeros_like(high)] if reached else None)
    axes[1].set_title(f"training to a mean <= {FACTOR:g}x the final (curriculum incl.)")
    draw(axes[2], "agent_steps_to_2x", reached, [r["reached"]["agent_steps"] for r in reached],
         "simulated agent-steps", "c^")
    axes[2].set_title(f"work to a mean <= {FACTOR:g}x the final")
    draw(axes[3], "agent_steps_per_second", rows, [r["agent_steps_per_second"] for r in rows],
         "agent-steps per second", "ko")
    draw(axes[3], "steps_per_second", rows, [r["steps_per_second"] for r in rows],
         "group steps per second", "mo")
    axes[3].set_title("simulator speed (training run)")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(n)
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("agents n (about 8 % of the cells)")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", nargs="+", type=int, default=sorted(DEFAULTS))
    p.add_argument("--worlds", nargs="+", default=None,
                   help="one world per group size (default: DEFAULTS', about 8 %%)")
    p.add_argument("--policy", nargs="+", default=[], metavar="N=FILE")
    p.add_argument("--runs", nargs="+", default=[], metavar="N=DIR,DIR")
    p.add_argument("--probes", nargs="+", default=[], metavar="N=FOLDER/STAGE:FILE,...",
                   help="policies earlier stages returned, evaluated in the world (default: "
                   "DEFAULTS' for a default lineage, none for a --runs one)")
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--probe-episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=1_000_000)
    p.add_argument("--bound", type=int, default=1000, help="random starts for the lower "
                   "bound (0: none)")
    p.add_argument("--steps", type=int, default=2_000_000, help="group steps of the timed "
                   "training run")
    p.add_argument("--repeat", type=int, default=3, help="timed training runs; the best "
                   "is kept (the others were slowed by other work)")
    p.add_argument("--plot", default="")
    p.add_argument("--json", default="")
    p.add_argument("--from-json", default="", help="print, fit and draw an earlier run's "
                   "--json rows (those of --agents) instead of measuring")
    args = p.parse_args(argv)
    args.policy_of = parse_mapping(args.policy, "--policy")
    args.runs_of = parse_mapping(args.runs, "--runs")
    args.probes_of = {n: parse_probes(text) for n, text in
                      parse_mapping(args.probes, "--probes").items()}
    check_arguments(args)
    if args.from_json:
        print(f"rows from {args.from_json} (an earlier run's --json)")
        return finish([r for r in read_rows(args.from_json) if r["n"] in args.agents], args)
    print(describe(), flush=True)
    print(f"{args.episodes:,} random starts per group (seed {args.seed}, capped at "
          f"{args.max_steps:,}); bound over {args.bound:,} starts; simulator timed over "
          f"{args.steps:,} group steps, best of {args.repeat}; training read to a mean <= "
          f"{FACTOR:g}x the final",
          flush=True)
    rows = []
    for k, n in enumerate(args.agents):
        world, policy, runs, probes = DEFAULTS.get(n, ("", "", (), {}))
        probes = args.probes_of.get(n, {} if n in args.runs_of else probes)
        world = args.worlds[k] if args.worlds is not None else world
        policy = args.policy_of.get(n, policy)
        folders = [resolve(f) for f in
                   (args.runs_of[n].split(",") if n in args.runs_of else runs)]
        start = time.perf_counter()
        rows.append(measure(n, world, policy, folders, probes, args))
        print(f"  n={n} in {world}: measured in {time.perf_counter() - start:.0f} s; load "
              f"average {os.getloadavg()[0]:.2f}", flush=True)
    rows.sort(key=lambda r: r["n"])
    return finish(rows, args)


def finish(rows: list[dict], args: argparse.Namespace) -> int:
    """Print the table and the fits; draw and write what was asked."""
    lines = report(rows)
    fitted = fits(rows)
    lines.append("power-law fits y = c n^b (least squares on log-log; b +- its standard "
                 "error), over every n and without the largest:")
    fewer = fits(rows[:-1]) if len(rows) > 3 else {}
    for name, (b, se, c) in fitted.items():
        line = f"  {name:<24} b = {b:6.3f} +- {se:.3f}   c = {c:.4g}"
        if name in fewer:
            line += (f"   without n={rows[-1]['n']}: b = {fewer[name][0]:6.3f} +- "
                     f"{fewer[name][1]:.3f}")
        lines.append(line)
    print("\n".join(lines), flush=True)
    if args.plot:
        plot(rows, fitted, args.plot)
        print(f"figure: {args.plot}")
    if args.json:
        write_text_atomic(Path(args.json), json.dumps(
            {"rows": rows, "fits": {k: {"b": v[0], "se": v[1], "c": v[2]}
                                    for k, v in fitted.items()}}, indent=1) + "\n")
        print(f"json: {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
