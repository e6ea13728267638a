#!/bin/bash
# Session 16 screens: tracking_s15.json (then tracking.json) with the options in each screen_NAME/params.json
# (make_params.py writes them), on session 15's screening seeds 34000+ x commands 35000+ (210 runs each), so
# that they pair with eval/results/s15/screen_leadinf_clip20 (= tracking.json) and screen_leadinf_clip20_k2.
cd "$(dirname "$0")/../../.." || exit 1
for n in "$@"; do
  python eval/results/s16/make_params.py "$n"
  python -m eval.track --params eval/results/s16/screen_$n/params.json --seeds 10 --commands 20 --duration 70 \
    --workers 2 --seed-base 34000 --command-seed-base 35000 --out eval/results/s16/screen_$n
done
# Session 16 as run: run.sh k15 (k13: stopped after 7 runs, removed), run.sh k15_vhat03 k175, run_lead.sh 1.0 0.4
# (both stopped), run.sh k10_lead04 k15_taulead05 (stopped) k15_lead02 (stopped) k10_lead04_w08, run.sh
# k10_lead04_gap0; then the plot:
# python -m eval.tradeoff eval/results/s15/screen_leadinf_clip20/track.json and the seven complete screen_NAME/track.json
#   --out eval/results/s16/tradeoff.png (labels as in the README table)
