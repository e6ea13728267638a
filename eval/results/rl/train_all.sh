#!/usr/bin/env bash
# Reproduces the RL agents of eval/results/compare.md (session 3): PPO and SAC, speed and params action modes,
# residual actions around the polynomial law, 3 training seeds each, 30 000 agent steps (1 500 simulated s) each,
# paper fidelity, env-default parameter set (assets/params/tracking.json), piecewise-random commands in [1.25, 1.7],
# params mode with the default params_startup="hold"; residual agents start at the law (zero action-mean head).
# Usage: bash eval/results/rl/train_all.sh MODE [ALGO:SEED ...]
#   MODE = speed or params; default jobs: ppo:0 ppo:1 ppo:2 sac:0 sac:1 sac:2 (run in order; existing finished runs
#   are skipped, interrupted ones resumed). Two queues with disjoint jobs can share a 2-core machine.
set -euo pipefail
mode=${1:?speed or params}
shift
jobs=("$@")
[[ ${#jobs[@]} -eq 0 ]] && jobs=(ppo:0 ppo:1 ppo:2 sac:0 sac:1 sac:2)
steps=${STEPS:-30000}
for job in "${jobs[@]}"; do
  algo=${job%%:*}
  seed=${job##*:}
  out=runs/rl/${algo}-${mode}-s${seed}
  [[ -f $out/model.zip ]] && continue
  extra=()
  [[ $algo == sac ]] && extra=(--hp learning_starts=2000)
  resume=()
  [[ -f $out/config.json ]] && resume=(--resume)
  python -m train.rl --algo "$algo" --action-mode "$mode" --residual --fidelity paper --timesteps "$steps" \
    --seed "$seed" --n-envs 1 --eval-freq 15000 --save-freq 5000 --out "$out" "${extra[@]}" "${resume[@]}"
done
