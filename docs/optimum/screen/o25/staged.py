# staged floor: hold each range of STAGES for HOLD iterations (monkeypatched theta_range); exact path as reference
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend, parametrisation
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
extra = json.loads(sys.argv[1]); stages = [float(x) for x in sys.argv[2].split(",")]
hold = [int(x) for x in sys.argv[3].split(",")]
if len(hold) == 1: hold = hold * len(stages)
seeds = [int(x) for x in sys.argv[4:]]
OPT = 3.16334
ends = np.cumsum(hold)
def rng_of(n):
    k = int(np.searchsorted(ends, n, side="right")); return stages[min(k, len(stages) - 1)]
cfg0 = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": 0, **extra})
task = task_of(cfg0); chain = build_chain(task); param = parametrisation(chain, True)
if "ref" in extra.get("_", ""):
    pass
with threadpool_limits(1):
    x = np.zeros(param.size); ref = []
    for r in stages:
        x, v, _ = descend(chain, param, np.clip(x, -r/2, r/2), r/2, 1000, 1e-9, "auto"); ref.append(v)
print("exact stage optima:", " ".join(f"r{r:g}:{v:.4f}" for r, v in zip(stages, ref)), flush=True)
good = 0
for seed in seeds:
    cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
    L = make_learner(task, cfg); L.theta_range = rng_of; t0 = time.perf_counter(); out = []
    best = np.inf
    for i in range(1, int(ends[-1]) + 1):
        row = L.iterate()
        if i in ends or i > ends[-2]:
            r = rng_of(i - 1)
            with threadpool_limits(1):
                ex = exact_steps(task, L.policy(), chain=chain)
            if i > ends[-2]: best = min(best, ex)
            if i in ends:
                th = L.theta[:1, chain.codes, :]; th = th - th.max(axis=2, keepdims=True)
                with threadpool_limits(1):
                    xx = param.free(th + r / 2)
                    xx, v, _ = descend(chain, param, np.clip(xx, -r/2, r/2), r/2, 1000, 1e-9, "auto")
                    xx, v4, _ = descend(chain, param, np.clip(xx, -4, 4), 4, 1000, 1e-9, "auto") if r < 8 else (xx, v, 0)
                out.append(f"r{r:g} {ex:.4f}/{v:.4f}->{v4:.4f}")
    good += best <= OPT * 1.01
    print(f"seed {seed} ({row['simulated_steps']/1e6:.0f}M, {time.perf_counter()-t0:.0f}s): " + " ".join(out) + f"; best last-stage {100*(best/OPT-1):+.2f}%", flush=True)
print(f"{good} of {len(seeds)} best last-stage iterate within 1%")
