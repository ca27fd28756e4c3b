import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain
from shapeform.exact.optimize import descend, parametrisation
from shapeform.exact.value import solve
from shapeform.exact.gradient import table_gradient
from shapeform.policy import softmax
from shapeform.learn.config import TrainConfig
from shapeform.learn.run import task_of
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5"})
task = task_of(cfg); chain = build_chain(task); param = parametrisation(chain, True)
th = np.load("/tmp/o25/AB.npz")["th"]
seen = np.zeros(th.shape[1], bool); seen[param.code_of] = True
with threadpool_limits(1):
    x0 = np.clip(param.free(th - th.max(axis=2, keepdims=True) + 2), -2, 2)
    x1, v1, it = descend(chain, param, x0, 2, 1000, 1e-10, "auto")
    p0 = softmax(param.theta(x0)); p1 = softmax(param.theta(x1))
    s0 = solve(chain, p0, "auto"); s1 = solve(chain, p1, "auto")
    g0 = table_gradient(chain, p0, s0)
def vis(sol):
    d = np.zeros(th.shape[1])
    for i in range(chain.n_agents): d += np.bincount(chain.obs_index[:, i], weights=sol.u, minlength=th.shape[1])
    return d
d0, d1 = vis(s0), vis(s1)
print(f"{s0.value:.4f} -> {v1:.4f} in {it} L-BFGS-B its; free rows {seen.sum()}")
dp = np.abs(p1[0] - p0[0]).sum(axis=1)
for k in np.argsort(-dp * np.maximum(d0, d1))[:12]:
    print(f"code {chain.codes[k]:5d} d0 {d0[k]:.4f} d1 {d1[k]:.4f} |dp| {dp[k]:.2f} p0 {np.round(p0[0,k],3)} p1 {np.round(p1[0,k],3)} g0 {np.round(g0[0,k],4)} x0 {np.round(param.theta(x0)[0,k],2)}")
