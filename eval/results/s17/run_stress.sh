#!/bin/bash
# Session 17 stress screens: eval.track with --stim-noise --training-ground on session 15's screening seeds
# 34000+ x commands 35000+ (210 runs each), for the parameter files given as NAME=FILE.
cd "$(dirname "$0")/../../.." || exit 1
for nf in "$@"; do
  n=${nf%%=*}; f=${nf#*=}
  python -m eval.track --params "$f" --seeds 10 --commands 20 --duration 70 --workers 2 --seed-base 34000 \
    --command-seed-base 35000 --stim-noise --training-ground --out eval/results/s17/stress_$n
done
