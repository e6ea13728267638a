#!/usr/bin/env bash
# Session 18: CMA-ES on the robust space from tracking_s16.json, scored by the stress objective (train.optimize
# --objective stress), with common random numbers per generation. Resume with the same command plus --resume.
set -euo pipefail
python -m train.optimize --algo cma --space robust --init assets/params/tracking_s16.json --sigma-scale natural \
    --sigma0 0.01 --popsize 10 --seed 18 --objective stress --speeds 1.3 --random-commands 4 --seeds-per-eval 2 \
    --common-seeds --duration 40 --budget-sim-seconds 160000 --workers 2 --no-progress --out runs/s18_stress_cma
# a first try with --sigma0 0.03 was stopped after generation 0: 8 of its 10 candidates fell in 30-100 % of their runs
# The run was stopped by hand during generation 26 (260 evaluations, 95 586 simulated s). tracking_s18.json is the
# CMA-ES mean after 18 generations (rerun with --budget-evals 180, then `python -m train.export runs/s18_stress_cma
# --what mean`) with tau_feedback_gain 1.75; see assets/params/tracking_s18.json's provenance.
# Held-out stress runs and the evaluation:
#   python eval/results/s18/stress_validate.py '{"s16": "assets/params/tracking_s16.json", ...}' 10 4 40 OUT.json
#   python eval/results/s18/tabulate_validation.py eval/results/s18/stress_validation.csv s16 OUT.json [...]
#   python eval/results/s18/summarise_run.py runs/s18_stress_cma eval/results/s18/stress_cma_generations
#   python -m eval.track --params assets/params/tracking_s18.json --seeds 20 --commands 20 --duration 70 --workers 2
#   (fresh seeds: add --seed-base 72000 --command-seed-base 82000)
#   python -m eval.survival assets/params/tracking_s18.json --speeds 1.2,1.25,1.3,1.4,1.5,1.6,1.65,1.7,1.75,1.8 \
#       --seeds 20 --duration 70 --workers 2
#   python -m eval.features --params assets/params/tracking_s18.json --speeds 1.2:1.75:0.05 --seeds 10 --duration 30
