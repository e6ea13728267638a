#!/usr/bin/env bash
# The full RL benchmark of docs/rl.md: 5 learners x 2 residual action modes x 5 seeds, 7e4 simulated seconds each
# (the scale of the CMA-ES run behind tracking.json), checkpoints + evaluations every 5000 simulated seconds, then the
# held-out evaluation with the verdict. Every command is resumable: rerun the script (train.rl / train.linear_policy
# --resume continue a run from its newest checkpoint; a finished run stops at once).
# Cost, measured at paper fidelity on the 2-core machine: 8-15 simulated s per wall s for PPO with 2 envs, i.e.
# ~2.5-5 core-h per 7e4 s run; SAC/TQC (8 gradient steps per 8 agent steps, [256, 256]) ~2x that; 50 runs ~ 200 core-h,
# plus the evaluation (51 contenders x 2 modes x 100 episodes x 70 s ~ 7e5 simulated s ~ 50 core-h).
# A subset, in a chosen order (the background queue of docs/rl.md#current-state):
#   MODES=speed_residual ALGOS="ppo cma_linear tqc" WORKERS=1 RUNS=/some/dir bash train/benchmark.sh
set -euo pipefail
BUDGET=${BUDGET:-70000}
EVERY=${EVERY:-5000}
SEEDS=${SEEDS:-"0 1 2 3 4"}
MODES=${MODES:-"speed_residual params_residual"}
ALGOS=${ALGOS:-"ppo ppo_lstm sac tqc cma_linear"}
WORKERS=${WORKERS:-2}
RUNS=${RUNS:-runs/rl}
py=${PYTHON:-python}
for mode in $MODES; do
  for seed in $SEEDS; do
    for algo in $ALGOS; do
      out=$RUNS/$algo-$mode-s$seed
      if [ -f "$out/config.json" ]; then resume=--resume; else resume=""; fi
      if [ "$algo" = cma_linear ]; then
        $py -m train.linear_policy --action-mode "$mode" --budget-sim-s "$BUDGET" --checkpoint-sim-s "$EVERY" \
          --seed "$seed" --workers "$WORKERS" --out "$out" $resume
      else
        $py -m train.rl --algo "$algo" --action-mode "$mode" --budget-sim-s "$BUDGET" --checkpoint-sim-s "$EVERY" \
          --seed "$seed" --keep-checkpoints 0 --out "$out" $resume
      fi
    done
  done
  $py -m eval.compare --benchmark "$RUNS"/*-"$mode"-s* --workers "$WORKERS" --out "runs/benchmark-$mode"
done
