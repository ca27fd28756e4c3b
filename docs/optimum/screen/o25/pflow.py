# exact projected-gradient flow in box coordinates (x = theta - rowmax + lim/2, bounds +-lim/2; components at a bound pushing out masked)
import sys, numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain
from shapeform.exact.optimize import descend, parametrisation
from shapeform.exact.value import solve
from shapeform.exact.gradient import table_gradient
from shapeform.policy import softmax
from shapeform.learn.config import TrainConfig
from shapeform.learn.run import task_of
lims = [float(x) for x in sys.argv[1].split(",")]; lr = float(sys.argv[2]); n = int(sys.argv[3]); mode = sys.argv[4]
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5"})
task = task_of(cfg); chain = build_chain(task); param = parametrisation(chain, True)
th = np.load("/tmp/o25/AB.npz")["th"]
seen = np.zeros(th.shape[1], bool); seen[param.code_of] = True
with threadpool_limits(1):
    t = th.copy()
    for lim in lims:
        b = lim / 2
        for k in range(n):
            if k and np.abs(g).max() < 1e-12: break
            p = softmax(t); sol = solve(chain, p, "auto"); g = table_gradient(chain, p, sol); g[:, ~seen] = 0
            x = t - t.max(-1, keepdims=True) + b
            if mode == "box":
                out = ((x >= b - 1e-9) & (g < 0)) | ((x <= -b + 1e-9) & (g > 0))
                g = np.where(out, 0.0, g); x = np.clip(x - lr * g / np.abs(g).max(), -b, b)
            elif mode == "floormask":
                out = ((x >= b - 1e-9) & (g < 0)) | ((x <= -b + 1e-9) & (g > 0))
                g = np.where(out, 0.0, g); x = x - lr * g / np.abs(g).max(); x = np.maximum(x, x.max(-1, keepdims=True) - lim)
            else:   # floor: lower side only
                out = (x <= -b + 1e-9) & (g > 0)
                g = np.where(out, 0.0, g); x = x - lr * g / np.abs(g).max(); x = np.maximum(x, x.max(-1, keepdims=True) - lim)
            t = x
            if k % (n // 5) == 0: print(f" lim {lim} {k}: {sol.value:.5f}", flush=True)
        print(f"lim {lim} {mode}: {sol.value:.5f}", flush=True)
