#!/bin/bash
# Session 16 screens of a lead on the command's slope (eval.track --lead T --lead-window T, shaped_reference) on
# screen_k15/params.json, same seeds as run.sh. Usage: run_lead.sh T [T ...]
cd "$(dirname "$0")/../../.." || exit 1
for T in "$@"; do
  python -m eval.track --params eval/results/s16/screen_k15/params.json --seeds 10 --commands 20 --duration 70 \
    --workers 2 --seed-base 34000 --command-seed-base 35000 --lead "$T" --lead-window "$T" \
    --out eval/results/s16/screen_k15_lead$T
done
