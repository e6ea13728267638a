#!/bin/bash
# Session 17 stress screens: eval.track with --stim-noise --training-ground on session 15's screening seeds
# 34000+ x commands 35000+ (210 runs each), for the parameter files given as NAME=FILE.
# As run: run_stress.sh s15=assets/params/tracking_s15.json s16=assets/params/tracking_s16.json, stopped after 56 runs
# of tracking_s15.json: 51 of them fell (2 seeds within 1 s, most others once the bumps grew), too many to rank sets.
cd "$(dirname "$0")/../../.." || exit 1
for nf in "$@"; do
  n=${nf%%=*}; f=${nf#*=}
  python -m eval.track --params "$f" --seeds 10 --commands 20 --duration 70 --workers 2 --seed-base 34000 \
    --command-seed-base 35000 --stim-noise --training-ground --out eval/results/s17/stress_$n
done
