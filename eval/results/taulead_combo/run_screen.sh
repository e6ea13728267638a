#!/bin/bash
# Screen candidates on session 7's screening seeds (commands 85000+, noise seeds 63000+), 6 seeds x (fig3 + 20 commands) x 70 s.
cd /work/main
for f in "$@"; do
  n=$(basename $f .json)
  python -m eval.track --params $f --seed-base 63000 --command-seed-base 85000 --seeds 6 --commands 20 --duration 70 --workers 2 --out eval/results/taulead_combo/screen_$n > eval/results/taulead_combo/screen_$n.log 2>&1
done
