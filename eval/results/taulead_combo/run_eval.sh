#!/bin/bash
# Session 12: the full tracking protocol (evaluation seeds 70000+, commands 80000+) and the constant-command bars
# (evaluation seeds 50000+) for the two candidates of the screen.
cd /work/main
for n in tracking_lead05_fb1 tracking_lead05_fb1_k1; do
  python -m eval.track --params assets/params/$n.json --seeds 20 --commands 20 --duration 70 --workers 2 \
      --out eval/results/track_${n#tracking_} > eval/results/taulead_combo/eval_track_$n.log 2>&1
done
python -m eval.survival assets/params/tracking_lead05_fb1.json assets/params/tracking_lead05_fb1_k1.json \
    --speeds 1.2,1.25,1.3,1.4,1.5,1.6,1.65 --seeds 20 --duration 70 --workers 2 \
    --json eval/results/survival_fb_70s.json --plot eval/results/survival_fb_70s.png \
    > eval/results/taulead_combo/eval_survival.log 2>&1
