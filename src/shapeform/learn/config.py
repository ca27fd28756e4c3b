"""``TrainConfig``: everything a training run needs, saved beside it as ``config.json``.

Frozen dataclasses, CleanRL style, nested by owner: the fields common to every run (task,
seed, budget, execution), then a section each for the per-iteration evaluation
(``EvalConfig``), the learners (``GpomdpConfig``, ``HqlConfig``) and the perturbations
(``Noise``). Each leaf is declared with ``setting(default, help, flag=...)``: help and flag
in its metadata, so ``shapeform train``'s flags come from the declarations and never drift.

Each leaf also has a *flat name*, the flag without its dashes (``beta`` for
``gpomdp.beta``, ``beta_h`` for ``hql.beta``). Flat names are the keys of the command line,
of sweep files and of the flat ``config.json`` that version 0.1 wrote; such files are
converted on read (``TrainConfig.from_json``), so old run folders still load and resume.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import Any

from shapeform import schema
from shapeform.errors import ShapeformError
from shapeform.kernels.rules import REWARDS
from shapeform.learn.checks import (
    CG_RULES,
    HQL_TIES,
    METHOD_ALIASES,
    METHODS,
    PRESET_NAMES,
    REFRESH,
    SCHEDULES,
    SELECT_BY,
    STEP_UNITS,
    TIME_CLOCKS,
    check,
)
from shapeform.learn.tuned import CONTINUATION, PROJECTED, PROJECTED_FINALS, WIDE_POLISH
from shapeform.limits import MAX_COUNT
from shapeform.parallel.executors import BACKENDS
from shapeform.perturbations import PerturbationSettings as Noise
from shapeform.taskset import WEIGHTINGS

CONFIG_VERSION = 2
"""Version of the nested ``config.json`` layout (version 0.1 wrote a flat object)."""


def setting(default: Any, help: str, *, flag: str = "", aliases: tuple[str, ...] = (),
            choices: tuple[str, ...] | None = None, compare: bool = True) -> Any:
    """A configuration field: its default, its one-line help, and (if it differs from the
    field's name) its flat name ``flag`` (the command-line flag is ``--`` + ``flag`` with
    dashes). ``compare=False`` marks execution settings, which change no number."""
    return field(default=default, compare=compare,
                 metadata={"help": help, "flag": flag, "aliases": aliases, "choices": choices})


@dataclass(frozen=True)
class EvalConfig:
    """The per-iteration evaluation (the learning curve, the best policy) and the final one."""

    episodes: int = setting(200, "random starts evaluated after every iteration (for the "
                            "curve and the best policy)", flag="eval_episodes")
    budget: int = setting(2_000_000, "cap on the simulated steps of one per-iteration "
                          "evaluation (fewer episodes if needed, at least 20)", flag="eval_budget")
    final_episodes: int = setting(1000, "random starts evaluated for the returned (best) "
                                  "policy at the end", flag="final_eval_episodes")
    max_steps: int = setting(1_000_000, "step cap of an evaluation episode (longer ones are "
                             "censored and counted at the cap)", flag="eval_max_steps")
    hold: int = setting(0, "the per-iteration evaluation counts the steps to a formation held "
                        "this many steps (eval --hold; 0: steps to goal)", flag="eval_hold")
    select_by: str = setting("train", "the best policy: the lowest per-iteration evaluation "
                             "(eval) or, for gpomdp, the lowest training steps per goal of "
                             "the estimate at the new point (train: many more goals, so "
                             "less luck; final: train's, then the finals' held ascent's "
                             "latest iterate)", choices=SELECT_BY)
    snapshot_at: str = setting("", "training times (seconds on time_clock, comma-separated, "
                               "increasing) at which the policy the run holds (its best "
                               "choice so far) is written to snapshots/at-<t>s.npz; a time "
                               "after the run's end gets the returned policy ('': none)")


@dataclass(frozen=True)
class GpomdpConfig:
    """MAGRADASCENT over CONJPOMDP/GSEARCH with GPOMDP estimates (paper Algorithm 1)."""

    schedule: str = setting("joint", "per-agent: the paper's Algorithm 1 (agents in turn); "
                            "joint: all agents along one direction (the same with a shared "
                            "table)", choices=SCHEDULES)
    shared_policy: bool = setting(True, "one table for all agents, its gradient the sum of "
                                  "the agents' (--no-shared-policy: one table per agent)")
    beta: float = setting(0.9, "GPOMDP discount beta in [0, 1) (paper eq. 6)")
    step0: float = setting(1.0, "first line-search step, as the largest change of any parameter")
    step_min: float = setting(1e-3, "s_min: smallest line-search step (largest parameter "
                              "change); the halving stops there")
    step_max: float = setting(8.0, "s_max: largest line-search step (largest parameter "
                              "change); the doubling stops there")
    max_brackets: int = setting(8, "cap on the halvings or doublings of one line search")
    step_unit: str = setting("largest", "what step0, step_min and step_max measure: the "
                             "largest change of any parameter (largest) or the multiple s of "
                             "the direction in theta + s d (raw, as Baxter and Bartlett)",
                             choices=STEP_UNITS)
    step_reuse: bool = setting(True, "each line search starts from the step its agent (or "
                               "the group) used last (--no-step-reuse: from step0 every "
                               "time, the published GSEARCH)")
    sign_z: float = setting(1.0, "GSEARCH eps as a multiple of the standard error of "
                            "p = grad . d (0: pure signs)")
    sign_eps: float = setting(0.0, "GSEARCH eps, absolute: added to sign_z standard errors "
                              "(0: none)")
    cg_rule: str = setting("pr", "CONJPOMDP's direction: pr (Polak-Ribiere, reset to the "
                           "gradient when h . delta < 0), pr+ (also reset when gamma < 0) "
                           "or steepest (h = delta every iteration)", choices=CG_RULES)
    refresh: str = setting("own", "per-agent schedule: the estimate after an agent's line "
                           "search updates that agent's g and h only (own) or every agent's "
                           "(all: the next agent searches along a direction from the current "
                           "joint point)", choices=REFRESH)
    rate_guard: float = setting(0.8, "a line-search point with a goal rate below this times "
                                "the start's counts as overshot (0: off)")
    crn: bool = setting(True, "common random numbers: one simulator seed for every estimate "
                        "inside a line search")
    theta_range: float = setting(5.0, "keep every row's parameters within this of the row's "
                                 "largest (a floor under every action's probability; 0: off)")
    floor_mask: bool = setting(False, "theta_range: the line search's direction leaves out "
                               "the entries the floor holds: a row's largest entry that it "
                               "would raise, an entry at the floor that it would lower "
                               "(projected ascent, as in a box; off: the paper's direction)")
    anneal_start: float = setting(0.0, "an ascent's theta_range starts here (at least its "
                                  "tables' widest row) and widens by anneal_rate an iteration "
                                  "to theta_range (polished: to polish_range); 0: off")
    anneal_rate: float = setting(0.1, "anneal_start: the range's widening per iteration")
    anneal_slow_from: float = setting(0.0, "anneal_start: from this range up to "
                                      "anneal_slow_to the range widens by anneal_slow_rate "
                                      "an iteration instead (where line2's basins part; "
                                      "0: off)")
    anneal_slow_to: float = setting(0.0, "anneal_slow_from: where the slow widening ends")
    anneal_slow_rate: float = setting(0.01, "anneal_slow_from: the range's widening per "
                                      "iteration from anneal_slow_from to anneal_slow_to")
    init_policy: str = setting("", "start from this policy file's softmax tables instead of "
                               "all ones (a curriculum; '': ones)")
    grad_tol: float = setting(0.0, "converged when every agent's g.g is below this (0: "
                              "never; the budget stops the run)")
    restart_patience: int = setting(100, "restart from the initial tables when the training "
                                    "steps per goal has not improved by restart_tol in this "
                                    "many iterations (0: never, the paper)")
    restart_tol: float = setting(0.01, "restarts: the relative improvement of the training "
                                 "steps per goal that counts as progress")
    restart_range: float = setting(0.0, "restarts: start over from the first ascent's "
                                   "point at the end of its first iteration at this range "
                                   "or wider (its range schedule going on from there), not "
                                   "from the initial tables, and stall only once its range "
                                   "is theta_range (0: the initial tables)")
    polish_range: float = setting(8.0, "restarts: an ascent that stalls within restart_tol "
                                  "of the best stalled ascent so far goes on with this "
                                  "theta_range (a lower floor) until it stalls again (0: "
                                  "restart at once)")
    polish_after: int = setting(1, "restarts: polish only after this many restarts (the "
                                "first ascents explore; then the best stalled one is polished)")
    polish_again: bool = setting(False, "restarts: after the polished ascent stalls, polish "
                                 "every later ascent that stalls within restart_tol of the "
                                 "lowest stall of an unpolished ascent so far (its rivals "
                                 "are the unpolished ascents, not the polished ones; "
                                 "--no-polish-again: polish once)")
    polish_t: float = setting(16.0, "restarts: the polished ascent's estimates may grow "
                              "to this many times t_min steps, doubling while the line "
                              "search cannot tell the gradient from its noise")
    tie_iterations: int = setting(0, "the first this many iterations of every unpolished "
                                  "ascent move the table along the tied gradient, as an "
                                  "additive model of the view's cells would move "
                                  "(learn.tied; 0: off)")
    finalists: int = setting(0, "restarts: once polish_after ascents stalled, polish "
                             "this many lowest stalls at polish_range for final_trial "
                             "iterations each, then hold the best (a long estimate, common "
                             "streams) to the end (learn.finals; 0: off)")
    final_trial: int = setting(15, "finalists: iterations of each finalist's trial")
    final_steps: int = setting(2_000_000, "finalists: T of a trial's estimates (the held "
                               "ascent's first)")
    final_growth: float = setting(1.05, "finalists: the held ascent's T grows by this "
                                  "factor an iteration (up to t_max)")
    estimate_steps: int = setting(0, "fixed T for every estimate (0: adapt T to the current "
                                  "policy)")
    goals_per_estimate: float = setting(1000.0, "adaptive T: aim for this many goal "
                                        "completions per estimate")
    goals_start: float = setting(5.0, "adaptive T: aim for this many goals at an ascent's "
                                 "first iteration, growing by goals_growth per iteration up "
                                 "to goals_per_estimate (0: goals_per_estimate throughout, "
                                 "the paper)")
    goals_growth: float = setting(2.0, "adaptive T: factor by which the goals aimed for grow "
                                  "per iteration from goals_start")
    shrink_probes: bool = setting(True, "adaptive T: a line-search probe that sees over 4 "
                                  "times the goals aimed for shortens the search's later "
                                  "estimates to what its goal rate needs (at least t_min)")
    t_min: int = setting(100_000, "adaptive T: floor (steps)")
    t_max: int = setting(30_000_000, "adaptive T: cap (steps)")
    chains: int = setting(32, "independent chains per estimate, at most (combined weighted "
                          "by length; they run on the workers, so with 32 every worker count "
                          "up to 8 is faster than the one below it, with the same numbers)")
    chain_min: int = setting(50_000, "fewest steps of a chain: an estimate of T steps has "
                             "min(chains, T // chain_min) chains, at least 1 (short estimates "
                             "are not cut up)")


@dataclass(frozen=True)
class HqlConfig:
    """Independent hysteretic Q-learners (paper section V-B; ALGORITHMS.md)."""

    alpha: float = setting(0.1, "HQL learning rate for positive delta")
    beta: float = setting(0.01, "HQL learning rate for negative delta", flag="beta_h")
    epsilon: float = setting(0.1, "HQL epsilon-greedy exploration (training and evaluation)")
    gamma: float = setting(0.9, "HQL discount (the paper gives none)")
    steps: int = setting(5_000_000, "HQL training steps", flag="hql_steps", aliases=("steps",))
    chunk: int = setting(250_000, "HQL steps per iteration", flag="hql_chunk")
    terminal: bool = setting(True, "HQL: a rewarded step is terminal (no bootstrap from the "
                             "fresh start)", flag="hql_terminal")
    ties: str = setting("random", "HQL greedy ties: random (uniform among the tied best) or "
                        "lowest (the lowest action number)", flag="hql_ties", choices=HQL_TIES)


SECTIONS = {"eval": EvalConfig, "gpomdp": GpomdpConfig, "hql": HqlConfig, "perturbations": Noise}

VERSION_0_1 = {"select_by": "eval", "restart_patience": 0, "polish_range": 0.0, "goals_start": 0.0,
               "shrink_probes": False, "polish_t": 1.0, "polish_after": 0, "chain_min": 1,
               "anneal_start": 0.0}
"""The learner as version 0.1 ran it (and as the paper describes it), by flat name: fields
added since, set to what 0.1 did. A saved ``config.json`` that lacks them (version 0.1's,
or one written before they were added) was made by that learner and reads as it, so its
run resumes as it began and is never mistaken for a run of the new defaults; ``--set``
these to rerun 0.1's figures."""
ONE_CHAIN = {"chains": 1, "chain_min": 1}
"""The estimate as every run before the default of ``chains`` became 32 made it: one
continuing run per estimate (the paper's). The studies, the reproduction and the
benchmarks behind the committed figures keep it, so that those figures rerun from their
commands; they run their groups in parallel, one per worker, so chains would not speed
them up."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run, fully: re-run from its folder with ``TrainConfig.from_json``."""

    # --- the task and the run
    shape: str = setting("line2", "goal shape: a built-in name (line2, square4, line4, plus5, "
                         "ring8) or an ASCII file")
    world: str = setting("5x5", "world: WxH, an obstacle world's name, or an ASCII file (with "
                         "--worlds: the world the policy is evaluated in and saved with)")
    worlds: str = setting("", "train over a world set, a world drawn at every reset: "
                          "random:KEY=VALUE,... (size=5-9,count=500,seed=0,blocks=3,block=3,"
                          "walls=1,gaps=1-2), a folder of world files, or a comma list "
                          "(empty: train in --world)")
    tasks: str = setting("", "train one shared table over a task set, groups of any size: "
                         "SHAPE@WORLD,... (--shape and --world must be one of them: the "
                         "policy's home, evaluated after every iteration; shapeform.taskset)")
    task_weighting: str = setting("per-goal", "tasks: combine the tasks' gradients weighted "
                                  "by their training steps per goal (per-goal: the mean log "
                                  "goal rate) or equally (equal: the mean goal rate)",
                                  choices=WEIGHTINGS)
    task_shares: str = setting("", "tasks: each task's share of an estimate's steps, "
                               "comma-separated, one per task ('': equal shares)")
    reset_after: int = setting(0, "training only, both learners: give up a start that has "
                               "not reached the goal after this many steps, for a fresh "
                               "random start, unrewarded (0: never, the paper's run)")
    near_goal: int = setting(0, "training only, gpomdp: start at a random goal placement with "
                             "this many agents, chosen at random, moved to random empty cells "
                             "(a curriculum's easy starts; 0: uniform starts, the paper's)")
    goal_slack: int = setting(0, "training only, gpomdp, one world: also reward (and restart) "
                              "when all but this many agents fill a placement of the shape, "
                              "an intermediate goal (0: the exact shape only, the paper's)")
    reward: str = setting("goal", "training only, both learners: goal (1 for forming the shape, "
                          "then a fresh start: the paper's run) or per-step (1 every step in "
                          "the shape, no fresh start there: section III's Dec-POMDP reward; "
                          "every start lasts reset_after > 0 steps)", choices=REWARDS)
    held_out: str = setting("", "worlds never trained on besides Fig. 6's (a folder or a list): "
                            "left out of a random set, refused in a listed one")
    symmetric: bool = setting(False, "also accept the shape's rotations and reflections")
    method: str = setting("gpomdp", "learner: magradascent (the paper's MAGRADASCENT with "
                          "its GPOMDP estimates; stored as its old name, gpomdp) or hql "
                          "(hysteretic Q-learning)", choices=METHODS + tuple(METHOD_ALIASES))
    seed: int = setting(0, "the run's one seed; every random stream is derived from it")
    # --- budget: the run stops at the first that is reached; 0 means no limit
    iterations: int = setting(0, "stop after this many iterations (0: no limit)")
    time_limit: float = setting(0.0, "stop after this many seconds of training (0: no limit)")
    time_clock: str = setting("wall", "what time_limit counts: wall seconds of training, or "
                              "cpu: this process's CPU seconds of training (history.csv's "
                              "cpu_seconds: fair on a loaded machine; backend serial only)",
                              choices=TIME_CLOCKS)
    target_steps: float = setting(0.0, "stop once the per-iteration mean is at most this (0: "
                                  "never)")
    # --- the sections
    eval: EvalConfig = field(default_factory=EvalConfig)
    gpomdp: GpomdpConfig = field(default_factory=GpomdpConfig)
    hql: HqlConfig = field(default_factory=HqlConfig)
    perturbations: Noise = field(default_factory=Noise)
    # --- the preset it started from: a label (its values are the fields above)
    preset: str = setting("", "start from a named preset's values (defaults, paper, v0.1, "
                          "one-chain, continuation, wide-polish, projected, "
                          "projected-finals; explicit flags "
                          "override them): learn.config.PRESETS",
                          compare=False)
    # --- execution: changes no number (not compared; may change on --resume)
    backend: str = setting("serial", "where estimates and evaluations run: serial, processes "
                           "(local workers) or ray", choices=BACKENDS, compare=False)
    workers: int = setting(0, "worker processes or Ray CPUs for --backend (0: one per core, "
                           "or all of Ray's)", compare=False)

    def __post_init__(self) -> None:
        if self.method in METHOD_ALIASES:  # the one name a configuration stores
            object.__setattr__(self, "method", METHOD_ALIASES[self.method])
        check(self)

    # --- saved form ---------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """The nested form written to ``config.json``; with a preset, also the preset's own
        values (``preset_values``, flat names: what the flags started from)."""
        out = {"version": CONFIG_VERSION, **dataclasses.asdict(self)}
        if self.preset:
            out["preset_values"] = {k: v for k, v in PRESETS[self.preset].flat().items()
                                    if k not in ("preset", *EXECUTION_FIELDS)}
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any], source: str = "config.json") -> TrainConfig:
        """A configuration from its saved form: the nested one, or version 0.1's flat one.
        Unknown fields are refused."""
        if not isinstance(data, dict):
            raise ShapeformError(f"{source}: not a run configuration")
        if "version" not in data and not any(isinstance(data.get(s), dict) for s in SECTIONS):
            return cls.from_flat({**VERSION_0_1, **data}, source)
        data = dict(data)
        version = data.pop("version", CONFIG_VERSION)
        data.pop("preset_values", None)  # a record of the preset; the fields are the run's
        data.pop("sources", None)  # what the file names held (learn.rundir.read_sources)
        if version != CONFIG_VERSION:
            raise ShapeformError(f"{source}: configuration version {version!r} is not "
                                 f"{CONFIG_VERSION}")
        flat = {}
        for key, value in data.items():
            if key in SECTIONS:
                if not isinstance(value, dict):
                    raise ShapeformError(f"{source}: [{key}] is not a table")
                leaves = {f.name: f for f in fields(SECTIONS[key])}
                for name, leaf_value in value.items():
                    if name not in leaves:
                        raise ShapeformError(f"{source}: unknown field {key}.{name}")
                    flat[flat_name(leaves[name])] = leaf_value
            else:
                flat[key] = value
        return cls.from_flat({**VERSION_0_1, **flat}, source)

    @classmethod
    def from_flat(cls, data: dict[str, Any], source: str = "configuration") -> TrainConfig:
        """A configuration from flat names (``beta``, ``beta_h``, ``eval_episodes``, ...):
        the command line's, sweep files' and version 0.1's ``config.json``."""
        paths = flat_paths()
        unknown = sorted(set(data) - set(paths))
        if unknown:
            raise ShapeformError(f"{source}: unknown configuration fields {unknown}")
        top: dict[str, Any] = {}
        parts: dict[str, dict[str, Any]] = {name: {} for name in SECTIONS}
        try:
            for key, value in data.items():
                section, name = paths[key]
                value = coerce(key, value)
                (parts[section] if section else top)[name] = value
            return cls(**top, **{s: SECTIONS[s](**parts[s]) for s in SECTIONS})
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ShapeformError):
                raise ShapeformError(f"{source}: {exc}") from None
            raise ShapeformError(f"{source}: bad configuration ({exc})") from None

    def flat(self) -> dict[str, Any]:
        """Every leaf by its flat name."""
        out = {}
        for key, (section, name) in flat_paths().items():
            out[key] = getattr(getattr(self, section) if section else self, name)
        return out

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with leaves changed, by flat name (coerced, checked): only the sections
        changed are rebuilt, with no round trip through the flat form."""
        paths = flat_paths()
        unknown = sorted(set(changes) - set(paths))
        if unknown:
            raise ShapeformError(f"unknown configuration fields {unknown}")
        top: dict[str, Any] = {}
        parts: dict[str, dict[str, Any]] = {}
        for key, value in changes.items():
            section, name = paths[key]
            (parts.setdefault(section, {}) if section else top)[name] = coerce(key, value)
        return dataclasses.replace(self, **top, **{
            s: dataclasses.replace(getattr(self, s), **v) for s, v in parts.items()})


# --- the flat names ---------------------------------------------------------------------

def flat_name(f: dataclasses.Field) -> str:
    return f.metadata.get("flag") or f.name


def leaf_fields() -> list[tuple[str, dataclasses.Field]]:
    """``(section, field)`` of every leaf, in declaration order (section '' for the
    common fields)."""
    out = []
    for f in fields(TrainConfig):
        if f.name in SECTIONS:
            out += [(f.name, leaf) for leaf in fields(SECTIONS[f.name])]
        else:
            out.append(("", f))
    return out


@lru_cache(maxsize=1)
def flat_paths() -> dict[str, tuple[str, str]]:
    """Flat name -> (section, field name)."""
    return {flat_name(f): (section, f.name) for section, f in leaf_fields()}


EXECUTION_FIELDS = tuple(flat_name(f) for _, f in leaf_fields()
                         if not f.compare and f.name != "preset")
"""Where and on how many workers a run executes: recorded, never part of its results."""
BUDGET_FIELDS = ("iterations", "time_limit", "target_steps")
"""Fields a resumed run may change (to extend its budget); the others are the run's."""


