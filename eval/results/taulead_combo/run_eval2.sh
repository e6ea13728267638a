#!/bin/bash
# Session 12: tracking_lead05_fbup.json on the full tracking protocol (evaluation seeds 70000+, commands 80000+) and
# on the constant-command bars (evaluation seeds 50000+).
cd /work/main
python -m eval.track --params assets/params/tracking_lead05_fbup.json --seeds 20 --commands 20 --duration 70 \
    --workers 2 --out eval/results/track_lead05_fbup > eval/results/taulead_combo/eval_track_tracking_lead05_fbup.log 2>&1
python -m eval.survival assets/params/tracking_lead05_fbup.json --speeds 1.2,1.25,1.3,1.4,1.5,1.6,1.65 --seeds 20 \
    --duration 70 --workers 2 --json eval/results/survival_lead05_fbup_70s.json \
    --plot eval/results/survival_lead05_fbup_70s.png > eval/results/taulead_combo/eval_survival_fbup.log 2>&1
