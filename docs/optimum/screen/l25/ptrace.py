# l25 scratch: drive the learner from an initial policy, exact value of every iterate (analysis only)
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
init = sys.argv[1]; iters = int(sys.argv[2]); extra = json.loads(sys.argv[3]); every = int(sys.argv[4]) if len(sys.argv) > 4 else 1
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": 0, "chains": 1, "chain_min": 1, "init_policy": init, **extra})
task = task_of(cfg); chain = build_chain(task); L = make_learner(task, cfg)
t0 = time.process_time()
with threadpool_limits(1): print("start exact", exact_steps(task, L.policy(), chain=chain))
best = 9
for i in range(1, iters + 1):
    row = L.iterate()
    if i % every == 0 or i == iters:
        with threadpool_limits(1): ex = exact_steps(task, L.policy(), chain=chain)
        best = min(best, ex)
        th = L.theta; w = float(np.max(th.max(-1) - th.min(-1)))
        print(f"it {i} train {row['train_steps_per_goal']:.5f} exact {ex:.6f} best {best:.6f} T {row['estimate_steps']:.3g} step {row['step_length']:.3g} width {w:.2f} sim {row['simulated_steps']/1e6:.0f}M cpu {time.process_time()-t0:.0f}s", flush=True)
for e in L.events[-5:]: print("#", e)
