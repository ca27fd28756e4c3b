# A scratch diagnostic of issue 25 (docs/optimum/README.md), kept as it was run:
# PYTHONPATH=src python docs/optimum/diverge.py ARGS
import json
import sys

import numpy as np
from threadpoolctl import threadpool_limits

from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend, parametrisation
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of

seed = int(sys.argv[1]); extra = json.loads(sys.argv[2]); checks = [int(x) for x in sys.argv[3:]]
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
task = task_of(cfg); chain = build_chain(task); param = parametrisation(chain, True)
L = make_learner(task, cfg)
for i in range(1, max(checks)+1):
    L.iterate()
    if i in checks:
        th = L.theta[:1, chain.codes, :]
        th = th - th.max(axis=2, keepdims=True)
        r = L.theta_range(i-1)
        x = param.free(th + r/2)
        with threadpool_limits(1):
            ex = exact_steps(task, L.policy(), chain=chain)
            out = []
            b = r/2
            for bb in [b] + [v for v in (1, 2, 4) if v > b]:
                x, v, _ = descend(chain, param, np.clip(x, -bb, bb), bb, 1000, 1e-9, "auto")
        print(f"seed {seed} it {i} range {r:.2f}: exact {ex:.4f} -> continuation {v:.4f}", flush=True)
