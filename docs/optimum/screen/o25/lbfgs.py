# exact: floor-projected L-BFGS direction (two-loop, m pairs) with a value line search on a grid; from the r4 point in AB.npz
import sys, numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain
from shapeform.exact.optimize import descend, parametrisation
from shapeform.exact.value import solve
from shapeform.exact.gradient import table_gradient
from shapeform.policy import softmax
from shapeform.learn.config import TrainConfig
from shapeform.learn.run import task_of
lims = [float(x) for x in sys.argv[1].split(",")]; its = int(sys.argv[2]); m = int(sys.argv[3]); search = sys.argv[4]
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5"})
task = task_of(cfg); chain = build_chain(task); param = parametrisation(chain, True)
th = np.load("/tmp/o25/AB.npz")["th"]
seen = np.zeros(th.shape[1], bool); seen[param.code_of] = True
grid = np.geomspace(0.01, 8, 40)
def G(t):
    p = softmax(t); s = solve(chain, p, "auto"); g = table_gradient(chain, p, s); g[:, ~seen] = 0; return s.value, -g
def proj(t, lim): return np.maximum(t, t.max(-1, keepdims=True) - lim)
with threadpool_limits(1):
    t = th.copy()
    for lim in lims:
        S, Y = [], []; v, g = G(t)
        for k in range(its):
            q = g.copy(); al = []
            for s_, y_ in reversed(list(zip(S, Y))):
                rho = 1.0 / np.sum(y_ * s_); a = rho * np.sum(s_ * q); al.append((rho, a)); q = q - a * y_
            if S: q = q * (np.sum(S[-1] * Y[-1]) / np.sum(Y[-1] * Y[-1]))
            for (s_, y_), (rho, a) in zip(zip(S, Y), reversed(al)):
                b = rho * np.sum(y_ * q); q = q + (a - b) * s_
            if np.sum(q * g) <= 0: q = g; S, Y = [], []
            d = q / np.abs(q).max()
            if search == "grid":
                cands = [proj(t + s * d, lim) for s in grid]; res = [G(c) for c in cands]
                j = int(np.argmin([r[0] for r in res]))
                if res[j][0] >= v: break
                tn, (vn, gn) = cands[j], res[j]
            else:  # gradient-sign bracket like GSEARCH: double while the slope along d stays positive
                s = 0.05
                while s < 8 and np.sum(G(proj(t + 2 * s * d, lim))[1] * d) > 0: s *= 2
                tn = proj(t + s * d, lim); vn, gn = G(tn)
            sk = tn - t; yk = g - gn   # ascent form: g is -grad E; y = grad E difference
            if np.sum(sk * yk) > 1e-12: S.append(sk); Y.append(yk); S, Y = S[-m:], Y[-m:]
            t, v, g = tn, vn, gn
            if k % 10 == 0: print(f" lim {lim} it {k}: {v:.5f}", flush=True)
        x = param.free(t - t.max(axis=2, keepdims=True) + lim / 2)
        _, vb, _ = descend(chain, param, np.clip(x, -lim/2, lim/2), lim/2, 1000, 1e-10, "auto")
        print(f"lim {lim}: {v:.5f} after {k+1} its; basin {vb:.5f}", flush=True)
