# l25: a finals run's pool (checkpoint.npz finals_pool): each finalist's exact value and basin at bound 8; the held iterate's basin (analysis only)
import sys
import numpy as np
from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend_from
from shapeform.learn.run import task_of
from shapeform.learn import rundir
from shapeform.policy import load_policy
folder = sys.argv[1]
config = rundir.read_config(folder); task = task_of(config, rundir.read_sources(folder))
chain = build_chain(task); pol = load_policy(f"{folder}/policy.npz")
with np.load(f"{folder}/checkpoint.npz", allow_pickle=False) as z:
    pool = z["learner_finals_pool"].copy(); scores = z["learner_finals_scores"].copy(); stalls = z["learner_finals_stalls"].copy()
for k, th in enumerate(pool):
    p = pol.__class__(**{**pol.__dict__, "theta": th})
    print(f"finalist {k+1}: stall {stalls[k]:.4f} score {scores[k]:.5f} exact {exact_steps(task, p, chain=chain):.5f} basin8 {descend_from(chain, p, bound=8.0)[1]:.5f}")
print(f"returned: exact {exact_steps(task, pol, chain=chain):.6f} basin8 {descend_from(chain, pol, bound=8.0)[1]:.6f}")
