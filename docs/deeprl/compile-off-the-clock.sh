#!/bin/bash
# The first iteration's time and the iterations in a 30 CPU s budget, on a cold numba
# cache and a warm one (docs/deeprl/compile-off-the-clock.txt).
# usage: docs/deeprl/compile-off-the-clock.sh TREE OUT
#   TREE: a checkout whose src/ is imported (its numba cache, src/shapeform/**/__pycache__/
#   *.nbi|*.nbc, is deleted first); OUT: a prefix for the two run folders (OUT-cold, OUT-warm).
set -e
tree=$(cd "$1" && pwd); out=$2
py=/work/main/.venv/bin/python
PYTHONPATH=$tree/src:$PWD $py -c "from benchmarks.machine import describe; print(describe())"
echo "tree: $tree ($(git -C "$tree" rev-parse --short HEAD 2>/dev/null || echo 'git archive of main'))"
for mode in cold warm; do
  if [ $mode = cold ]; then
    find "$tree/src/shapeform" -path '*__pycache__*' \( -name '*.nbi' -o -name '*.nbc' \) -delete
  fi
  echo "== $mode: $(find "$tree/src/shapeform" -name '*.nb[ic]' | wc -l) numba cache files under $tree/src/shapeform"
  rm -rf "$out-$mode"
  cmd=(shapeform train --shape line2 --world 5x5 --seed 0 --time-limit 30 --time-clock cpu
       --quiet --out "$out-$mode")
  echo "\$ PYTHONPATH=$tree/src nice -n 5 ${cmd[*]}"
  PYTHONPATH=$tree/src nice -n 5 /usr/bin/time -f 'the process: %e s wall, %U s user CPU' \
    /work/main/.venv/bin/"${cmd[@]}" > /dev/null
  PYTHONPATH=$tree/src $py - "$out-$mode" <<'PY'
import json, sys
from shapeform.learn import rundir
out = sys.argv[1]
rows = rundir.read_history(out)
summary = json.load(open(f"{out}/summary.json"))
for r in rows[:2]:
    print(f"history row {r['iteration']:.0f}: cpu_seconds {r['cpu_seconds']:.3f}, "
          f"wall_seconds {r['wall_seconds']:.3f}")
print(f"iterations in the budget: {summary['iterations']} (cpu_seconds "
      f"{summary['cpu_seconds']:.2f}); warmup_seconds: "
      f"{summary.get('warmup_seconds', 'not recorded')}, warmup_cpu_seconds: "
      f"{summary.get('warmup_cpu_seconds', 'not recorded')}")
for t in (1, 10, 30):
    seen = [r["best_steps_mean"] for r in rows if r["cpu_seconds"] <= t]
    print(f"best-so-far at {t} CPU s: {min(seen):.3f}" if seen else
          f"best-so-far at {t} CPU s: -")
PY
done