@lru_cache(maxsize=1)
def field_types() -> dict[str, type]:
    """Each leaf's Python type by flat name (annotations are strings here)."""
    names = {"int": int, "float": float, "str": str, "bool": bool}
    return {flat_name(f): names[str(f.type)] for _, f in leaf_fields()}


def coerce(key: str, value: Any, text: bool = False) -> Any:
    """``value`` as field ``key``'s type: the one path every setting takes, from a file,
    from code, from a ``--flag`` or from ``--set FIELD=VALUE`` (``schema.typed``; counts
    at most ``MAX_COUNT``). ``text``: command-line text (a bool may then be a word)."""
    hi = schema.INT64_MAX if key == "seed" else MAX_COUNT
    return schema.typed(field_types()[key], value, key, words=text, int_hi=hi,
                        real_hi=float(MAX_COUNT))


def load_config(path: str) -> TrainConfig:
    """The configuration in a ``config.json`` (either layout), or one clear error."""
    return TrainConfig.from_json(schema.read_json(path, "run configuration"), source=path)


# --- named presets ----------------------------------------------------------------------

PAPER_FIXED_T = 300_000
"""The paper preset's fixed ``T``: the paper's "about 12,000,000 computations toward
gradient estimates" over "about 40" updates per agent is about 300,000 steps an estimate."""
PAPER = {**VERSION_0_1, **ONE_CHAIN, "schedule": "per-agent", "shared_policy": False,
         "estimate_steps": PAPER_FIXED_T, "theta_range": 0.0, "rate_guard": 0.0, "crn": False,
         "step_min": 1e-6, "step_max": 1e6, "max_brackets": 60, "step_reuse": False,
         "refresh": "all", "sign_z": 3.0}
