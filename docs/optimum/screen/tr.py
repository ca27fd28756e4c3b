# A scratch diagnostic of issue 25 (docs/optimum/screen/README.md), kept as it was run:
# PYTHONPATH=src:. python docs/optimum/screen/tr.py ARGS
# scratch tracer: per-ascent summary of a learner run under a step budget
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from shapeform.exact import build_chain, exact_steps
from shapeform.learn.config import TrainConfig
from shapeform.learn.learner import make_learner
from shapeform.learn.run import task_of

seed = int(sys.argv[1]); budget = int(float(sys.argv[2]))
extra = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
cfg = TrainConfig.from_flat({"shape": "line2", "world": "5x5", "seed": seed, **extra})
task = task_of(cfg); chain = build_chain(task)
L = make_learner(task, cfg)
t0 = time.perf_counter(); rows = []
while L.simulated_steps < budget:
    row = L.iterate()
    with threadpool_limits(1):
        ex = exact_steps(task, L.policy(), chain=chain)
    rows.append((L.iteration, row["train_steps_per_goal"], ex, row["restarts"], row["polishing"], L.simulated_steps))
a = np.array(rows)
key = a[:, 3] * 2 + a[:, 4]
for k in np.unique(key):
    r = a[key == k]
    i = int(np.argmin(r[:, 1])); j = int(np.argmin(r[:, 2]))
    print(f"seed {seed} ascent r{int(k//2)}{'p' if k%2 else ' '}: it {int(r[0,0])}-{int(r[-1,0])} "
          f"({r[-1,5]/1e6:.0f}M) best train {r[i,1]:.4f} (exact {r[i,2]:.4f}, it {int(r[i,0])}); best exact {r[j,2]:.4f}; last exact {r[-1,2]:.4f}")
for e in L.events:
    if "cap" not in e and "no goal" not in e: print("#", e)
bt = int(np.nanargmin(a[:, 1]))
print(f"seed {seed}: train-best it {int(a[bt,0])} exact {a[bt,2]:.4f} ({100*(a[bt,2]/3.16334-1):+.2f} %); best exact {a[:,2].min():.4f}; {time.perf_counter()-t0:.0f}s")
