"""GMAA* (Oliehoek, Spaan and Vlassis, JAIR 2008) and GMAA*-ICE (Spaan, Oliehoek and
Amato, IJCAI 2011): heuristic search over partial joint policies, one stage at a time.

A node is a *partial joint policy* ``phi^t`` (the actions of stages ``0 .. t-1``). Its
stage-``t`` collaborative Bayesian game has, per agent, a type for each observation history
that occurs under ``phi^t`` (the joint types, their probabilities and joint beliefs come
from the forward pass); a joint type's payoff for joint action ``a`` is
``P(theta) Q^t(b_theta, a)`` with ``Q`` a heuristic (:mod:`.heuristics`). A BG policy
``beta`` extends ``phi^t`` to a child ``phi^{t+1}`` with
``F(phi^{t+1}) = V^{0..t-1}(phi^t) + gamma^t V_BG(beta)``, an upper bound on the value of
every completion when the heuristic is admissible. At the last stage the payoff is the
immediate reward, so ``F`` is the exact value of a full policy: a lower bound on the optimum.

Search: best first on ``F`` (ties: the deeper node). A last-stage node is solved at once (the
best BG policy is its best completion), which may raise the lower bound; the search stops
when no open node's ``F`` exceeds the lower bound: the best full policy is then optimal
(*certified*, if the heuristic is admissible and the BG solver exact). The upper bound at
any time is the largest ``F`` still open, so an unfinished run reports a certified gap.

- ``solver="gmaa"``: a node's children are all BG policies above the lower bound, generated
  at once (GMAA*); types are observation histories.
- ``solver="gmaa-ice"``: *incremental expansion*: a popped node generates only its next-best
  child and goes back in the open list with that child's ``F`` (an upper bound on the rest);
  and *lossless clustering*: an agent's histories with the same distribution over (state,
  the other agent's history) are one type (probabilistically equivalent; the optimal policy
  can give them the same action), which keeps the BGs small.
- ``bg_solver="am"``: every BG is solved by alternating maximisation with restarts, and a
  node has one child, the AM solution (the paper's "GMAA with alternating maximization": one
  forward sweep, k = 1); its value is a full policy's exact value, not certified.

An exact search seeds its lower bound first (AM sweeps, given policies, deepening: see
:func:`gmaa`). Nodes, stages and clustering: :mod:`.partial_policy`. Two agents only.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from shapeform.decpomdp.model import DecPOMDP
from shapeform.decpomdp.planners.bayesian_game import (
    EPS,
    BayesianGame,
    BGSolution,
    components,
    ranked_policies,
    solve_am,
    solve_exact,
)
from shapeform.decpomdp.planners.forward import (
    Clock,
    Forward,
    JointPolicy,
    OutOfTime,
    PlanResult,
    exact_value,
)
from shapeform.decpomdp.planners.heuristics import HEURISTICS, Heuristic
from shapeform.decpomdp.planners.partial_policy import (
    Node,
    Start,
    chain_to,
    component_start,
    heuristic_game,
    next_codes,
    next_stage,
    reward_game,
    root_stage,
    seed_actions,
    walk,
)
from shapeform.errors import ShapeformError

GMAA_SOLVERS = ("gmaa", "gmaa-ice")
BG_SOLVERS = ("exact", "am")
PROGRESS_SECONDS = 10.0
DEEPEN_SHARE = 0.5
"""The share of the remaining time limit the horizon-``h - 1`` run of ``deepen`` may use."""


def gmaa(model: DecPOMDP, horizon: int, *, solver: str = "gmaa-ice", heuristic: str = "qbg",
         bg_solver: str = "exact", restarts: int = 10, seed: int = 0,
         time_limit: float | None = None, discount: float | None = None,
         progress: Callable[[dict], None] | None = None, deepen: bool = True,
         seeds: Sequence[JointPolicy] = (), decompose: bool = False) -> PlanResult:
    """Run GMAA* or GMAA*-ICE (module docstring). ``stats``: ``nodes_expanded``,
    ``open``, ``lower_bound``, ``upper_bound``, ``gap``, ``certified`` (the value is the
    optimum: exact BG solver, search finished), ``heuristic_beliefs``, ``seeded_lower``
    (the lower bound when the search proper starts), with ``deepen`` the horizon-``h - 1``
    run's ``deepen_value``, ``deepen_certified`` and ``deepen_seconds``, and the settings.
    ``progress`` (optional) gets the same counts every ``PROGRESS_SECONDS``.

    An exact search (``bg_solver="exact"``) seeds its lower bound with each joint policy of
    ``seeds`` (any planner's, any horizon: its exact value, and a sweep that follows it and
    solves the last stage exactly) and, if ``deepen``, with its own result at horizon
    ``h - 1`` (computed first, recursively, in ``DEEPEN_SHARE`` of the remaining time,
    sharing the heuristic's memo) extended by an exactly solved last stage. Seeds change
    neither the value of a certified run nor its certificate, only how soon it ends.

    ``decompose``: solve a node whose type graph has split by one exact sub-search per
    connected component (``_Search._decompose``), not by ranking the products of their BG
    policies; off by default (a large component can hold the whole time limit)."""
    if solver not in GMAA_SOLVERS:
        raise ShapeformError(f"unknown GMAA solver {solver!r} (use {'|'.join(GMAA_SOLVERS)})")
    if heuristic not in HEURISTICS:
        raise ShapeformError(f"unknown heuristic {heuristic!r} (use {'|'.join(HEURISTICS)})")
    if bg_solver not in BG_SOLVERS:
        raise ShapeformError(f"unknown BG solver {bg_solver!r} (use {'|'.join(BG_SOLVERS)})")
    if restarts < 1:
        raise ShapeformError(f"--restarts must be at least 1, got {restarts}")
    if model.n_agents != 2:
        raise ShapeformError(f"{model.name}: GMAA* here solves two-agent models, this one has "
                             f"{model.n_agents} agents")
    search = _Search(model, horizon, solver, heuristic, bg_solver, restarts, seed,
                     Clock(time_limit), discount, progress, seeds, deepen, decompose=decompose)
    return search.run()


class _Search:
    """One run of :func:`gmaa`: the open list, the bounds and the best full policy."""

    def __init__(self, model: DecPOMDP, horizon: int, solver: str, heuristic: str,
                 bg_solver: str, restarts: int, seed: int, clock: Clock,
                 discount: float | None, progress: Callable[[dict], None] | None,
                 seeds: Sequence[JointPolicy] = (), deepen: bool = False,
                 memo: dict | None = None, share: _Search | None = None,
                 start: Start | None = None, decompose: bool = False) -> None:
        self.fw = Forward(model, horizon, discount) if share is None else share.fw
        self.start = start
        self.decompose = decompose
        self.seed, self.seeds, self.deepen = seed, seeds, deepen
        self.components_solved = 0
        self.deepened: dict = {}
        self.seeded_lower = -math.inf
        self.best_table: JointPolicy | None = None
        self.h = horizon
        self.solver, self.heuristic_name, self.bg_solver = solver, heuristic, bg_solver
        self.restarts = restarts
        self.rng = np.random.default_rng(seed)
        self.clock = clock
        self.progress = progress
        self.cluster = solver == "gmaa-ice"
        self.incremental = solver == "gmaa-ice"
        if share is None:
            self.heur = Heuristic(self.fw, heuristic, clock, memo)
            self.qmdp = self.heur if heuristic == "qmdp" else Heuristic(self.fw, "qmdp", clock)
        else:
            self.heur, self.qmdp = share.heur, share.qmdp
        self.lower = -math.inf if start is None else start.floor
        self.best: Node | None = None
        self.best_beta: tuple[np.ndarray, np.ndarray] | None = None
        self.open: list = []
        self.tie = itertools.count()
        self.expanded = 0
        self.bg_solved = 0
        self.max_types = 0
        self.last_report = time.perf_counter()
        self.root_f = math.inf
        self.searching = False      # the root is on the open list (before: only its bound)

    # -- the search -------------------------------------------------------------------
    def run(self) -> PlanResult:
        finished = True
        self.current: Node | None = None
        try:
            self._search()
        except OutOfTime:
            finished = False
        current = self.current
        if self.bg_solver == "am" or not self.searching:    # or stopped before the search
            upper = max(self.lower, self.root_f)
        elif finished:
            upper = self.lower
        else:
            upper = max(self.lower, min(self.root_f, self._upper(current)))
        found = self.best is not None or self.best_table is not None
        policy = self._policy() if found else None
        value = self.lower if policy is not None else -math.inf
        gap = upper - value if policy is not None else math.inf
        stats = {
            **self._counts(),
            "upper_bound": upper,
            "gap": gap,
            "relative_gap": gap / abs(value) if policy is not None and value != 0 else
            (0.0 if gap <= EPS else math.inf),
            "certified": finished and self.bg_solver == "exact",
            "seeded_lower": self.seeded_lower,
            **self.deepened,
            "heuristic": self.heuristic_name,
            "bg_solver": self.bg_solver,
            "restarts": self.restarts,
        }
        return PlanResult(self.solver if self.bg_solver == "exact" else f"{self.solver}-am",
                          self.h, value, policy, self.clock.elapsed(), finished, stats)

    def _search(self) -> None:
        """The search proper (raises :class:`OutOfTime`; ``self.current``: the node being
        expanded then)."""
        t0 = 0 if self.start is None else self.start.t
        root = Node(t0, None, None, 0.0, math.inf)
        self._materialise(root)
        # Q_MDP first: its bound and an AM sweep on it are cheap, so a run stopped while
        # the chosen heuristic is computed still has a policy and a certified gap.
        self.root_f = root.f = self._root_bound(root, self.qmdp)
        if self.bg_solver == "exact":
            self._sweep_am(root, self.qmdp)
        self.root_f = root.f = min(self.root_f, self._root_bound(root, self.heur))
        if self.bg_solver == "exact" and self.heur is not self.qmdp:
            self._sweep_am(root, self.heur)
        if self.bg_solver == "exact" and self.start is None:
            self._seed(root)
        self.seeded_lower = self.lower
        self._push(root)
        self.searching = True
        while self.open:
            neg_f, _, _, node = heapq.heappop(self.open)
            self.current = node
            if -neg_f <= self.lower + EPS:
                self.open.clear()
                break
            self._expand(node)
            self.current = None
            self._report()

    def _counts(self) -> dict:
        return {"nodes_expanded": self.expanded, "open": len(self.open),
                "components_solved": self.components_solved,
                "lower_bound": self.lower, "bg_solved": self.bg_solved,
                "max_types": self.max_types, "heuristic_beliefs": self.heur.beliefs_visited}

    def _upper(self, current: Node | None) -> float:
        tops = [-e[0] for e in self.open] + ([] if current is None else [current.f])
        return max([self.lower, *tops])

    def _report(self) -> None:
        if self.progress is None:
            return
        now = time.perf_counter()
        if now - self.last_report >= PROGRESS_SECONDS:
            self.last_report = now
            self.progress({**self._counts(), "upper_bound": self._upper(None),
                           "seconds": self.clock.elapsed()})

    def _push(self, node: Node) -> None:
        heapq.heappush(self.open, (-node.f, -node.t, next(self.tie), node))

    def _expand(self, node: Node) -> None:
        """Pop-time work on ``node``: solve it if it is at the last stage, else generate its
        next child (ICE) or all its children (GMAA*)."""
        self.expanded += 1
        if node.stage is None:
            self._materialise(node)
        t = node.t
        scale = self.fw.gamma**t
        if t == self.h - 1:
            game = node.reward_game
            if self.bg_solver == "exact":
                sol = solve_exact(game, (self.lower - node.v_past) / scale, self.clock)
            else:
                sol = solve_am(game, self.rng, self.restarts, self.clock)
            self.bg_solved += 1
            if sol is not None:
                self._offer(node, sol, node.v_past + scale * sol.value)
            node.exhausted = True
            self._release(node)
            return
        if node.children is None and self.bg_solver == "exact" and self.decompose:
            parts = components(self._heuristic_game(node))
            if len(parts) > 1:
                self._decompose(node, parts)
                return
        if node.children is None:
            node.children = self._children(node)
        while True:
            sol = next(node.children, None)
            if sol is None:
                self._close(node)
                return
            child = Node(t + 1, node, (sol.beta0, sol.beta1),
                         node.v_past + scale * node.reward_game.value(sol.beta0, sol.beta1),
                         node.v_past + scale * sol.value)
            if child.f <= self.lower + EPS:
                self._close(node)
                return
            node.pending += 1
            self._push(child)
            if self.incremental:
                node.f = child.f
                self._push(node)
                return

    def _close(self, node: Node) -> None:
        node.children = None
        node.exhausted = True
        self._release(node)

    def _release(self, node: Node) -> None:
        """Free a node's stage once it will generate no more children and every child has
        been materialised."""
        if node.exhausted and node.pending == 0:
            node.stage = node.reward_game = node.joint_type = None

    def _decompose(self, node: Node,
                   parts: list[tuple[BayesianGame, np.ndarray, np.ndarray]]) -> None:
        """Solve a node whose stage-``t`` type graph has several connected components.

        Every later history extends one stage-``t`` type, and a later joint type extends a
        stage-``t`` joint type, so the particles of different components never meet again:
        a completion's value is the sum over components of the value of its part, and the
        parts are chosen independently. The best completion is the sum of each component's
        best one, found by an exact sub-search from stage ``t`` (itself decomposing where its
        type graph splits again). A component need only beat what the lower bound leaves
        it after the others' exact values (solved ones) or upper bounds (the BG maximum of
        their heuristic payoffs); if one cannot, no completion beats the lower bound."""
        t, stage = node.t, node.stage
        scale = self.fw.gamma**t
        uppers = []
        for sub, _, _ in parts:
            sol = solve_exact(sub, clock=self.clock)
            assert sol is not None
            uppers.append(scale * sol.value)
        chain = chain_to(node)
        tables, at = walk(chain, [c.beta for c in chain[1:]], self.start, self.fw.n_obs)
        got, rest = 0.0, sum(uppers)
        for (_, g0, g1), upper in zip(parts, uppers):
            rest -= upper
            start = component_start(t, stage, at, g0, g1,
                                    self.lower - node.v_past - got - rest)
            sub = _Search(self.fw.model, self.h, self.solver, self.heuristic_name,
                          self.bg_solver, self.restarts, self.seed, self.clock, self.fw.gamma,
                          None, share=self, start=start, decompose=self.decompose)
            try:
                sub._search()
            finally:
                self.expanded += sub.expanded
                self.bg_solved += sub.bg_solved
                self.components_solved += 1 + sub.components_solved
                self.max_types = max(self.max_types, sub.max_types)
            if sub.best is None and sub.best_table is None:
                break                           # this component cannot reach its floor
            got += sub.lower
            for i in range(2):
                tables[i].update(sub._policy()[i])
        else:
            self._offer_table(tables, node.v_past + got)
        self._close(node)

    def _children(self, node: Node) -> Iterator[BGSolution]:
        game = self._heuristic_game(node)
        scale = self.fw.gamma**node.t
        self.bg_solved += 1
        if self.bg_solver == "am":
            return iter([solve_am(game, self.rng, self.restarts, self.clock)])
        return ranked_policies(game, lambda: (self.lower - node.v_past) / scale, self.clock)

    def _offer(self, node: Node, sol: BGSolution, value: float) -> None:
        if value > self.lower + EPS:
            self.lower = value
            self.best, self.best_beta = node, (sol.beta0, sol.beta1)
            self.best_table = None

    def _offer_table(self, policy: JointPolicy, value: float | None = None) -> None:
        """Offer a joint policy of history tables at ``value`` (default: its exact value,
        missing histories taking action 0)."""
        tables = [dict(p) for p in policy]
        if value is None:
            value = exact_value(self.fw, tables, [lambda _h: 0, lambda _h: 0], self.clock)
        if value > self.lower + EPS:
            self.lower = value
            self.best, self.best_beta, self.best_table = None, None, tables

    def _seed(self, root: Node) -> None:
        """Raise the lower bound with the seed policies and, if ``deepen``, GMAA*'s own
        optimum (or best policy in its share of the time) at horizon ``h - 1``, extended by
        an exactly solved last stage."""
        seeds = list(self.seeds)
        if self.deepen and self.h > 1:
            remaining = self.clock.deadline - time.perf_counter()
            share = None if math.isinf(remaining) else max(0.0, DEEPEN_SHARE * remaining)
            sub = _Search(self.fw.model, self.h - 1, self.solver, self.heuristic_name,
                          self.bg_solver, self.restarts, self.seed, Clock(share),
                          self.fw.gamma, None, (), True, self.heur.memo,
                          decompose=self.decompose)
            result = sub.run()
            self.deepened = {"deepen_value": result.value,
                             "deepen_certified": result.stats["certified"],
                             "deepen_seconds": result.seconds}
            if result.policy is not None:
                seeds.append(result.policy)
        for seed in seeds:
            self._sweep_seed(root, seed)
            self._offer_table(seed)

    def _root_bound(self, root: Node, heur: Heuristic) -> float:
        """The root's BG maximum on ``heur``'s payoffs (``max_a Q^0(b0, a)`` at stage 0):
        an upper bound on the optimum."""
        game = root.reward_game if root.t == self.h - 1 else self._heuristic_game(root, heur)
        if game.type0.size == 1:
            best = float(game.payoff.max())
        else:
            sol = solve_exact(game, clock=self.clock)
            assert sol is not None
            best = sol.value
        return self.fw.gamma**root.t * best

    def _sweep_am(self, root: Node, heur: Heuristic) -> None:
        """One forward sweep with AM-solved BGs on ``heur``'s payoffs: a lower bound."""
        def am(node: Node) -> tuple[np.ndarray, np.ndarray]:
            sol = solve_am(self._heuristic_game(node, heur), self.rng, self.restarts,
                           self.clock)
            return sol.beta0, sol.beta1

        self._sweep(root, am, lambda node: solve_am(node.reward_game, self.rng,
                                                    self.restarts, self.clock))

    def _sweep_seed(self, root: Node, seed: JointPolicy) -> None:
        """A sweep that follows ``seed`` (a type takes its first history's action) while it
        has an action for every type, then AM; the last stage solved exactly. Worth at least
        ``seed`` if it gives a type's histories one action (e.g. GMAA*'s, shorter horizon)."""
        codes, types = [np.zeros(1, np.int64)] * 2, [np.zeros(1, np.int64)] * 2
        following = [True]

        def choose(node: Node) -> tuple[np.ndarray, np.ndarray]:
            if node.t > 0 and following[0]:
                for i in range(2):
                    codes[i], types[i] = next_codes(codes[i], types[i], node.keys[0][i],
                                                    node.keys[1][i], int(self.fw.n_obs[i]))
            if following[0]:
                b0, b1 = (seed_actions(seed[i], node.t, codes[i], types[i],
                                       node.stage.n_types[i]) for i in range(2))
                if b0 is not None and b1 is not None:
                    return b0, b1
                following[0] = False
            sol = solve_am(self._heuristic_game(node), self.rng, self.restarts, self.clock)
            return sol.beta0, sol.beta1

        def last(node: Node) -> BGSolution | None:
            scale = self.fw.gamma**node.t
            return solve_exact(node.reward_game, (self.lower - node.v_past) / scale,
                               self.clock)

        self._sweep(root, choose, last)

    def _sweep(self, root: Node, choose: Callable[[Node], tuple[np.ndarray, np.ndarray]],
               last: Callable[[Node], BGSolution | None]) -> None:
        """One forward sweep from the root: ``choose`` gives each stage's BG policy and
        ``last`` solves the last stage (None: nothing better than the lower bound); the
        full policy is offered as an incumbent."""
        node = root
        while True:
            scale = self.fw.gamma**node.t
            if node.t == self.h - 1:
                sol = last(node)
                if sol is not None:
                    self._offer(node, sol, node.v_past + scale * sol.value)
                return
            beta = choose(node)
            child = Node(node.t + 1, node, beta,
                         node.v_past + scale * node.reward_game.value(*beta), math.inf)
            node.pending += 1
            self._materialise(child)
            node = child

    # -- stages, types and games ------------------------------------------------------
    def _materialise(self, node: Node) -> None:
        """The node's stage-``t`` particles and types (from its parent's), and its reward
        game (payoff ``sum_s p(s, theta) R(s, a)``)."""
        fw = self.fw
        if node.parent is None and self.start is not None:
            stage = self.start.stage
        elif node.parent is None:
            stage = root_stage(fw)
        else:
            parent = node.parent
            stage = next_stage(self.fw, parent.stage, node.beta, self.cluster)
            parent.pending -= 1
            self._release(parent)
        node.stage = stage
        node.keys = (stage.raw, stage.cluster)
        self.max_types = max(self.max_types, *stage.n_types)
        node.reward_game, node.joint_type = reward_game(fw, stage)

    def _heuristic_game(self, node: Node, heur: Heuristic | None = None) -> BayesianGame:
        """The node's BG on ``heur``'s payoffs (default: the search's heuristic)."""
        return heuristic_game(self.fw, node, heur or self.heur)

    # -- the policy -------------------------------------------------------------------
    def _policy(self) -> JointPolicy:
        """The best full policy as tables over observation histories ``(t, code)``."""
        if self.best_table is not None:
            return self.best_table
        chain = chain_to(self.best)
        betas = [chain[k + 1].beta for k in range(len(chain) - 1)] + [self.best_beta]
        return walk(chain, betas, self.start, self.fw.n_obs)[0]