"""The paper's Algorithm 1, by flat name: the per-agent schedule, one table per agent, a
fixed ``T``, no floor under any action's probability, no goal-rate guard, an independent
simulation per estimate, line searches free to halve and double (60 brackets), each
starting from ``step0`` = 1 (the largest parameter change: ``step_reuse`` off), the
estimate after each agent's line search serving every agent's next direction (``refresh``
all: "one GPOMDP run estimates every agent's gradient"), none of version 0.2's learner
changes and one chain an estimate; the sign test's eps is 3 standard errors of ``p``
(ALGORITHMS.md: "eps must sit above the noise of p"; at 2, reading M, one line4 seed of 5
fell into a near-deadlock that 1 % of starts reach). These readings reproduce Fig. 2
(``docs/reproduction/fidelity``: reading N)."""


def preset(name: str, **changes: Any) -> TrainConfig:
    """The preset ``name`` as a ``TrainConfig`` (labelled with its name), with ``changes``
    (flat names) over it: explicit settings win."""
    if name not in PRESET_NAMES:
        raise ShapeformError(f"unknown preset {name!r} (use {'|'.join(PRESET_NAMES)})")
    return TrainConfig.from_flat({**PRESETS[name].flat(), **changes, "preset": name},
                                 f"preset {name}")


