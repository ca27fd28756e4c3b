# p per try: one ascent per seed from tables ones + N(0, sigma) (numpy rng(seed+1000)); min exact over the last W iterations
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
extra = json.loads(sys.argv[1]); sigma = float(sys.argv[2]); iters = int(sys.argv[3]); W = int(sys.argv[4])
seeds = [int(x) for x in sys.argv[5:]]; OPT = 3.16334; good = 0; goodl = 0
cfg0 = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": 0, **extra}); task = task_of(cfg0); chain = build_chain(task)
for seed in seeds:
    cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
    L = make_learner(task, cfg)
    if sigma:
        t = L.ascent.theta + np.random.default_rng(seed + 1000).normal(0, sigma, L.ascent.theta.shape)
        L.ascent.theta = t; L._initial = t.copy(); L._initial_width = float(np.max(t.max(-1) - t.min(-1)))
    t0 = time.perf_counter(); vals = []
    for i in range(1, iters + 1):
        row = L.iterate()
        if i > iters - W:
            with threadpool_limits(1): vals.append(exact_steps(task, L.policy(), chain=chain))
    b = min(vals); good += b <= 1.01 * OPT; goodl += vals[-1] <= 1.01 * OPT
    print(f"seed {seed}: {row['simulated_steps']/1e6:.0f}M width0 {L._initial_width:.2f}; min last {W} {100*(b/OPT-1):+.2f}%, last {100*(vals[-1]/OPT-1):+.2f}% ({time.perf_counter()-t0:.0f}s)", flush=True)
print(f"sigma {sigma}: {good} of {len(seeds)} min-last-{W} within 1%, {goodl} last within 1%")
