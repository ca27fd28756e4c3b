# A scratch diagnostic of issue 25 (docs/optimum/README.md), kept as it was run:
# PYTHONPATH=src python docs/optimum/cont4.py 0.1
import numpy as np, time, sys
from threadpoolctl import threadpool_limits
from shapeform.task import make_task
from shapeform.world import load_world, load_shape
from shapeform.exact import build_chain
from shapeform.exact.optimize import parametrisation, descend
task = make_task(load_world("5x5"), load_shape("line2"))
chain = build_chain(task); param = parametrisation(chain, True)
rng = np.random.default_rng(0)
scale = float(sys.argv[1])
for r in range(8):
  with threadpool_limits(1):
    x = rng.normal(0, scale, param.size)
    for b in (0.5,1,2,4):
        x = np.clip(x, -b, b)
        x, v, it = descend(chain, param, x, b, 1000, 1e-9, "auto")
    print(f"scale {scale} restart {r}: {v:.4f}", flush=True)
