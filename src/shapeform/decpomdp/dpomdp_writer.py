"""Write a :class:`DecPOMDP` in the MADP toolbox's ``.dpomdp`` format (ALGORITHMS.md
section 8).

:func:`format_dpomdp` gives the text, in forms the MADP toolbox reads (the grammar is in
:mod:`~.dpomdp_reader`); :func:`write_dpomdp` writes it to a file atomically. Numbers use
Python's shortest round-trip repr, so reading the text back gives the same model.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from shapeform.atomic import write_text_atomic
from shapeform.decpomdp.model import DecPOMDP
from shapeform.errors import ShapeformError


def _names_or_count(names: tuple[str, ...]) -> str:
    if names == tuple(str(i) for i in range(len(names))):
        return str(len(names))
    return " ".join(names)


def _num(x: float) -> str:
    return repr(float(x))


def format_dpomdp(model: DecPOMDP, comment: str = "") -> str:
    """The model as ``.dpomdp`` text in the forms the MADP toolbox reads.

    ``T`` and ``O`` are written entry by entry (``O`` with ``*`` for the joint action when a
    state's observation row is the same for every joint action), rewards as
    ``R: <ja> : <s> : * : * : r`` for every nonzero ``R(s, ja)``. Numbers are written with
    Python's shortest round-trip repr, so reading the text back gives the same model.
    """
    n = model.n_agents
    out = _header_lines(model, comment)

    def joint(names: tuple[tuple[str, ...], ...], parts: np.ndarray) -> str:
        return " ".join(names[i][int(parts[i])] for i in range(n))

    ja_parts = model.split_action(np.arange(model.n_joint_actions)).reshape(-1, n)
    ja_names = [joint(model.actions, p) for p in ja_parts]
    jo_parts = model.split_observation(np.arange(model.n_joint_observations)).reshape(-1, n)
    jo_names = [joint(model.observations, p) for p in jo_parts]
    t_ja, t_s, t_next, t_p = model.trans
    for a, s, s2, p in zip(t_ja.tolist(), t_s.tolist(), t_next.tolist(), t_p.tolist()):
        out.append(f"T: {ja_names[a]} : {model.states[s]} : {model.states[s2]} : {_num(p)}")
    out += _observation_lines(model, ja_names, jo_names)
    for a, s in zip(*np.nonzero(model.reward)):
        r = model.reward[a, s]
        out.append(f"R: {ja_names[a]} : {model.states[s]} : * : * : {_num(r)}")
    return "\n".join(out) + "\n"


def _header_lines(model: DecPOMDP, comment: str) -> list[str]:
    """The comment (default: the model's name) and the declarations."""
    out: list[str] = []
    for line in (comment or f"{model.name}, written by shapeform").splitlines():
        out.append(f"# {line}")
    out.append(f"agents: {_names_or_count(model.agents)}")
    out.append(f"discount: {_num(model.discount)}")
    out.append("values: reward")
    out.append(f"states: {_names_or_count(model.states)}")
    out.append("start:")
    if np.all(model.start == model.start[0]):
        out.append("uniform")
    else:
        out.append(" ".join(_num(p) for p in model.start))
    out.append("actions:")
    out += [_names_or_count(a) for a in model.actions]
    out.append("observations:")
    out += [_names_or_count(o) for o in model.observations]
    return out


def _observation_lines(model: DecPOMDP, ja_names: list[str], jo_names: list[str],
                       ) -> list[str]:
    """``O:`` entries by end state; ``*`` for the joint action when the state's row is the
    same for every joint action."""
    out: list[str] = []
    o_ja, o_next, o_jo, o_p = model.obs
    by_state: dict[int, list[tuple[int, int, float]]] = {}
    for a, s2, jo, p in zip(o_ja.tolist(), o_next.tolist(), o_jo.tolist(), o_p.tolist()):
        by_state.setdefault(s2, []).append((a, jo, p))
    for s2 in sorted(by_state):
        entries = by_state[s2]
        rows: dict[int, list[tuple[int, float]]] = {}
        for a, jo, p in entries:
            rows.setdefault(a, []).append((jo, p))
        first = rows[entries[0][0]]
        if len(rows) == model.n_joint_actions and all(r == first for r in rows.values()):
            for jo, p in first:
                out.append(f"O: * : {model.states[s2]} : {jo_names[jo]} : {_num(p)}")
        else:
            for a, jo, p in entries:
                out.append(f"O: {ja_names[a]} : {model.states[s2]} : {jo_names[jo]} : {_num(p)}")
    return out


def write_dpomdp(model: DecPOMDP, path: str | os.PathLike[str], comment: str = "") -> None:
    """Write ``model`` to ``path`` atomically (a temporary file in the same folder, renamed)."""
    try:
        write_text_atomic(Path(path), format_dpomdp(model, comment))
    except OSError as exc:
        raise ShapeformError(f"{path}: cannot write the file ({exc})") from None
