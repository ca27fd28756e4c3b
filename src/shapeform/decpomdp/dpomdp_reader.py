"""Read the MADP toolbox's ``.dpomdp`` format (ALGORITHMS.md section 8).

The format is line oriented and case sensitive; ``#`` starts a comment that runs to the end
of the line. The header declares, once each: ``agents:`` (a count or names),
``discount:``, ``values: reward|cost``, ``states:`` (a count or names), ``start:`` (a line
of probabilities, ``uniform``, or one state; or ``start include:`` / ``start exclude:`` a
list of states), ``actions:`` and ``observations:`` (then one line per agent: a count or
names). The body is a list of entries; a later entry overrides an earlier one:

- ``T: <ja> : <s> : <s'> : <p>``, ``T: <ja> : <s> :`` and a row over ``s'``,
  ``T: <ja> :`` and an ``|S| x |S|`` matrix, ``uniform`` or ``identity``;
- ``O: <ja> : <s'> : <jo> : <p>``, ``O: <ja> : <s'> :`` and a row over ``jo``,
  ``O: <ja> :`` and an ``|S| x |JO|`` matrix, ``uniform`` (or ``identity`` if square);
- ``R: <ja> : <s> : <s'> : <jo> : <r>``, ``R: <ja> : <s> : <s'> :`` and a row over
  ``jo``, ``R: <ja> : <s> :`` and an ``|S| x |JO|`` matrix.

A joint action (observation) is one component per agent, each a name, an index or ``*``,
or a single joint index (last agent fastest), or a single ``*``. A state is a name, an index
or ``*``. Unspecified ``T`` and ``O`` entries are 0 and every row must sum to 1; unspecified
rewards are 0. The reader keeps rewards as the expected ``R(s, ja)``, which is all a planner
needs. Every problem is reported as ``file:line: what is wrong`` in a :class:`DpomdpError`.

Observation names of the form ``y<code>`` (what :func:`~.dpomdp_writer.write_dpomdp` writes
for the shape-formation model) are read back as the simulator's observation codes.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shapeform.decpomdp import dpomdp_limits as limits
from shapeform.decpomdp.model import PROB_TOL, DecPOMDP, coo_sorted
from shapeform.errors import ShapeformError
from shapeform.schema import read_text
from shapeform.task import N_OBS


class DpomdpError(ShapeformError):
    """A ``.dpomdp`` file that cannot be read: the message names the file, line and problem."""


_KEYWORD = re.compile(
    r"^\s*(agents|discount|values|states|start\s+include|start\s+exclude|start|actions|"
    r"observations|T|O|R)\s*:(.*)$"
)
_HEADER = ("agents", "discount", "values", "states", "start", "actions", "observations")
_CODE_NAME = re.compile(r"^y([0-9]{1,4})$")



@dataclass
class _Section:
    keyword: str
    line: int
    rest: str
    more: list[tuple[int, str]]

    def tokens(self) -> list[str]:
        out = self.rest.split()
        for _, text in self.more:
            out += text.split()
        return out


class _Rows:
    """Rows of a sparse stochastic matrix being built: ``key -> {col: p}`` or a dense row.

    Later writes override earlier ones, entry by entry or row by row."""

    def __init__(self, n_cols: int, fail=None, kind: str = "") -> None:
        self.n_cols = n_cols
        self.rows: dict[int, dict[int, float] | np.ndarray] = {}
        self.line: dict[int, int] = {}
        self.stored = 0
        self._fail, self._kind = fail, kind

    def reserve(self, count: int, line: int) -> None:
        self.stored += count
        if self.stored > limits.MAX_ENTRIES and self._fail is not None:
            self._fail(line, limits.entries_problem(self._kind, self.stored))

    def set_entries(self, keys: list[int], cols: list[int], p: float, line: int) -> None:
        self.reserve(len(keys) * len(cols), line)
        for k in keys:
            row = self.rows.get(k)
            if row is None:
                row = self.rows[k] = {}
            if isinstance(row, dict):
                for c in cols:
                    row[c] = p
            else:
                row[cols] = p
            self.line[k] = line

    def set_row(self, key: int, row: dict[int, float] | np.ndarray, line: int) -> None:
        self.reserve(len(row), line)
        self.rows[key] = row.copy()
        self.line[key] = line

    def get(self, key: int, col: int) -> float:
        row = self.rows.get(key)
        if row is None:
            return 0.0
        if isinstance(row, dict):
            return row.get(col, 0.0)
        return float(row[col])

    def coo(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        keys, cols, probs = [], [], []
        for k, row in self.rows.items():
            if isinstance(row, dict):
                keys += [k] * len(row)
                cols += list(row.keys())
                probs += list(row.values())
            else:
                nz = np.flatnonzero(row)
                keys += [k] * nz.size
                cols += nz.tolist()
                probs += row[nz].tolist()
        return np.array(keys, dtype=np.int64), np.array(cols, dtype=np.int64), np.array(probs)


class _Reader:
    def __init__(self, text: str, source: str) -> None:
        self.source = source
        self.sections: list[_Section] = []
        for number, raw in enumerate(text.splitlines(), start=1):
            content = raw.split("#", 1)[0].strip()
            if not content:
                continue
            match = _KEYWORD.match(content)
            if match:
                keyword = re.sub(r"\s+", " ", match.group(1))
                self.sections.append(_Section(keyword, number, match.group(2).strip(), []))
            elif not self.sections:
                self.fail(number, f"expected a declaration such as 'agents:', got {content!r}")
            else:
                self.sections[-1].more.append((number, content))

    def fail(self, line: int, problem: str) -> None:
        raise DpomdpError(f"{self.source}:{line}: {problem}")

    # -- header -----------------------------------------------------------------------
    def names(self, sec: _Section, tokens: list[str], what: str) -> tuple[str, ...]:
        if not tokens:
            self.fail(sec.line, f"'{sec.keyword}:' declares no {what}")
        problem = limits.count_problem(sec.keyword, tokens, what)
        if problem:
            self.fail(sec.line, problem)
        if len(tokens) == 1 and tokens[0].isdigit():
            return tuple(str(i) for i in range(int(tokens[0])))
        if len(set(tokens)) != len(tokens):
            dup = next(t for t in tokens if tokens.count(t) > 1)
            self.fail(sec.line, f"'{sec.keyword}:' names {dup!r} twice")
        return tuple(tokens)

    def number(self, token: str, line: int, what: str) -> float:
        try:
            value = float(token)
        except ValueError:
            self.fail(line, f"{what}: {token!r} is not a number")
        if not math.isfinite(value):
            self.fail(line, f"{what}: {token!r} is not a finite number")
        return value

    def read(self) -> DecPOMDP:
        header, body = self.split()
        agents, sign = self.declarations(header)
        S = len(self.states)
        start = self.start(header.get("start"))

        if self.n_ja * S > limits.MAX_ENTRIES:
            self.fail(header["states"].line, limits.entries_problem("R", S * self.n_ja))
        self.T = _Rows(S, self.fail, "T")
        self.O = _Rows(self.n_jo, self.fail, "O")
        self.R2 = np.zeros((self.n_ja, S))
        self.R_over: dict[int, dict[tuple[int, int], float]] = {}
        for sec in body:
            {"T": self.entry_t, "O": self.entry_o, "R": self.entry_r}[sec.keyword](sec)

        t_key, t_col, t_p = self.T.coo()
        o_key, o_col, o_p = self.O.coo()
        trans = coo_sorted(t_key // S, t_key % S, t_col, t_p)
        obs = coo_sorted(o_key // S, o_key % S, o_col, o_p)
        self.check_rows(self.T, "T", "state")
        self.check_rows(self.O, "O", "end state")
        reward = self.R2.copy()
        for key, entries in self.R_over.items():
            base = self.R2.flat[key]
            for (s2, jo), r in entries.items():
                weight = self.T.get(key, s2) * self.O.get(key // S * S + s2, jo)
                reward.flat[key] += weight * (r - base)
        codes = self.observation_codes()
        return DecPOMDP(
            agents=agents,
            states=self.states,
            actions=self.actions,
            observations=self.observations,
            discount=self.discount,
            start=start,
            trans=trans,
            obs=obs,
            reward=sign * reward,
            name=Path(self.source).stem,
            observation_codes=codes,
        )

    def split(self) -> tuple[dict[str, _Section], list[_Section]]:
        """The header declarations by keyword (each once, all before the body) and the
        body's T/O/R entries in order."""
        header: dict[str, _Section] = {}
        body: list[_Section] = []
        for sec in self.sections:
            key = "start" if sec.keyword.startswith("start") else sec.keyword
            if key in ("T", "O", "R"):
                body.append(sec)
                continue
            if body:
                self.fail(sec.line, f"'{sec.keyword}:' after the first T/O/R entry")
            if key in header:
                self.fail(sec.line, f"'{key}:' declared twice (first on line {header[key].line})")
            header[key] = sec
        for key in _HEADER:
            if key not in header and key != "start":
                self.fail(1, f"the header has no '{key}:' declaration")
        return header, body

    def declarations(self, header: dict[str, _Section]) -> tuple[tuple[str, ...], float]:
        """Read the header but ``start:``: sets the discount, the names and their indices
        and the joint sizes; returns the agents and the sign of the values (cost: -1)."""
        agents = self.names(header["agents"], header["agents"].tokens(), "agents")
        n = len(agents)
        sec = header["discount"]
        tok = sec.tokens()
        if len(tok) != 1:
            self.fail(sec.line, "'discount:' takes one number")
        self.discount = self.number(tok[0], sec.line, "discount")
        if not 0 <= self.discount <= 1:
            self.fail(sec.line, f"discount {self.discount} is not in [0, 1]")
        sec = header["values"]
        if sec.tokens() not in (["reward"], ["cost"]):
            self.fail(sec.line, "'values:' must be 'reward' or 'cost'")
        sign = 1.0 if sec.tokens() == ["reward"] else -1.0
        self.states = self.names(header["states"], header["states"].tokens(), "states")
        self.state_index = {s: i for i, s in enumerate(self.states)}
        self.actions = self.per_agent(header["actions"], n, "actions")
        self.observations = self.per_agent(header["observations"], n, "observations")
        self.action_index = [{a: k for k, a in enumerate(acts)} for acts in self.actions]
        self.obs_index = [{o: k for k, o in enumerate(obs)} for obs in self.observations]
        self.n_ja = math.prod(len(a) for a in self.actions)
        self.n_jo = math.prod(len(o) for o in self.observations)
        for kind, count in (("actions", self.n_ja), ("observations", self.n_jo)):
            if count > limits.MAX_JOINT:
                self.fail(header[kind].line, limits.joint_problem(kind, count))
        return agents, sign

    def per_agent(self, sec: _Section, n: int, what: str) -> tuple[tuple[str, ...], ...]:
        lines = ([(sec.line, sec.rest)] if sec.rest else []) + sec.more
        if len(lines) != n:
            self.fail(sec.line, f"'{what}:' needs one line per agent ({n}), found {len(lines)}")
        return tuple(self.names(sec, text.split(), what) for _, text in lines)

    def start(self, sec: _Section | None) -> np.ndarray:
        S = len(self.states)
        if sec is None:
            return np.full(S, 1.0 / S)
        tokens = sec.tokens()
        if sec.keyword in ("start include", "start exclude"):
            if not tokens:
                self.fail(sec.line, f"'{sec.keyword}:' lists no states")
            chosen = np.zeros(S, dtype=bool)
            for t in tokens:
                chosen[self.state(t, sec.line, wildcard=False)] = True
            if sec.keyword == "start exclude":
                chosen = ~chosen
            if not chosen.any():
                self.fail(sec.line, f"'{sec.keyword}:' leaves no start state")
            return chosen / chosen.sum()
        if tokens == ["uniform"]:
            return np.full(S, 1.0 / S)
        if len(tokens) == 1 and (tokens[0] in self.state_index or limits.is_index(tokens[0])):
            b0 = np.zeros(S)
            b0[self.state(tokens[0], sec.line, wildcard=False)] = 1.0
            return b0
        if len(tokens) != S:
            self.fail(sec.line, f"'start:' needs {S} probabilities, 'uniform' or a state; "
                      f"found {len(tokens)} values")
        b0 = np.array([self.number(t, sec.line, "start") for t in tokens])
        if np.any(b0 < 0) or abs(b0.sum() - 1) > PROB_TOL:
            self.fail(sec.line, f"the start probabilities sum to {b0.sum():.9g}, not 1")
        return b0

    # -- indices ----------------------------------------------------------------------
    def state(self, token: str, line: int, wildcard: bool = True) -> list[int]:
        if token == "*" and wildcard:
            return list(range(len(self.states)))
        if token in self.state_index:
            return [self.state_index[token]]
        if limits.is_index(token) and int(token) < len(self.states):
            return [int(token)]
        self.fail(line, f"unknown state {token!r}")
        return []

    def joint(self, field: str, line: int, kind: str) -> list[int]:
        """Joint indices (last agent fastest) named by a joint action/observation field."""
        names = self.actions if kind == "action" else self.observations
        index = self.action_index if kind == "action" else self.obs_index
        tokens = field.split()
        n = len(names)
        total = self.n_ja if kind == "action" else self.n_jo
        if len(tokens) == 1 and n > 1:
            t = tokens[0]
            if t == "*":
                return list(range(total))
            if limits.is_index(t) and int(t) < total:
                return [int(t)]
            self.fail(line, f"{t!r} is not a joint {kind} (give one {kind} per agent, "
                      f"a joint index below {total} or '*')")
        if len(tokens) != n:
            self.fail(line, f"a joint {kind} needs {n} components, found {len(tokens)}")
        out = [0]
        for i, t in enumerate(tokens):
            size = len(names[i])
            if t == "*":
                comp = list(range(size))
            elif t in index[i]:
                comp = [index[i][t]]
            elif limits.is_index(t) and int(t) < size:
                comp = [int(t)]
            else:
                self.fail(line, f"unknown {kind} {t!r} for agent {i}")
            out = [j * size + c for j in out for c in comp]
        return out

    def fields(self, sec: _Section, counts: tuple[int, ...]) -> list[str]:
        fields = [f.strip() for f in sec.rest.split(":")]
        if len(fields) not in counts:
            self.fail(sec.line, f"'{sec.keyword}:' entry has {len(fields)} fields separated "
                      f"by ':', expected {' or '.join(str(c) for c in counts)}")
        return fields

    def data(self, sec: _Section, first: str) -> list[str]:
        return first.split() + [t for _, text in sec.more for t in text.split()]

    def matrix(self, sec: _Section, tokens: list[str], rows: int, cols: int) -> np.ndarray:
        if len(tokens) != rows * cols:
            self.fail(sec.line, f"expected {rows * cols} numbers ({rows} x {cols}), "
                      f"found {len(tokens)}")
        values = [self.number(t, sec.line, f"{sec.keyword} entry") for t in tokens]
        return np.array(values).reshape(rows, cols)

    def no_more(self, sec: _Section) -> None:
        if sec.more:
            self.fail(sec.more[0][0], f"unexpected line {sec.more[0][1]!r} after a single entry")

    # -- body -------------------------------------------------------------------------
    def entry_t(self, sec: _Section) -> None:
        S = len(self.states)
        f = self.fields(sec, (2, 3, 4))
        jas = self.joint(f[0], sec.line, "action")
        if len(f) == 4:
            self.no_more(sec)
            p = self.number(f[3], sec.line, "T probability")
            keys = [ja * S + s for ja in jas for s in self.state(f[1], sec.line)]
            self.T.set_entries(keys, self.state(f[2], sec.line), p, sec.line)
        elif len(f) == 3:
            row = self.matrix(sec, self.data(sec, f[2]), 1, S)[0]
            for ja in jas:
                for s in self.state(f[1], sec.line):
                    self.T.set_row(ja * S + s, row, sec.line)
        else:
            tokens = self.data(sec, f[1])
            for s in range(S):
                if tokens == ["identity"]:
                    row: dict[int, float] | np.ndarray = {s: 1.0}
                elif tokens == ["uniform"]:
                    row = np.full(S, 1.0 / S)
                else:
                    row = self.matrix(sec, tokens, S, S)[s]
                for ja in jas:
                    self.T.set_row(ja * S + s, row, sec.line)

    def entry_o(self, sec: _Section) -> None:
        S, JO = len(self.states), self.n_jo
        f = self.fields(sec, (2, 3, 4))
        jas = self.joint(f[0], sec.line, "action")
        if len(f) == 4:
            self.no_more(sec)
            p = self.number(f[3], sec.line, "O probability")
            keys = [ja * S + s for ja in jas for s in self.state(f[1], sec.line)]
            self.O.set_entries(keys, self.joint(f[2], sec.line, "observation"), p, sec.line)
        elif len(f) == 3:
            row = self.matrix(sec, self.data(sec, f[2]), 1, JO)[0]
            for ja in jas:
                for s in self.state(f[1], sec.line):
                    self.O.set_row(ja * S + s, row, sec.line)
        else:
            tokens = self.data(sec, f[1])
            if tokens == ["identity"] and S != JO:
                self.fail(sec.line, f"'identity' needs as many joint observations ({JO}) "
                          f"as states ({S})")
            mat = None
            if tokens not in (["identity"], ["uniform"]):
                mat = self.matrix(sec, tokens, S, JO)
            for s in range(S):
                if tokens == ["identity"]:
                    row: dict[int, float] | np.ndarray = {s: 1.0}
                elif mat is None:
                    row = np.full(JO, 1.0 / JO)
                else:
                    row = mat[s]
                for ja in jas:
                    self.O.set_row(ja * S + s, row, sec.line)

    def entry_r(self, sec: _Section) -> None:
        S, JO = len(self.states), self.n_jo
        f = self.fields(sec, (3, 4, 5))
        jas = self.joint(f[0], sec.line, "action")
        keys = [ja * S + s for ja in jas for s in self.state(f[1], sec.line)]
        if len(f) == 5:
            self.no_more(sec)
            r = self.number(f[4], sec.line, "reward")
            if f[2] == "*" and f[3].split() == ["*"]:
                self.R2.flat[keys] = r
                for k in keys:
                    self.R_over.pop(k, None)
                return
            ends = self.state(f[2], sec.line)
            jos = self.joint(f[3], sec.line, "observation")
            for k in keys:
                over = self.R_over.setdefault(k, {})
                for s2 in ends:
                    for jo in jos:
                        over[(s2, jo)] = r
            return
        if len(f) == 4:
            ends = self.state(f[2], sec.line)
            mat = np.repeat(self.matrix(sec, self.data(sec, f[3]), 1, JO), len(ends), axis=0)
        else:
            ends = list(range(S))
            mat = self.matrix(sec, self.data(sec, f[2]), S, JO)
        for k in keys:
            over = self.R_over.setdefault(k, {})
            for row, s2 in zip(mat, ends):
                for jo in range(JO):
                    over[(s2, jo)] = float(row[jo])

    def check_rows(self, rows: _Rows, kind: str, what: str) -> None:
        S = len(self.states)
        for ja in range(self.n_ja):
            for s in range(S):
                key = ja * S + s
                row = rows.rows.get(key)
                total = 0.0 if row is None else float(
                    sum(row.values()) if isinstance(row, dict) else row.sum()
                )
                values = [] if row is None else (
                    list(row.values()) if isinstance(row, dict) else row.tolist()
                )
                bad_value = any(v < -PROB_TOL or v > 1 + PROB_TOL for v in values)
                if abs(total - 1.0) > PROB_TOL or bad_value:
                    acts = np.unravel_index(ja, [len(a) for a in self.actions])
                    name = " ".join(self.actions[i][int(u)] for i, u in enumerate(acts))
                    problem = "has a value outside [0, 1]" if bad_value else (
                        f"sums to {total:.9g}, not 1"
                    )
                    self.fail(
                        rows.line.get(key, self.sections[-1].line),
                        f"the {kind} row for joint action '{name}' and {what} "
                        f"{self.states[s]!r} {problem}",
                    )

    def observation_codes(self) -> tuple[np.ndarray, ...] | None:
        codes = []
        for names in self.observations:
            matches = [_CODE_NAME.match(o) for o in names]
            if not all(m and int(m.group(1)) < N_OBS for m in matches):  # simulator codes
                return None
            codes.append(np.array([int(m.group(1)) for m in matches if m], dtype=np.int64))
        return tuple(codes)


def parse_dpomdp(text: str, source: str = "<text>") -> DecPOMDP:
    """Parse the text of a ``.dpomdp`` file; ``source`` names it in error messages."""
    return _Reader(text, source).read()


def read_dpomdp(path: str | os.PathLike[str]) -> DecPOMDP:
    """Read a ``.dpomdp`` file; raise :class:`DpomdpError` (file:line: problem) if invalid."""
    try:
        text = read_text(path, ".dpomdp file", limits.MAX_FILE_BYTES)
    except ShapeformError as exc:
        raise DpomdpError(str(exc)) from None
    return parse_dpomdp(text, str(path))
