#!/bin/bash
# Session 13: constant-speed hazard of tau feedback (symmetric) with and without the 0.18 s minimum stance, no cap.
cd /work/main
python -m eval.survival assets/params/tracking_robust.json "$@" --speeds 1.55,1.6,1.65,1.7,1.75 --seeds 30 --seed-base 98000 \
  --duration 30 --workers 2 --json eval/results/ms18_taufb/survival.json --hazard-plot eval/results/ms18_taufb/hazard.png
