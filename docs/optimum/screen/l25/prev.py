# l25: the exact value of the iterate in a run's checkpoint (checkpoint.prev.npz: the iteration before the last)
import sys
import numpy as np
from shapeform.exact import build_chain, exact_steps
from shapeform.learn.run import task_of
from shapeform.learn import rundir
from shapeform.policy import load_policy
folder = sys.argv[1]
config = rundir.read_config(folder); task = task_of(config, rundir.read_sources(folder))
chain = build_chain(task); pol = load_policy(f"{folder}/policy.npz")
for name in ("checkpoint.prev.npz", "checkpoint.npz"):
    with np.load(f"{folder}/{name}", allow_pickle=False) as z:
        it = int(z["run_iteration"]); cpu = float(z["run_cpu"]); theta = z["learner_theta"].copy()
    p = pol.__class__(**{**pol.__dict__, "theta": theta})
    print(f"{folder} {name}: iteration {it}, {cpu:.2f} CPU s, exact {exact_steps(task, p, chain=chain):.6f}")
