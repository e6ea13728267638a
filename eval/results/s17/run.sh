#!/bin/bash
# Session 17 screens: tracking_s16.json with the options of screen_NAME/params.json (make_params.py), on session 15's
# screening seeds 34000+ x commands 35000+ (210 runs of 70 s each), paired with eval/results/s16/screen_k10_lead04_gap0
# (= tracking_s16.json) and eval/results/s15/screen_leadinf_clip20 (= tracking_s15.json).
cd "$(dirname "$0")/../../.." || exit 1
for n in "$@"; do
  python eval/results/s17/make_params.py "$n"
  python -m eval.track --params eval/results/s17/screen_$n/params.json --seeds 10 --commands 20 --duration 70 \
    --workers 2 --seed-base 34000 --command-seed-base 35000 --out eval/results/s17/screen_$n
done
