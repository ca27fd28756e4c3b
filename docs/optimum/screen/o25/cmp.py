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

seed = int(sys.argv[1])
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from r4point import r4_point
task, chain, param, th, seen = r4_point(seed)
def visits(probs):
    sol = solve(chain, probs, "auto"); d = np.zeros(probs.shape[1])
    for i in range(chain.n_agents): d += np.bincount(chain.obs_index[:, i], weights=sol.u, minlength=probs.shape[1])
    return sol.value, d
with threadpool_limits(1):
    x0 = param.free(th - th.max(axis=2, keepdims=True) + 2)
    xa, va, _ = descend(chain, param, np.clip(x0, -4, 4), 4, 1000, 1e-10, "auto")
    # flow
    t = th.copy()
    for k in range(600):
        probs = softmax(t); sol = solve(chain, probs, "auto"); g = table_gradient(chain, probs, sol); g[:, ~seen] = 0
        t = t - 0.05 * g / np.abs(g).max(); t = np.maximum(t, t.max(axis=-1, keepdims=True) - 8)
    xb = param.free(t - t.max(axis=2, keepdims=True) + 4)
    xb, vb, _ = descend(chain, param, np.clip(xb, -4, 4), 4, 1000, 1e-10, "auto")
    pa = softmax(param.theta(xa)); pb = softmax(param.theta(xb))
    ea, da = visits(pa); eb, db = visits(pb)
print(f"A {ea:.5f} B {eb:.5f}")
ACT = "stay,N,S,W,E".split(",") if True else None
diff = np.abs(pa[0] - pb[0]).sum(axis=1)
order = np.argsort(-diff * (da + db))
from shapeform.task import N_OBS
for k in order[:15]:
    code = chain.codes[k]
    print(f"code {code:5d} dA {da[k]:.4f} dB {db[k]:.4f} |dp| {diff[k]:.2f} A {np.round(pa[0,k],2)} B {np.round(pb[0,k],2)}")
np.savez("/tmp/o25/AB.npz", xa=xa, xb=xb, th=th)
