"""Whether two run folders' histories agree on every column but the time ones, row by row
over the iterations both reached, and their policies and summaries too when both ran the
same iterations (docs/deeprl/compile-off-the-clock.txt).

usage: python docs/deeprl/compile-off-the-clock-same.py BEFORE AFTER [BEFORE AFTER ...]
"""

import json
import sys
from pathlib import Path

import numpy as np

from shapeform.learn import rundir
from shapeform.policy import load_policy

TIME = {"wall_seconds", "cpu_seconds"}
args = sys.argv[1:]
for a, b in zip(args[::2], args[1::2]):
    ha, hb = ([{k: v for k, v in r.items() if k not in TIME} for r in rundir.read_history(x)]
              for x in (a, b))
    n = min(len(ha), len(hb))
    same = json.dumps(ha[:n]) == json.dumps(hb[:n])
    line = f"{a} / {b}: rows 1-{n} identical but for the time columns: {same}"
    if len(ha) == len(hb):
        sa, sb = (json.loads(Path(x, "summary.json").read_text()) for x in (a, b))
        fields = [k for k in sa if "seconds" not in k]
        line += (f"; policy tables identical: "
                 f"{np.array_equal(load_policy(f'{a}/policy.npz').theta, load_policy(f'{b}/policy.npz').theta)}"
                 f"; summary identical but for the time fields: "
                 f"{all(sa[k] == sb.get(k) for k in fields)} "
                 f"(steps_to_goal_mean {sa['steps_to_goal_mean']} / {sb['steps_to_goal_mean']})")
    print(line)
