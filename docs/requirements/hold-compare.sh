#!/bin/sh
# The comparison of docs/requirements/hold.md: each group trained with the paper's
# reset-at-goal reward and with --reward per-step, evaluated on 1,000 random starts
# (seed 1): steps to goal, then steps to a formation held for 100 steps (cap 100,000).
# Run from the repository's root: sh docs/requirements/hold-compare.sh [SHAPE ...]
# (default all four); its output is docs/requirements/hold-compare.txt. square16 has a third
# group: its per-step group as trained (square16-hold-unsoftened.npz), before
# `shapeform soften` made square16-hold.npz of it.
set -e
run() {
    echo "\$ shapeform $*"
    python -m shapeform "$@" 2>/dev/null
    echo
}
for name in ${*:-square4 plus5 ring8 square16}; do
    case $name in
        square4) paper=docs/square4-policy.npz ;;
        plus5|ring8) paper=docs/reproduction/policies/$name-beta0.9-seed0.npz ;;
        square16) paper=docs/large-groups/square16-14x14.npz ;;
        *) echo "unknown group $name" >&2; exit 2 ;;
    esac
    held=docs/requirements/$name-hold.npz
    if [ "$name" = square16 ]; then held="docs/requirements/$name-hold-unsoftened.npz $held"; fi
    for policy in "$paper" $held; do
        run eval --policy "$policy" --episodes 1000 --seed 1 --max-steps 100000
        run eval --policy "$policy" --episodes 1000 --seed 1 --max-steps 100000 --hold 100
    done
done
