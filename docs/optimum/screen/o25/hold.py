# staged learner: stages with holds; trace the exact value every E iterations and the direct box-4 L-BFGS-B basin
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend, parametrisation
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
extra = json.loads(sys.argv[1]); stages = [float(x) for x in sys.argv[2].split(",")]
hold = [int(x) for x in sys.argv[3].split(",")]; E = int(sys.argv[4]); seeds = [int(x) for x in sys.argv[5:]]
ends = np.cumsum(hold); OPT = 3.16334
def rng_of(n):
    k = int(np.searchsorted(ends, n, side="right")); return stages[min(k, len(stages) - 1)]
cfg0 = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": 0, **extra})
task = task_of(cfg0); chain = build_chain(task); param = parametrisation(chain, True)
for seed in seeds:
    cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
    L = make_learner(task, cfg); L.theta_range = rng_of; t0 = time.perf_counter(); out = []
    for i in range(1, int(ends[-1]) + 1):
        row = L.iterate()
        if i % E == 0 and i > ends[-5 if len(ends) >= 5 else 0] - 1:
            r = rng_of(i - 1)
            with threadpool_limits(1):
                ex = exact_steps(task, L.policy(), chain=chain)
                th = L.theta[:1, chain.codes, :]; x = param.free(th - th.max(axis=2, keepdims=True) + r / 2)
                _, vb, _ = descend(chain, param, np.clip(x, -4, 4), 4, 1000, 1e-9, "auto")
            out.append(f"{i}:r{r:g} {row['simulated_steps']/1e6:.0f}M {ex:.4f} j{vb:.4f}")
    print(f"seed {seed} ({time.perf_counter()-t0:.0f}s): " + " | ".join(out), flush=True)
