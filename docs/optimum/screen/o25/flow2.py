# from the staged learner's r4 iterate: converge exactly at r4 (box 2, L-BFGS-B), then first-order floor flow at lim 8 (or continuous widening)
import os, sys, numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain
from shapeform.exact.optimize import descend, parametrisation
from shapeform.exact.value import solve
from shapeform.exact.gradient import table_gradient
from shapeform.policy import softmax
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
seed = int(sys.argv[1]); conv = float(sys.argv[2]); widen = float(sys.argv[3]); nsteps = int(sys.argv[4])
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from r4point import r4_point
task, chain, param, th, seen = r4_point(seed)
with threadpool_limits(1):
    x = param.free(th - th.max(axis=2, keepdims=True) + 2)
    x, v, _ = descend(chain, param, np.clip(x, -conv/2, conv/2), conv/2, 1000, 1e-10, "auto")
    print(f"converged at range {conv}: {v:.5f}", flush=True)
    t = param.theta(x); lim = conv
    for k in range(nsteps):
        lim = min(8.0, lim + widen) if widen > 0 else 8.0
        probs = softmax(t); sol = solve(chain, probs, "auto"); g = table_gradient(chain, probs, sol); g[:, ~seen] = 0
        t = t - 0.05 * g / np.abs(g).max(); t = np.maximum(t, t.max(axis=-1, keepdims=True) - lim)
        if k % (nsteps // 6) == 0: print(f" step {k} lim {lim:.2f}: {sol.value:.5f}", flush=True)
    xb = param.free(t - t.max(axis=2, keepdims=True) + 4)
    xb, vb, _ = descend(chain, param, np.clip(xb, -4, 4), 4, 1000, 1e-10, "auto")
print(f"seed {seed} conv r{conv} widen {widen}: flow {sol.value:.5f} basin {vb:.5f}")
