#!/bin/bash
# Session 15 screens: tracking_pso_s15.json with the options in each screen_NAME/params.json (written with
# ControllerParams.with_options; the note in each file's provenance gives the options), the same 210 runs each.
# screen_leadinf_clip20_k2 was stopped after 118 runs (its track.json has "complete": false).
cd "$(dirname "$0")/../../.." || exit 1
for n in base brake10 lead10 leadinf leadinf_brake10 leadinf_clip20 leadinf_clip20_k2; do
  p=eval/results/s15/screen_$n/params.json
  [ "$n" = base ] && p=assets/params/tracking_pso_s15.json
  python -m eval.track --params "$p" --seeds 10 --commands 20 --duration 70 --workers 2 --seed-base 34000 \
    --command-seed-base 35000 --out eval/results/s15/screen_$n
done
r=eval/results/s15
python -m eval.tradeoff $r/screen_base/track.json $r/screen_brake10/track.json $r/screen_lead10/track.json \
  $r/screen_leadinf/track.json $r/screen_leadinf_brake10/track.json $r/screen_leadinf_clip20/track.json \
  --label "as found" --label "brake 0.1" --label "lead 0.10" --label "no lead bound" --label "no lead, brake 0.1" \
  --label "no lead, clips 0.2" --out $r/tradeoff.png
