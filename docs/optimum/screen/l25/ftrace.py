# l25 scratch: the learner with finals; exact value of every finals iterate (analysis only)
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.exact.optimize import descend_from
from shapeform.learn.config import TrainConfig, preset_changes
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of
seed = int(sys.argv[1]); cpu_budget = float(sys.argv[2]); extra = json.loads(sys.argv[3])
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **preset_changes("projected"), "chains": 1, "chain_min": 1, **extra})
task = task_of(cfg); chain = build_chain(task); L = make_learner(task, cfg)
t0 = time.process_time(); cpu = 0.0; i = 0; stage = 0; done = False
while cpu < cpu_budget:
    a = time.process_time(); row = L.iterate(); cpu += time.process_time() - a; i += 1
    for e in L.events:
        if "finalist" in e or "finals" in e: print("#", e, flush=True)
    L.events.clear()
    if row.get("finals", 0) and not done:
        if stage == 0:
            with threadpool_limits(1):
                for k, th in enumerate(L.finals.pool):
                    from shapeform.policy import Policy
                    pol = L.policy(); pol = pol.__class__(**{**pol.__dict__, "theta": th.copy()})
                    print(f"pool {k}: stall {L.finals.stalls[k]:.4f} exact {exact_steps(task, pol, chain=chain):.5f} basin8 {descend_from(chain, pol, bound=8.0)[1]:.5f}", flush=True)
            stage = 1
        with threadpool_limits(1): ex = exact_steps(task, L.policy(), chain=chain)
        print(f"it {i} finals {row['finals']:.0f} train {row['train_steps_per_goal']:.5f} exact {ex:.6f} T {row['estimate_steps']:.3g} cpu {cpu:.0f}", flush=True)
print("end cpu", cpu, "iterations", i)
