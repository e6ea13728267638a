#!/usr/bin/env bash
# Session 18: CMA-ES on the robust space from tracking_s16.json, scored by the stress objective (train.optimize
# --objective stress), with common random numbers per generation. Resume with the same command plus --resume.
set -euo pipefail
python -m train.optimize --algo cma --space robust --init assets/params/tracking_s16.json --sigma-scale natural \
    --sigma0 0.01 --popsize 10 --seed 18 --objective stress --speeds 1.3 --random-commands 4 --seeds-per-eval 2 \
    --common-seeds --duration 40 --budget-sim-seconds 160000 --workers 2 --no-progress --out runs/s18_stress_cma
# a first try with --sigma0 0.03 was stopped after generation 0: 8 of its 10 candidates fell in 30-100 % of their runs
