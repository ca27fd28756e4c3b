# p per try: one ascent per seed; at checkpoints the exact value and the basin (exact descent from the iterate, box r/2 then 4)
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend, parametrisation
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
extra = json.loads(sys.argv[1]); checks = [int(x) for x in sys.argv[2].split(",")]
seeds = [int(x) for x in sys.argv[3:]]
OPT = 3.16334
tally = {c: [0, 0] for c in checks}
for seed in seeds:
    cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
    task = task_of(cfg); chain = build_chain(task); param = parametrisation(chain, True)
    L = make_learner(task, cfg); t0 = time.perf_counter(); out = []
    for i in range(1, max(checks) + 1):
        row = L.iterate()
        if i in checks:
            n = L.restarts.into_ascent(L.iteration); r = L.theta_range(n)
            th = L.theta[:1, chain.codes, :]; th = th - th.max(axis=2, keepdims=True)
            with threadpool_limits(1):
                ex = exact_steps(task, L.policy(), chain=chain)
                x = param.free(th + r / 2); v = np.nan
                for bb in [r / 2] + [b for b in (4,) if b > r / 2]:
                    x, v, _ = descend(chain, param, np.clip(x, -bb, bb), bb, 1000, 1e-9, "auto")
            tally[i][0] += ex <= OPT * 1.01; tally[i][1] += v < 3.1700
            out.append(f"it{i} {row['simulated_steps']/1e6:.0f}M r{r:.1f} ex {100*(ex/OPT-1):+.2f}% basin {v:.4f}")
    print(f"seed {seed}: " + "; ".join(out) + f" ({time.perf_counter()-t0:.0f}s)", flush=True)
print("within1%/optbasin at", {c: tuple(t) for c, t in tally.items()}, "of", len(seeds))
