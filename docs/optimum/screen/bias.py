# A scratch diagnostic of issue 25 (docs/optimum/screen/README.md), kept as it was run:
# PYTHONPATH=src:. python docs/optimum/screen/bias.py ARGS
# scratch: GPOMDP estimate vs the exact gradient along a learner's path
import json, sys
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain
from shapeform.exact.gradient import exact_gradient
from shapeform.learn.config import TrainConfig
from shapeform.learn.gpomdp import GpomdpEstimator
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
seed = int(sys.argv[1]); stops = [int(x) for x in sys.argv[2].split(",")]
extra = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
T = int(float(sys.argv[4])) if len(sys.argv) > 4 else 2_000_000
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
task = task_of(cfg); chain = build_chain(task)
L = make_learner(task, cfg)
def cos(a, b): return float((a*b).sum() / np.sqrt((a*a).sum() * (b*b).sum()))
while L.iteration < max(stops):
    L.iterate()
    if L.iteration in stops:
        th = L.theta
        with threadpool_limits(1):
            E, g = exact_gradient(task, th, chain=chain)
        ex = -g
        out = [f"it {L.iteration} range {L.theta_range(L.restarts.into_ascent(L.iteration)):.2f} exact {E:.4f}"]
        ests = {}
        for beta in (0.9, 0.98):
            for rep in range(2):
                est = GpomdpEstimator(task, beta, 1000 + rep, shared=True, chains=8, chain_min=50_000)
                ests[(beta, rep)] = est.estimate(th, T, (L.iteration, 99, rep)).grad
            out.append(f"b{beta}: cos(ex) {cos(ests[(beta,0)], ex):.3f} {cos(ests[(beta,1)], ex):.3f} cos(rep) {cos(ests[(beta,0)], ests[(beta,1)]):.3f} cos(mean,ex) {cos(ests[(beta,0)]+ests[(beta,1)], ex):.3f}")
        print("; ".join(out), flush=True)
