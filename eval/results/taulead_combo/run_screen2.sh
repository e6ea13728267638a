#!/bin/bash
# Second screen of session 12 on fresh seeds: commands 89000+, noise seeds 96000+, 10 seeds x (fig3 + 20 commands) x 70 s.
cd /work/main
for f in "$@"; do
  n=$(basename $f .json)
  python -m eval.track --params $f --seed-base 96000 --command-seed-base 89000 --seeds 10 --commands 20 --duration 70 --workers 2 --out eval/results/taulead_combo/screen_$n > eval/results/taulead_combo/screen_$n.log 2>&1
done
