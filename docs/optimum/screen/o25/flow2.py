# from the staged learner's r4 iterate: converge exactly at r4 (box 2, L-BFGS-B), then first-order floor flow at lim 8 (or continuous widening)
import sys, numpy as np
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
stages = [0.5, 1, 2, 3, 4]; ends = np.cumsum([15] * 5)
def rng_of(n):
    k = int(np.searchsorted(ends, n, side="right")); return stages[min(k, len(stages) - 1)]
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, "anneal_start": 0.5, "theta_range": 8, "restart_patience": 0, "polish_range": 0})
task = task_of(cfg); chain = build_chain(task); param = parametrisation(chain, True)
L = make_learner(task, cfg); L.theta_range = rng_of
for i in range(int(ends[-1])): L.iterate()
th = L.theta[:1, chain.codes, :].copy()
seen = np.zeros(th.shape[1], bool); seen[param.code_of] = True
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
