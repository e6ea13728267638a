#!/bin/bash
# Session 13: one PPO agent (speed mode, residual around the command, env-default tracking.json, paper fidelity),
# 17x the training budget of session 3's agents, then eval.compare on 30 fixed seeds (20000+).
# 500k steps (25k simulated s, 0.50 wall h on 2 cores), compare -> compare_500k.{md,json};
# resumed to 1M steps (50k simulated s), compare -> compare.{md,json}.
set -euo pipefail
cd "$(dirname "$0")/../../.."
python -m train.rl --algo ppo --action-mode speed --residual --fidelity paper --timesteps 500000 --seed 10 \
  --n-envs 2 --eval-freq 50000 --save-freq 25000 --out runs/rl_s13/ppo-speed-s10 --verbose 1
python -m eval.compare runs/rl_s13/ppo-speed-s10 --seeds 30 --workers 2 --which final --out eval/results/rl_s13
cp eval/results/rl_s13/compare.md eval/results/rl_s13/compare_500k.md
cp eval/results/rl_s13/compare.json eval/results/rl_s13/compare_500k.json
python -m train.rl --out runs/rl_s13/ppo-speed-s10 --resume --timesteps 1000000 --verbose 1
python -m eval.compare runs/rl_s13/ppo-speed-s10 --seeds 30 --workers 2 --which final --out eval/results/rl_s13
