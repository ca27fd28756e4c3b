# exact: floor-projected steepest descent with a VALUE line search on a grid of s (largest change), from the r4 point in AB.npz
import sys, numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain
from shapeform.exact.optimize import descend, parametrisation
from shapeform.exact.value import solve
from shapeform.exact.gradient import table_gradient
from shapeform.policy import softmax
from shapeform.learn.config import TrainConfig
from shapeform.learn.run import task_of
lims = [float(x) for x in sys.argv[1].split(",")]; its = int(sys.argv[2]); cg = sys.argv[3] == "cg"
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5"})
task = task_of(cfg); chain = build_chain(task); param = parametrisation(chain, True)
th = np.load("/tmp/o25/AB.npz")["th"]
seen = np.zeros(th.shape[1], bool); seen[param.code_of] = True
grid = np.geomspace(0.01, 8, 40)
def E(t): return solve(chain, softmax(t), "auto").value
def G(t):
    p = softmax(t); s = solve(chain, p, "auto"); g = table_gradient(chain, p, s); g[:, ~seen] = 0; return s.value, -g
with threadpool_limits(1):
    t = th.copy()
    for lim in lims:
        h = None; gold = None
        for k in range(its):
            v, g = G(t)
            if cg and h is not None:
                gamma = max(0.0, float(np.sum(g * (g - gold)) / np.sum(gold * gold))); h = g + gamma * h
                if np.sum(h * g) <= 0: h = g
            else: h = g
            gold = g
            d = h / np.abs(h).max()
            cands = [np.maximum(t + s * d, (t + s * d).max(-1, keepdims=True) - lim) for s in grid]
            vals = [E(c) for c in cands]; j = int(np.argmin(vals))
            if vals[j] >= v: break
            t = cands[j]
            if k % 5 == 0: print(f" lim {lim} it {k}: {vals[j]:.5f} at s {grid[j]:.3f}", flush=True)
        x = param.free(t - t.max(axis=2, keepdims=True) + lim / 2)
        _, vb, _ = descend(chain, param, np.clip(x, -lim/2, lim/2), lim/2, 1000, 1e-10, "auto")
        print(f"lim {lim}: {E(t):.5f} after {k+1} its; basin {vb:.5f}", flush=True)
