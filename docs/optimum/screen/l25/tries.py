# l25 scratch: each try of a learner setting (restarts), the exact value of its lowest-train iterate and its basin at bound 8 (analysis only)
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend_from
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
seed = int(sys.argv[1]); iters = int(sys.argv[2]); extra = json.loads(sys.argv[3])
from shapeform.learn.config import preset_changes
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **preset_changes("projected"), "chains": 1, "chain_min": 1, **extra})
task = task_of(cfg); chain = build_chain(task); L = make_learner(task, cfg)
t0 = time.process_time(); restarts = 0; best = (9e9, None, 0); last = None
def report(tag):
    spg, pol, it = best
    with threadpool_limits(1):
        ex = exact_steps(task, pol, chain=chain); b = descend_from(chain, pol, bound=8.0)[1]
    print(f"{tag} try {restarts} best-train it {it} train {spg:.4f} exact {ex:.5f} basin8 {b:.5f} cpu {time.process_time()-t0:.0f}s", flush=True)
for i in range(1, iters + 1):
    row = L.iterate()
    if row["restarts"] != restarts:
        report("stalled"); restarts = int(row["restarts"]); best = (9e9, None, 0)
    if row["train_steps_per_goal"] < best[0]:
        best = (row["train_steps_per_goal"], L.policy(), i)
report("end")