def preset_changes(name: str) -> dict[str, Any]:
    """The flat fields in which preset ``name`` differs from the defaults, and its name:
    what a study lays over the rest of a group's configuration."""
    ours, theirs = TrainConfig().flat(), PRESETS[name].flat()
    return {**{k: v for k, v in theirs.items() if v != ours[k]}, "preset": name}


def _presets() -> dict[str, TrainConfig]:
    values = {"defaults": {}, "paper": PAPER, "v0.1": VERSION_0_1, "one-chain": ONE_CHAIN,
              "continuation": CONTINUATION, "wide-polish": WIDE_POLISH,
              "projected": PROJECTED, "projected-finals": PROJECTED_FINALS}
    return {name: TrainConfig.from_flat({**flat, "preset": name}, f"preset {name}")
            for name, flat in values.items()}


PRESETS: dict[str, TrainConfig] = _presets()
"""Named ``TrainConfig`` values: ``defaults`` (our learner), ``paper`` (Algorithm 1 as the
paper ran it, ``PAPER``), ``v0.1`` (the learner of version 0.1, ``VERSION_0_1``) and
``one-chain`` (the defaults with one chain an estimate, ``ONE_CHAIN``) and
``continuation`` (one ascent along the annealed floor, ``CONTINUATION``),
``wide-polish`` (the polished floor at range 12, ``WIDE_POLISH``), ``projected`` (the
annealed floor with projected line searches, and restarts: ``PROJECTED``) and
``projected-finals`` (``PROJECTED`` ending in the finals, ``PROJECTED_FINALS``). Their task fields
(shape, world, seed, budget) are the defaults': a run sets them."""
