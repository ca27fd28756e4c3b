# A scratch diagnostic of issue 25 (docs/optimum/README.md), kept as it was run:
# PYTHONPATH=src python docs/optimum/cont.py ARGS
import time

import numpy as np
from threadpoolctl import threadpool_limits

from shapeform.exact import build_chain
from shapeform.exact.optimize import descend, parametrisation
from shapeform.task import make_task
from shapeform.world import load_shape, load_world

task = make_task(load_world("5x5"), load_shape("line2"))
chain = build_chain(task)
param = parametrisation(chain, True)
print("free params", param.size)
with threadpool_limits(1):
    x = np.zeros(param.size)
    for b in [0.25, 0.5, 1, 1.5, 2, 2.5, 3, 4, 6, 8]:
        x = np.clip(x, -b, b)
        t=time.time(); x, v, it = descend(chain, param, x, b, 1000, 1e-10, "auto")
        print(f"bound {b}: {v:.5f} ({it} it, {time.time()-t:.1f}s)", flush=True)
    # direct from uniform at bound 4 and 8
    for b in [4, 8]:
        x, v, it = descend(chain, param, np.zeros(param.size), b, 1000, 1e-10, "auto")
        print(f"from uniform direct bound {b}: {v:.5f} ({it} it)", flush=True)
