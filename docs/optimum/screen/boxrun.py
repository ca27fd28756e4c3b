# A scratch diagnostic of issue 25 (docs/optimum/screen/README.md), kept as it was run:
# PYTHONPATH=src:. python docs/optimum/screen/boxrun.py ARGS
# scratch: the benchmark with point() clipping to a box [-limit/2, limit/2] (centred rows)
import sys
import numpy as np
import shapeform.learn.conjpomdp as cj

def point(theta0, s, direction, limit):
    theta = theta0 + s * direction
    if limit > 0:
        theta = theta - theta.mean(axis=-1, keepdims=True)
        theta = np.clip(theta, -limit / 2, limit / 2)
    return theta
cj.point = point
from benchmarks.optimum import main
raise SystemExit(main(sys.argv[1:]))
