#!/bin/bash
# Session 13: the speed estimate's time constant (speed_estimate_time) on session 12's fresh screen
# (commands 89000+, noise seeds 96000+, 10 seeds x (fig3 + 20 commands) x 70 s), as taulead_combo/run_screen2.sh.
cd /work/main
for f in "$@"; do
  n=$(basename $f .json)
  python -m eval.track --params $f --seed-base 96000 --command-seed-base 89000 --seeds 10 --commands 20 --duration 70 --workers 2 --out eval/results/vhat/screen_$n > eval/results/vhat/screen_$n.log 2>&1
done
