# A scratch diagnostic of issue 25 (docs/optimum/README.md), kept as it was run:
# PYTHONPATH=src python docs/optimum/basin.py ARGS
import json
import sys

import numpy as np
from threadpoolctl import threadpool_limits

from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend_from
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of

iters = int(sys.argv[1]); extra = json.loads(sys.argv[2]); seeds = [int(x) for x in sys.argv[3:]]
for seed in seeds:
    cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
    task = task_of(cfg); chain = build_chain(task)
    L = make_learner(task, cfg)
    best = (np.inf, None)
    for i in range(iters):
        row = L.iterate()
        if row["train_steps_per_goal"] < best[0]:
            best = (row["train_steps_per_goal"], L.policy())
    with threadpool_limits(1):
        ex = exact_steps(task, best[1], chain=chain)
        basin = descend_from(chain, best[1], bound=4.0)[1]
    print(f"seed {seed}: exact {ex:.4f} basin(bound 4) {basin:.4f}", flush=True)
