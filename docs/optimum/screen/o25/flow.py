# exact floor-projected gradient flow from the staged learner's iterate at the end of stage r4
import json, os, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.exact.gradient import value_and_gradient
from shapeform.exact.optimize import descend, parametrisation
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
mode = sys.argv[5]; seed = int(sys.argv[1]); limits = [float(x) for x in sys.argv[2].split(",")]; lr = float(sys.argv[3]); nsteps = int(sys.argv[4])
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from r4point import r4_point
task, chain, param, th, seen = r4_point(seed)
with threadpool_limits(1):
    for lim in limits:
        for k in range(nsteps):
            from shapeform.policy import softmax
            from shapeform.exact.value import solve
            from shapeform.exact.gradient import table_gradient
            probs = softmax(th); sol = solve(chain, probs, "auto"); v = sol.value
            g = table_gradient(chain, probs, sol)
            g[:, ~seen, :] = 0
            if mode == "visit":
                d = np.zeros(th.shape[1])
                for i in range(chain.n_agents): d += np.bincount(chain.obs_index[:, i], weights=sol.u, minlength=th.shape[1])
                g = g / np.maximum(d, 1e-12)[None, :, None]
            elif mode == "nat":
                g = g / probs
            elif mode == "natv":
                d = np.zeros(th.shape[1])
                for i in range(chain.n_agents): d += np.bincount(chain.obs_index[:, i], weights=sol.u, minlength=th.shape[1])
                g = g / probs / np.maximum(d, 1e-12)[None, :, None]
            elif mode == "row":
                g = g / np.maximum(np.abs(g).max(axis=-1, keepdims=True), 1e-300)
            pinned = (th <= th.max(axis=-1, keepdims=True) - lim + 1e-9) & (g > 0)
            g = np.where(pinned, 0.0, g)
            d = -g / np.max(np.abs(g))
            th = th + lr * d
            th = np.maximum(th, th.max(axis=-1, keepdims=True) - lim)
            if k % (nsteps // 5) == 0: print(f"lim {lim} step {k}: {v:.5f}", flush=True)
        x = param.free(th - th.max(axis=2, keepdims=True) + lim / 2)
        _, vb, _ = descend(chain, param, np.clip(x, -lim/2, lim/2), lim/2, 1000, 1e-9, "auto")
        print(f"seed {seed} lim {lim}: flow {v:.5f}, basin {vb:.5f}", flush=True)
