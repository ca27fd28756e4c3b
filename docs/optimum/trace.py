# A scratch diagnostic of issue 25 (docs/optimum/README.md), kept as it was run:
# PYTHONPATH=src python docs/optimum/trace.py ARGS
import json
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

from shapeform.evaluate import steps_to_goal
from shapeform.exact import build_chain, exact_steps
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import eval_seed, task_of

seed = int(sys.argv[1]); iters = int(sys.argv[2])
extra = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
task = task_of(cfg)
chain = build_chain(task)
L = make_learner(task, cfg)
t0 = time.perf_counter()
rows = []
for i in range(iters):
    row = L.iterate()
    pol = L.policy()
    with threadpool_limits(1):
        ex = exact_steps(task, pol, chain=chain)
    ev = steps_to_goal(task, pol, 200, eval_seed(seed)).mean
    rows.append((i+1, row["train_steps_per_goal"], ev, ex, row["polishing"], row["restarts"], row["estimate_steps"], time.perf_counter()-t0))
for e in L.events:

    if "s_max" not in e and "bracket" not in e: print("#", e)
a = np.array(rows)
bt = int(np.nanargmin(a[:,1])); be = int(np.argmin(a[:,2])); bx = int(np.argmin(a[:,3]))
print(f"seed {seed}: select_by=train -> it {int(a[bt,0])} exact {a[bt,3]:.4f}; select_by=eval -> it {int(a[be,0])} exact {a[be,3]:.4f}; best exact iterate it {int(a[bx,0])} {a[bx,3]:.4f}; last {a[-1,3]:.4f}; {a[-1,7]:.1f}s")
np.save(f"trace-{seed}.npy", a)
