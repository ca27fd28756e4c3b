# shared by cmp.py, flow.py and flow2.py: the staged learner's point at the end of range 4
# (the floor held 15 iterations at each of ranges 0.5, 1, 2, 3, 4; the base learner)
import numpy as np

from shapeform.exact import build_chain
from shapeform.exact.optimize import parametrisation
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of


def r4_point(seed):
    """(task, chain, param, compact tables at the end of range 4, the free rows' mask)."""
    stages = [0.5, 1, 2, 3, 4]
    ends = np.cumsum([15] * 5)

    def rng_of(n):
        return stages[min(int(np.searchsorted(ends, n, side="right")), len(stages) - 1)]

    cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed,
                                 "anneal_start": 0.5, "theta_range": 8,
                                 "restart_patience": 0, "polish_range": 0})
    task = task_of(cfg)
    chain = build_chain(task)
    param = parametrisation(chain, True)
    learner = make_learner(task, cfg)
    learner.theta_range = rng_of
    for _ in range(int(ends[-1])):
        learner.iterate()
    th = learner.theta[:1, chain.codes, :].copy()
    seen = np.zeros(th.shape[1], bool)
    seen[param.code_of] = True
    return task, chain, param, th, seen
