# A scratch diagnostic of issue 25 (docs/optimum/screen/README.md), kept as it was run:
# PYTHONPATH=src:. python docs/optimum/screen/piece.py ARGS
# scratch: the benchmark with a piecewise anneal: rate R1 up to A, R2 from A to B, R3 after
import json, os, sys
from shapeform.learn.ascent import MaGradAscent
A, B, R1, R2, R3 = (float(v) for v in os.environ["PIECE"].split(","))

def _annealed(self, begin, done, top):
    c = self.config.gpomdp
    if not c.anneal_start or not c.theta_range:
        return top
    r = max(begin, self._initial_width)
    done = max(done, 0)
    for lo, hi, rate in ((0, A, R1), (A, B, R2), (B, 1e9, R3)):
        if r >= hi:
            continue
        r = max(r, lo)
        need = (hi - r) / rate
        if done <= need:
            return min(top, r + rate * done)
        done -= need; r = hi
    return top
MaGradAscent._annealed = _annealed
from benchmarks.optimum import main
raise SystemExit(main(sys.argv[1:]))
