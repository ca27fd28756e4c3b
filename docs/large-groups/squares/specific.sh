#!/bin/sh
# The k-specific policies docs/large-groups.md ("One table for every square") compares the
# one table with, where none was committed: 4 agents in 3x3, 9 in 4x5 and 10x10, 25 in 7x8.
# Each is an ordinary `shapeform train` run with fixed iteration budgets (no wall-clock
# budget), the 8 % ones and the 25-agent one started from a committed table. Run from the
# repository's root:   sh docs/large-groups/squares/specific.sh runs/squares-specific
set -e
OUT=${1:-runs/squares-specific}
COMMON="--seed 0 --eval-episodes 50 --eval-budget 200000 --eval-max-steps 1000000 --quiet"
shapeform train --shape square4 --world 3x3 --iterations 60 $COMMON --out "$OUT/square4-3x3"
shapeform train --shape benchmarks/shapes/square9.txt --world 4x5 --iterations 150 $COMMON \
    --out "$OUT/square9-4x5"
shapeform train --shape benchmarks/shapes/square9.txt --world 10x10 --iterations 150 $COMMON \
    --init-policy docs/large-groups/square16-14x14.npz --out "$OUT/square9-10x10"
shapeform train --shape benchmarks/shapes/square25.txt --world 7x8 --iterations 150 $COMMON \
    --init-policy docs/large-groups/square25-18x18.npz --out "$OUT/square25-7x8"
