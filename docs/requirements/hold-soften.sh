#!/bin/sh
# How docs/requirements/square16-hold.npz was made from the per-step group as trained
# (square16-hold-unsoftened.npz), and how its mix was chosen: each mix softened with
# `shapeform soften`, then evaluated on 20,000 random starts of seed 4 (not the seed of
# hold-compare.sh's comparison), steps to a formation held 100 steps, cap 100,000.
# Run from the repository's root: sh docs/requirements/hold-soften.sh; its output is
# docs/requirements/hold-soften.txt (hold.md, "square16: deadlocks and the soften command").
set -e
trained=docs/requirements/square16-hold-unsoftened.npz
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
run() {
    echo "\$ shapeform $*"
    python -m shapeform "$@" 2>/dev/null
    echo
}
for mixes in "0.03 0" "0.05 0" "0.07 0" "0.1 0" \
             "0.03 0.00001" "0.05 0.00001" "0.06 0.00001" "0.07 0.00001" "0.08 0.00001" \
             "0.1 0.00001" "0.15 0.00001" "0.07 0.0001"; do
    set -- $mixes
    run soften --policy $trained --mix "$1" --goal-mix "$2" --out "$tmp/p.npz"
    run eval --policy "$tmp/p.npz" --episodes 20000 --seed 4 --max-steps 100000 --hold 100
done
run soften --policy $trained --mix 0.07 --goal-mix 0.00001 --out docs/requirements/square16-hold.npz
