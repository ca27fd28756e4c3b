"""A deterministic joint policy of observation histories as a JSON file.

``{"format": "shapeform-history-policy", "version": 1, "horizon": h, "agents": [[[t,
code, action], ...], ...]}``: per agent, the action of each history key ``(t, code)`` the
planner stored (:mod:`.forward`). Written atomically; read with checks, so a file for
another model or horizon is refused with one line (:class:`ShapeformError`).
"""

from __future__ import annotations

import json
from pathlib import Path

from shapeform.atomic import write_text_atomic
from shapeform.decpomdp.model import DecPOMDP
from shapeform.decpomdp.planners.forward import JointPolicy
from shapeform.errors import ShapeformError

FORMAT = "shapeform-history-policy"


def write_history_policy(path: str | Path, policy: JointPolicy, horizon: int,
                         model: DecPOMDP) -> None:
    """Write ``policy`` (a planner's, for ``model`` and ``horizon``) to ``path``."""
    agents = [sorted([t, c, a] for (t, c), a in table.items()) for table in policy]
    doc = {"format": FORMAT, "version": 1, "horizon": horizon, "model": model.name,
           "n_states": model.n_states, "n_actions": list(model.n_actions), "n_observations": list(model.n_observations),
           "agents": agents}
    write_text_atomic(path, json.dumps(doc, separators=(",", ":")) + "\n")


def read_history_policy(path: str | Path, model: DecPOMDP,
                        horizon: int) -> JointPolicy:
    """The joint policy in ``path``, checked against ``model`` and ``horizon``."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ShapeformError(f"{path}: not a readable policy file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ShapeformError(f"{path}: not a {FORMAT} file")
    sizes = [model.n_states, list(model.n_actions), list(model.n_observations)]
    if [doc.get("n_states"), doc.get("n_actions"), doc.get("n_observations")] != sizes:
        raise ShapeformError(f"{path}: the policy is for a model of {doc.get('n_states')} "
                             f"states, actions {doc.get('n_actions')} and observations "
                             f"{doc.get('n_observations')}; {model.name} has {sizes[0]}, "
                             f"{sizes[1]} and {sizes[2]}")
    if not isinstance(doc.get("horizon"), int) or doc["horizon"] < horizon:
        raise ShapeformError(f"{path}: the policy has horizon {doc.get('horizon')}, "
                             f"shorter than {horizon}")
    agents = doc.get("agents")
    if not isinstance(agents, list) or len(agents) != model.n_agents:
        raise ShapeformError(f"{path}: the policy is not one table per agent of the model")
    policy: JointPolicy = []
    for i, rows in enumerate(agents):
        table = {}
        for row in rows if isinstance(rows, list) else [None]:
            if not (isinstance(row, list) and len(row) == 3
                    and all(isinstance(x, int) for x in row)):
                raise ShapeformError(f"{path}: agent {i}: an entry is not [t, code, action]")
            t, c, a = row
            if not (0 <= a < model.n_actions[i] and t >= 0
                    and 0 <= c < model.n_observations[i] ** t):
                raise ShapeformError(f"{path}: agent {i}: entry {row} is out of range")
            table[(t, c)] = a
        policy.append(table)
    return policy
